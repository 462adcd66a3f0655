"""The closed-loop PI law on joint angles (equations 2-6 of the paper).

At step n with sensory delay d (steps), for n < d + 1 the desired row is fed unchanged.
Otherwise, per joint:
    e[n]     = q_d[n] - q_p[n-1-d]
    I_acc[n] = dt * sum_{k <= n} e[k]
    qd_in    = qd_d[n] + P * e[n] + I * I_acc[n]
    q_in     = q_d[n]
    qdd_in   = (qd_d[n] - qd_d[n-1]) / dt
and the map reads the row (q_in, qd_in, qdd_in) per joint.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

OPEN, CLOSED = "open", "closed"
CONTROLLERS = (OPEN, CLOSED)  # the two controllers every run is one of


@dataclass
class ClosedLoopState:
    """C closed-loop trials (a lockstep group), stacked and padded to the longest run: a row past
    a run's end is NaN, and so is everything computed from it. Each trial has its own sensory
    delay, so a sweep over delays steps as one group."""

    refs: np.ndarray  # (C, N, 6) desired rows
    P: np.ndarray  # (C, 2)
    I: np.ndarray  # (C, 2)
    delay: np.ndarray  # (C,) steps
    integral: np.ndarray  # (C, 2) running sum of e (not yet times dt)
    dt: float

    def __post_init__(self) -> None:
        self.delay = np.asarray(self.delay, dtype=np.int64).reshape(-1)
        self.max_delay = int(self.delay.max(initial=0))
        self.uniform = bool(np.all(self.delay == self.max_delay))  # one delay: the sensed rows are a slice
        self.trial_ids = np.arange(self.delay.size)

    def step(self, n: int, q: np.ndarray, hinge: int, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The law at step n for all C trials at once (the simulator's hot path).

        q: (C, N, nq) positions of these trials so far (row k is the state after step k), the
        hinges at columns hinge, hinge + 1; rows: (C, 6) buffer the map inputs are written into.
        Same arithmetic as `pi_row`, on whole-array slices. Returns (rows, qd_in (C, 2)).
        """
        ref_n = self.refs[:, n]
        if n >= self.max_delay + 1:  # every trial senses: the law on the whole arrays
            if self.uniform:
                sensed = q[:, n - 1 - self.max_delay, hinge : hinge + 2]
            else:
                sensed = q[self.trial_ids, n - 1 - self.delay, hinge : hinge + 2]
            return self._law(ref_n, sensed, self.integral, self.P, self.I, self.refs[:, n - 1], rows)
        # The first max_delay + 1 steps: the trials still within their delay are fed the desired row.
        rows[:] = ref_n
        qd_in = ref_n[:, 1::3].copy()
        on = np.flatnonzero(n >= self.delay + 1)
        if on.size:
            sensed = q[on, n - 1 - self.delay[on], hinge : hinge + 2]
            integral = self.integral[on]
            r_on, qd_on = self._law(ref_n[on], sensed, integral, self.P[on], self.I[on], self.refs[on, n - 1],
                                    np.empty((on.size, 6)))
            self.integral[on] = integral
            rows[on], qd_in[on] = r_on, qd_on
        return rows, qd_in

    def _law(self, ref_n: np.ndarray, sensed: np.ndarray, integral: np.ndarray, P: np.ndarray, I: np.ndarray,
             ref_prev: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The PI correction of trials that sense (`integral` is updated in place)."""
        q_d, qd_d = ref_n[:, 0::3], ref_n[:, 1::3]
        e = q_d - sensed
        integral += e
        qd_in = qd_d + P * e + I * (self.dt * integral)
        rows[:, 0::3] = q_d
        rows[:, 1::3] = qd_in
        rows[:, 2::3] = (qd_d - ref_prev[:, 1::3]) / self.dt
        return rows, qd_in

    @classmethod
    def for_trials(cls, trials: Sequence, refs: np.ndarray, dt: float) -> ClosedLoopState:
        return cls(
            refs=refs,
            P=np.array([t.P for t in trials], float).reshape(-1, 2),
            I=np.array([t.I for t in trials], float).reshape(-1, 2),
            delay=np.array([int(t.delay) for t in trials], dtype=np.int64),
            integral=np.zeros((len(trials), 2)),
            dt=dt,
        )


def pi_row(ref_n: np.ndarray, ref_prev: np.ndarray, q_sensed: np.ndarray, integral: np.ndarray,
           P: np.ndarray, I: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One step of the law for one or many trials (leading dims broadcast).

    ref_n, ref_prev: (..., 6) desired rows at n and n-1; q_sensed: (..., 2) the delayed angles;
    integral: (..., 2) sum of errors before n. Returns (row (..., 6), qd_in (..., 2), new integral).
    """
    # Broadcasting would quietly accept a single gain (or a 1-wide angle) for both joints.
    for name, value, width, what in (("ref_n", ref_n, 6, "a kinematics row"), ("ref_prev", ref_prev, 6, "a kinematics row"),
                                      ("q_sensed", q_sensed, 2, "(hip, knee)"), ("integral", integral, 2, "(hip, knee)"),
                                      ("P", P, 2, "(hip, knee)"), ("I", I, 2, "(hip, knee)")):
        if np.shape(value)[-1:] != (width,):
            raise ValueError(f"pi_row: {name} must end in {width} values, {what}; got shape {np.shape(value)}")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"pi_row: dt must be a positive step in s, got {dt!r} (allowed: finite, > 0)")
    for name, value in (("ref_n", ref_n), ("ref_prev", ref_prev), ("q_sensed", q_sensed), ("integral", integral),
                        ("P", P), ("I", I)):
        if not np.all(np.isfinite(value)):
            raise ValueError(f"pi_row: {name} must be finite, got {value!r}")
    q_d = ref_n[..., [0, 3]]
    qd_d = ref_n[..., [1, 4]]
    e = q_d - q_sensed
    integral = integral + e
    qd_in = qd_d + P * e + I * (dt * integral)
    qdd_in = (qd_d - ref_prev[..., [1, 4]]) / dt
    row = np.stack([q_d[..., 0], qd_in[..., 0], qdd_in[..., 0], q_d[..., 1], qd_in[..., 1], qdd_in[..., 1]], axis=-1)
    return row, qd_in, integral
