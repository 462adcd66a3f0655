"""Run B trials in lockstep: one MjData per trial, one batched map forward per step.

Each trial has its own reference kinematics, map (an index into a `MapBank`), controller
(open or closed loop), PI gains, sensory delay and plant variant. Open-loop trials play
`map(desired kinematics)` computed for the whole run; closed-loop trials evaluate the PI law
of equations 2-6 (see `g2p.control`) every step on the angles sensed `delay + 1` steps ago.

A trial whose state turns non-finite or that raises one of the configured MuJoCo warnings
(MuJoCo resets such data and keeps going) is reported in `Result.diverged`; so is a physically
invalid one: its map produced a non-finite activation at some step (seen here before clipping:
MuJoCo would zero a NaN and clamp an inf), or its angles left a joint's range by more than
`joint_range_margin`. Its arrays are NaN-filled from the step it diverged at, so no caller can
average it by accident, and `check_finite()` raises `SimulationDiverged` naming the trials.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from g2p.control import CONTROLLERS, ClosedLoopState, closed_loop_rows
from g2p.inverse_map import MapBank
from g2p.kinematics import velocities_of
from g2p.plant import JOINTS, Leg


class SimulationDiverged(RuntimeError):
    """Raised when trials diverged; `.trials` lists (trial index, reason)."""

    def __init__(self, trials: list[tuple[int, str]], labels: Sequence[str] | None = None):
        self.trials = trials
        names = [f"{labels[i] if labels else i}: {why}" for i, why in trials]
        super().__init__(f"{len(trials)} trial(s) diverged: " + "; ".join(names))


@dataclass
class Trial:
    """One run. reference: (N, 6) desired kinematics rows; map_index into the bank;
    P, I: (2,) gains per (hip, knee) for the closed loop; delay in physics steps."""

    reference: np.ndarray
    leg: Leg
    controller: str
    map_index: int = 0
    P: Sequence[float] = (0.0, 0.0)
    I: Sequence[float] = (0.0, 0.0)
    delay: int = 0
    label: str = ""

    def validate(self, n_maps: int) -> None:
        ref = np.asarray(self.reference)
        tag = f"trial {self.label!r}: " if self.label else ""
        if ref.ndim != 2 or ref.shape[1] != 6 or ref.shape[0] < 2:
            raise ValueError(f"{tag}reference must have shape (N >= 2, 6), got {ref.shape}")
        if not np.all(np.isfinite(ref)):
            bad = np.argwhere(~np.isfinite(ref))[0]
            raise ValueError(f"{tag}reference holds a non-finite value at row {bad[0]}, column {bad[1]}")
        if self.controller not in CONTROLLERS:
            raise ValueError(f"{tag}controller {self.controller!r} unknown; allowed: {list(CONTROLLERS)}")
        for name in ("P", "I"):
            g = np.asarray(getattr(self, name), dtype=float)
            if g.shape != (2,) or not np.all(np.isfinite(g)):
                raise ValueError(f"{tag}gain {name} must be 2 finite values (hip, knee), got {getattr(self, name)!r}")
        if not isinstance(self.delay, (int, np.integer)) or self.delay < 0 or self.delay >= ref.shape[0] - 1:
            raise ValueError(
                f"{tag}delay {self.delay!r} must be an integer number of steps in [0, {ref.shape[0] - 2}] "
                f"for a run of {ref.shape[0]} steps"
            )
        if not 0 <= int(self.map_index) < n_maps:
            raise ValueError(f"{tag}map_index {self.map_index} out of range for {n_maps} maps")


@dataclass
class Result:
    """Per-trial logs, each a list of arrays of length N_b (the trial's steps).

    desired, actual, commanded_velocity: (N, 2) rad and rad/s; activations: (N, 3) applied
    (clipped to 0..1); chassis: (N, 3) m. `diverged[b]` is None or the reason.
    """

    desired: list[np.ndarray]
    actual: list[np.ndarray]
    activations: list[np.ndarray]
    commanded_velocity: list[np.ndarray]
    chassis: list[np.ndarray]
    diverged: list[str | None]
    labels: list[str] = field(default_factory=list)
    steps: int = 0
    timing: dict = field(default_factory=dict)  # seconds: physics (stepping loop), control (the rest)

    def check_finite(self) -> Result:
        bad = [(i, why) for i, why in enumerate(self.diverged) if why is not None]
        if bad:
            raise SimulationDiverged(bad, self.labels)
        return self


def _warning_counts(data: mujoco.MjData, warn_ids: Sequence[int]) -> int:
    return int(sum(data.warning[w].number for w in warn_ids))


def simulate(
    trials: Sequence[Trial],
    maps: MapBank,
    *,
    divergence_warnings: Sequence[str] = ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC"),
    check_every: int = 200,
    progress: Callable[[int, int], None] | None = None,
    joint_range_margin: float | None = None,
) -> Result:
    """Simulate all trials in lockstep from the rest state. Returns a `Result` (see above).

    joint_range_margin: rad a hinge angle may exceed its joint range before the run is invalid
    (`plant.joint_range_margin`); None skips that check."""
    if len(trials) == 0:
        raise ValueError("no trials to simulate")
    if joint_range_margin is not None and not (np.isfinite(joint_range_margin) and joint_range_margin >= 0):
        raise ValueError(f"joint_range_margin must be a finite number of rad >= 0, got {joint_range_margin!r}")
    for tr in trials:
        tr.validate(maps.k)
    # Internally the closed-loop trials come first, so the per-step law works on slices.
    perm = sorted(range(len(trials)), key=lambda b: trials[b].controller != "closed")
    res = _simulate_sorted([trials[b] for b in perm], maps, divergence_warnings, check_every, progress)
    _flag_invalid(res, [trials[b] for b in perm], joint_range_margin)
    inv = np.argsort(perm)
    for f in ("desired", "actual", "activations", "commanded_velocity", "chassis", "diverged", "labels"):
        vals = getattr(res, f)
        setattr(res, f, [vals[i] for i in inv])
    return res


def _simulate_sorted(trials: Sequence[Trial], maps: MapBank, divergence_warnings: Sequence[str], check_every: int,
                     progress: Callable[[int, int], None] | None) -> Result:
    """`simulate` for trials ordered closed-loop first."""
    # A NaN activation is silently zeroed by MuJoCo (mjWARN_BADCTRL), so a map with non-finite
    # weights would return plausible numbers; refuse it up front.
    used = sorted({int(t.map_index) for t in trials})
    bad_maps = [i for i in used if not all(np.all(np.isfinite(getattr(maps, a)[i]))
                                           for a in ("W1", "b1", "W2", "b2", "x_mean", "x_scale"))
                or np.any(maps.x_scale[i] <= 0)]
    if bad_maps:
        raise ValueError(f"maps {bad_maps} hold non-finite weights or input scaling, or x_scale <= 0; every map "
                         "a trial uses must be finite with x_scale > 0")
    warn_ids = [int(getattr(mujoco.mjtWarning, w)) for w in divergence_warnings]
    B = len(trials)
    lengths = np.array([t.reference.shape[0] for t in trials])
    n_max = int(lengths.max())
    models = [t.leg.model for t in trials]
    # The maps' outputs go to ctrl unclipped (logged activations are clipped after the loop, and
    # non-finite ones are flagged): MuJoCo clamps ctrl to ctrlrange, exactly as np.clip would.
    for t in {id(t.leg.model): t for t in trials}.values():
        m = t.leg.model
        if (not np.all(m.actuator_ctrllimited) or not np.all(m.actuator_ctrlrange == [0.0, 1.0])
                or m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL):
            raise ValueError(f"plant {t.leg.variant!r}: every actuator must clamp its ctrl to [0, 1] "
                             "(ctrllimited, ctrlrange 0 1, clampctrl enabled)")
    datas = [mujoco.MjData(m) for m in models]
    for m, d in zip(models, datas):
        mujoco.mj_forward(m, d)
    # Per step each trial costs three Python operations: set ctrl, mj_step, copy qpos. The
    # numpy views of ctrl and qpos are taken once; angles and chassis come from qpos afterwards.
    ctrl_views = [d.ctrl for d in datas]
    qpos_views = [d.qpos for d in datas]
    nq = [int(m.nq) for m in models]
    step = mujoco.mj_step
    # Padded (B, n_max, .) buffers; rows past a trial's length stay NaN and are cut off.
    ref = np.full((B, n_max, 6), np.nan)
    for b, t in enumerate(trials):
        ref[b, : lengths[b]] = t.reference
    qlog = np.full((B, n_max, max(nq)), np.nan)
    acts = np.full((B, n_max, 3), np.nan)
    cmd_v = np.full((B, n_max, 2), np.nan)
    diverged: list[str | None] = [None] * B

    is_open = np.array([t.controller == "open" for t in trials])
    which = np.array([t.map_index for t in trials])
    # Open loop: the whole run's activations up front, one batched forward per trial.
    for b in np.flatnonzero(is_open):
        r = ref[b, : lengths[b]]
        acts[b, : lengths[b]] = maps.predict(r, np.full(len(r), which[b]))
        cmd_v[b, : lengths[b]] = velocities_of(r)
    closed = np.flatnonzero(~is_open)
    if closed.size and len({trials[b].leg.dt for b in closed}) > 1:
        raise ValueError("closed-loop trials in one batch must share the timestep")
    # The law's dt is the closed-loop trials' own step (trial 0 may be an open loop on another plant).
    cl_dt = float(trials[closed[0]].leg.dt) if closed.size else float(trials[0].leg.dt)
    cl = ClosedLoopState.for_trials([trials[b] for b in closed], ref[closed], dt=cl_dt)
    forward = maps.rows_forward(which[closed])
    # Hinge angles of trial b are qlog[b, :, h0[b]:h0[b] + 2] (hinges are adjacent in every variant).
    h0 = np.array([int(t.leg.hinge_qpos[0]) for t in trials])
    hinge_cols = h0[closed][:, None] + np.arange(2)[None, :]

    C = int(closed.size)
    assert np.array_equal(closed, np.arange(C)), "closed-loop trials must come first"
    # Hot path: all closed-loop trials alive, with one delay and one hinge layout.
    uniform = C > 0 and len(set(cl.delay.tolist())) == 1 and len(set(h0[:C].tolist())) == 1
    c_delay, c_hinge = (int(cl.delay[0]), int(h0[0])) if C else (0, 0)
    c_len = int(lengths[:C].min()) if C else 0
    rows_buf = np.empty((C, 6))
    alive = np.ones(B, bool)
    any_dead = False  # set once a trial diverges (the hot path then gives way to the masked one)
    order = list(range(B))
    next_end = int(lengths.min())  # the next step at which a trial's run ends
    t_start = time.perf_counter()
    t_physics = 0.0
    for n in range(n_max):
        if uniform and n < c_len and not any_dead:
            rows, qd_in = cl.uniform_step(n, qlog[:C], c_hinge, c_delay, rows_buf)
            acts[:C, n] = forward(rows)
            cmd_v[:C, n] = qd_in
        elif C:
            live = alive[closed] & (n < lengths[closed])
            if live.any():
                rows, qd_in = closed_loop_rows(cl, n, qlog, closed, live, hinge_cols)
                sel = closed[live]
                acts[sel, n] = forward(rows, None if live.all() else live)
                cmd_v[sel, n] = qd_in
        a_n = acts[:, n]
        t0 = time.perf_counter()
        q_n = qlog[:, n]
        for b in order:
            ctrl_views[b][:] = a_n[b]
            step(models[b], datas[b])
            q_n[b, : nq[b]] = qpos_views[b]
        t_physics += time.perf_counter() - t0
        # A trial is checked every check_every steps and at its own last step, so a run shorter
        # than the batch's longest (or ending mid-window) cannot leave its tail unchecked.
        window_end = (n + 1) % check_every == 0
        for b in (order if window_end or n + 1 >= next_end else ()):
            if not (window_end or n + 1 == lengths[b]):
                continue
            reason = None
            # MuJoCo resets diverged data (time included), so the step count says when, not d.time.
            start = (n // check_every) * check_every
            span = f"in steps {start}..{n}"
            if _warning_counts(datas[b], warn_ids):
                active = [divergence_warnings[i] for i, w in enumerate(warn_ids) if datas[b].warning[w].number]
                reason = f"MuJoCo warning {', '.join(active)} {span}"
            elif not (np.all(np.isfinite(datas[b].qpos)) and np.all(np.isfinite(datas[b].qvel))):
                reason = f"non-finite state {span}"
            if reason:
                alive[b] = False
                any_dead = True
                diverged[b] = reason
                # Angles and chassis are read from qlog after the loop, so they turn NaN with it.
                for arr in (qlog, acts, cmd_v):
                    arr[b, start:] = np.nan
        if n + 1 >= next_end or (any_dead and len(order) != int(alive[order].sum())):
            order = [b for b in order if alive[b] and n + 1 < lengths[b]]
            next_end = min((int(lengths[b]) for b in order), default=n_max)
        if progress is not None and (n + 1) % 500 == 0:
            progress(n + 1, n_max)
    cut = lambda arr: [arr[b, : lengths[b]] for b in range(B)]  # noqa: E731
    desired = cut(ref[..., [0, 3]])
    actual = [qlog[b, : lengths[b], h0[b] : h0[b] + 2].copy() for b in range(B)]
    chassis = [t.leg.chassis_from_qpos(qlog[b, : lengths[b], : nq[b]]) for b, t in enumerate(trials)]
    acts, cmd_v = cut(acts), cut(cmd_v)  # acts: the maps' raw outputs (`_flag_invalid` clips them)
    total = time.perf_counter() - t_start
    return Result(desired, actual, acts, cmd_v, chassis, diverged, labels=[t.label for t in trials],
                  steps=int(lengths.sum()), timing={"physics": t_physics, "control": total - t_physics})


def _flag_invalid(res: Result, trials: Sequence[Trial], margin: float | None) -> None:
    """Flag (in place) the runs whose map output was non-finite at some step or whose hinge
    angles left their joint range by more than `margin` rad, NaN-filling them from that step;
    then clip every run's activations to the applied 0..1."""
    for b, t in enumerate(trials):
        raw = res.activations[b]
        if res.diverged[b] is None:
            reasons = {}
            bad = np.flatnonzero(~np.all(np.isfinite(raw), axis=1))
            if bad.size:
                reasons[int(bad[0])] = f"map output non-finite at step {bad[0]} (activations {raw[bad[0]].tolist()})"
            if margin is not None:
                ang, m = res.actual[b], t.leg.model
                rng = np.array([m.joint(j).range if m.jnt_limited[m.joint(j).id] else (-np.inf, np.inf) for j in JOINTS])
                lo, hi = rng[:, 0] - margin, rng[:, 1] + margin
                out = np.flatnonzero(np.any((ang < lo) | (ang > hi), axis=1))
                if out.size:
                    n = int(out[0])
                    j = int(np.flatnonzero((ang[n] < lo) | (ang[n] > hi))[0])
                    reasons.setdefault(n, f"{JOINTS[j]} angle {ang[n, j]:.4f} rad at step {n} outside its joint range "
                                          f"[{rng[j, 0]:.4f}, {rng[j, 1]:.4f}] rad by more than {margin} rad")
            if reasons:
                n = min(reasons)
                res.diverged[b] = reasons[n]
                for arr in (res.actual, res.activations, res.commanded_velocity, res.chassis):
                    arr[b][n:] = np.nan
        np.clip(raw, 0.0, 1.0, out=raw)
