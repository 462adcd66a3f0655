"""Run B trials: closed loops in lockstep (a mujoco.batch.Batch per group, one batched map forward
per step), open loops one mujoco.rollout call each.

Each trial has its own reference kinematics, map (an index into a `MapBank`), controller
(open or closed loop), PI gains, sensory delay and plant variant. Open-loop trials play
`map(desired kinematics)` computed for the whole run, each in one `mujoco.rollout` call (the
same mj_step sequence, without a Python call per step); closed-loop trials evaluate the PI law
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
from mujoco import rollout as mj_rollout
from mujoco.batch import Batch

from g2p.artifacts import schema as S
from g2p.control import CONTROLLERS, ClosedLoopState
from g2p.inverse_map import MapBank
from g2p.kinematics import KINEMATICS_COLUMNS, velocities_of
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
    outside_training: (N,) bool, the commanded velocity of a joint outside the range of that
    velocity in the map's last fit (`MapBank.x_min/x_max`): the map extrapolates there.
    """

    desired: list[np.ndarray]
    actual: list[np.ndarray]
    activations: list[np.ndarray]
    commanded_velocity: list[np.ndarray]
    chassis: list[np.ndarray]
    diverged: list[str | None]
    outside_training: list[np.ndarray] = field(default_factory=list)
    labels: list[str] = field(default_factory=list)
    steps: int = 0
    # seconds: physics (all MuJoCo stepping), control (the rest); rollout and rollout_steps: the
    # open loops played by `mujoco.rollout` alone (this machine's rollout speed, measured in the run)
    timing: dict = field(default_factory=dict)

    def check_finite(self) -> Result:
        bad = [(i, why) for i, why in enumerate(self.diverged) if why is not None]
        if bad:
            raise SimulationDiverged(bad, self.labels)
        return self


def simulate(
    trials: Sequence[Trial],
    maps: MapBank,
    *,
    divergence_warnings: Sequence[str] = ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC"),
    check_every: int = 200,
    progress: Callable[[int, int], None] | None = None,
    joint_range_margin: float | None = None,
    group_size: int = 64,
) -> Result:
    """Simulate all trials from the rest state. Returns a `Result` (see above).

    The closed loops are stepped in lockstep groups of at most `group_size` trials that share one
    model (`pipeline.lockstep_group`; each trial has its own delay and gains), a group through its
    whole run before the next: each group's per-step law is a few whole-array operations and one
    `Batch.step`, and its state stays in the cache between steps.
    Trials are independent, so the grouping changes no number (tested).
    joint_range_margin: rad a hinge angle may exceed its joint range before the run is invalid
    (`plant.joint_range_margin`); None skips that check."""
    if len(trials) == 0:
        raise ValueError("no trials to simulate")
    if joint_range_margin is not None and not (np.isfinite(joint_range_margin) and joint_range_margin >= 0):
        raise ValueError(f"joint_range_margin must be a finite number of rad >= 0, got {joint_range_margin!r}")
    if not (isinstance(group_size, (int, np.integer)) and group_size >= 1):
        raise ValueError(f"group_size must be an integer number of trials >= 1, got {group_size!r}")
    for tr in trials:
        tr.validate(maps.k)
    _check_inputs(trials, maps)
    # Internally the closed-loop trials come first (the per-step law works on slices), grouped.
    models = list(dict.fromkeys(id(t.leg.model) for t in trials))  # in order of first use

    def key(b: int) -> tuple[bool, int]:
        t = trials[b]
        return (True, 0) if t.controller == "open" else (False, models.index(id(t.leg.model)))

    perm = sorted(range(len(trials)), key=key)
    groups: list[list[int]] = []
    for b in perm:
        if groups and key(groups[-1][0]) == key(b) and (len(groups[-1]) < group_size or key(b)[0]):
            groups[-1].append(b)  # the open loops (key[0] True) need no lockstep: one group
        else:
            groups.append([b])
    total = sum(max(trials[b].reference.shape[0] for b in g) for g in groups if not key(g[0])[0])
    parts, done = [], 0
    for g in groups:
        shown = None if progress is None else (lambda n, _, done=done: progress(done + n, total))
        parts.append(_simulate_sorted([trials[b] for b in g], maps, divergence_warnings, check_every, shown))
        done += parts[-1].timing.pop("loop_steps")
    perm = [b for g in groups for b in g]
    res = _merge(parts)
    _flag_invalid(res, [trials[b] for b in perm], joint_range_margin)
    res.outside_training = _outside_training(res, [trials[b] for b in perm], maps)
    inv = np.argsort(perm)
    for f in ("desired", "actual", "activations", "commanded_velocity", "chassis", "diverged", "outside_training",
              "labels"):
        vals = getattr(res, f)
        setattr(res, f, [vals[i] for i in inv])
    return res


def _merge(parts: Sequence[Result]) -> Result:
    """One Result of several, runs in order."""
    cat = lambda f: [v for r in parts for v in getattr(r, f)]  # noqa: E731
    return Result(cat("desired"), cat("actual"), cat("activations"), cat("commanded_velocity"), cat("chassis"),
                  cat("diverged"), labels=cat("labels"), steps=sum(r.steps for r in parts),
                  timing={k: sum(r.timing[k] for r in parts) for k in ("physics", "control", "rollout", "rollout_steps")})


def _check_inputs(trials: Sequence[Trial], maps: MapBank) -> None:
    """Refuse maps and plants the loop cannot run faithfully."""
    # A NaN activation is silently zeroed by MuJoCo (mjWARN_BADCTRL), so a map with non-finite
    # weights would return plausible numbers; refuse it up front.
    used = sorted({int(t.map_index) for t in trials})
    bad_maps = [i for i in used if not all(np.all(np.isfinite(getattr(maps, a)[i]))
                                           for a in ("W1", "b1", "W2", "b2", "x_mean", "x_scale"))
                or np.any(maps.x_scale[i] <= 0)]
    if bad_maps:
        raise ValueError(f"maps {bad_maps} hold non-finite weights or input scaling, or x_scale <= 0; every map "
                         "a trial uses must be finite with x_scale > 0")
    # The maps' outputs go to ctrl unclipped (logged activations are clipped after the loop, and
    # non-finite ones are flagged): MuJoCo clamps ctrl to ctrlrange, exactly as np.clip would.
    for t in {id(t.leg.model): t for t in trials}.values():
        m = t.leg.model
        if (not np.all(m.actuator_ctrllimited) or not np.all(m.actuator_ctrlrange == [0.0, 1.0])
                or m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL):
            raise ValueError(f"plant {t.leg.variant!r}: every actuator must clamp its ctrl to [0, 1] "
                             "(ctrllimited, ctrlrange 0 1, clampctrl enabled)")
    closed = [t for t in trials if t.controller != "open"]
    if len({t.leg.dt for t in closed}) > 1:
        raise ValueError("closed-loop trials in one batch must share the timestep")


class _Lockstep:
    """The state of B trials (closed loops first, all on one model) stepped together: padded
    (B, n_max, .) logs whose rows past a trial's length stay NaN, the closed loops as one
    `mujoco.batch.Batch` (one C call steps them all, bit for bit a loop of mj_step over one
    MjData each) with the closed-loop law, the open loops one `mujoco.rollout` each (an open loop
    that rollout cannot finish is stepped by the loop on an MjData of its own).
    A step is `control(n)`, `physics(n)`, `check(n)`; `result()` cuts the logs to each run."""

    def __init__(self, trials: Sequence[Trial], maps: MapBank, divergence_warnings: Sequence[str], check_every: int):
        self.trials, self.warnings, self.check_every = trials, list(divergence_warnings), int(check_every)
        self.warn_ids = [int(getattr(mujoco.mjtWarning, w)) for w in divergence_warnings]
        self.B = B = len(trials)
        self.lengths = lengths = np.array([t.reference.shape[0] for t in trials])
        self.n_max = n_max = int(lengths.max())
        self.models = [t.leg.model for t in trials]
        self.C = C = sum(t.controller != "open" for t in trials)
        if C and any(m is not self.models[0] for m in self.models[:C]):
            raise ValueError("the closed-loop trials of one lockstep group must share one model")
        self.batch = Batch(self.models[0], C, nthread=1) if C else None
        if C:
            self.batch.reset()  # the default state and mj_forward, as a new MjData
            self.b_ctrl, self.b_qpos, self.b_qvel = (self.batch.bind(f) for f in ("ctrl", "qpos", "qvel"))
        # An open loop is played by `_rollout` on one scratch MjData per model, reset before each
        # run (a reset MjData is a new one: mj_makeData resets it); only one the loop steps gets
        # its own, with the numpy views of ctrl and qpos taken once (three Python operations per
        # step: set ctrl, mj_step, copy qpos).
        self.datas: list[mujoco.MjData | None] = [None] * B
        self.scratch: dict[int, mujoco.MjData] = {}
        self.ctrl_views: list[np.ndarray | None] = [None] * B
        self.qpos_views: list[np.ndarray | None] = [None] * B
        self.nq = [int(m.nq) for m in self.models]
        self.ref = np.full((B, n_max, 6), np.nan)
        for b, t in enumerate(trials):
            self.ref[b, : lengths[b]] = t.reference
        self.qlog = np.full((B, n_max, max(self.nq)), np.nan)
        self.acts = np.full((B, n_max, 3), np.nan)
        self.cmd_v = np.full((B, n_max, 2), np.nan)
        self.diverged: list[str | None] = [None] * B
        self.alive = np.ones(B, bool)
        self.any_dead = False  # set once a trial diverges
        self.dead_closed = np.zeros(0, int)  # the diverged closed loops, which `control` re-masks each step
        self.t_physics = 0.0
        self.t_rollout, self.rollout_steps = 0.0, 0  # the open loops that `_rollout` played to the end
        # Hinge angles of trial b are qlog[b, :, h0[b]:h0[b] + 2] (hinges are adjacent in every variant).
        self.h0 = np.array([int(t.leg.hinge_qpos[0]) for t in trials])
        self._open_loop(maps)
        stepped = [b for b, t in enumerate(trials) if t.controller != "open" or not self._rollout(b)]
        self.order = stepped  # trials still stepped (closed loops in the batch, then open loops one by one)
        self._order_changed()  # batch_ids: the closed loops still stepped (None: all of them)
        self.next_end = min((int(lengths[b]) for b in stepped), default=n_max)  # the next step a stepped run ends
        self.n_loop = max((int(lengths[b]) for b in stepped), default=0)  # steps the loop runs
        self._closed_loop(maps)

    def _open_loop(self, maps: MapBank) -> None:
        """Open loop: the whole run's activations up front, one batched forward per trial."""
        for b, t in enumerate(self.trials):
            if t.controller == "open":
                r = self.ref[b, : self.lengths[b]]
                self.acts[b, : self.lengths[b]] = maps.predict_one(int(t.map_index), r)
                self.cmd_v[b, : self.lengths[b]] = velocities_of(r)

    def _rollout(self, b: int) -> bool:
        """Play open-loop trial b's whole run with `mujoco.rollout` (the same mj_step calls as the
        loop, from the same state). rollout stops at the first MuJoCo warning of any kind and
        repeats that state to the end: a divergence warning (or a non-finite state) is reported as
        `check` would report it, in the check window of its step; after any other warning the run
        is not taken (False) and the trial is stepped by the loop instead, which keeps going."""
        m, L = self.models[b], int(self.lengths[b])
        d = self.scratch.get(id(m))
        if d is None:
            d = self.scratch[id(m)] = mujoco.MjData(m)
        else:
            mujoco.mj_resetData(m, d)
        mujoco.mj_forward(m, d)
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        s0 = np.empty((1, mujoco.mj_stateSize(m, spec)))
        mujoco.mj_getState(m, d, s0[0], spec)
        t0 = time.perf_counter()
        state, _ = mj_rollout.rollout(m, d, s0, np.ascontiguousarray(self.acts[b, None, :L]))
        took = time.perf_counter() - t0
        self.t_physics += took
        state = state[0]
        q0 = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_TIME)
        warned = [w for w in range(mujoco.mjtWarning.mjNWARNING) if d.warning[w].number]
        if any(w not in self.warn_ids for w in warned):  # the loop runs this trial afresh
            self.datas[b] = d = mujoco.MjData(m)
            mujoco.mj_forward(m, d)
            self.ctrl_views[b], self.qpos_views[b] = d.ctrl, d.qpos
            return False
        self.qlog[b, :L, : self.nq[b]] = state[:, q0 : q0 + self.nq[b]]
        nonfinite = np.flatnonzero(~np.all(np.isfinite(state), axis=1))
        if warned or nonfinite.size:
            # The step it happened at: a warning freezes the state (time included) from that step on.
            frozen = np.flatnonzero(np.any(state[1:] != state[:-1], axis=1))
            at = int(frozen[-1]) + 1 if warned and frozen.size else 0 if warned else int(nonfinite[0])
            n = min((at // self.check_every + 1) * self.check_every, L) - 1  # where `check` would see it
            self._diverge(b, n, [d.warning[w].number for w in self.warn_ids])
        else:  # a whole run of L steps: a measurement of the rollout's speed
            self.t_rollout += took
            self.rollout_steps += L
        return True

    def _closed_loop(self, maps: MapBank) -> None:
        C = self.C
        if any(t.controller == "open" for t in self.trials[:C]):
            raise ValueError("closed-loop trials must come first")
        # The law's dt is the closed-loop trials' own step (they come first and share it: _check_inputs).
        self.cl = ClosedLoopState.for_trials(self.trials[:C], self.ref[:C], dt=float(self.trials[0].leg.dt))
        self.forward = maps.rows_forward(np.array([t.map_index for t in self.trials[:C]], dtype=int))
        self.hinge = int(self.h0[0]) if C else 0  # one model: one hinge layout
        self.rows_buf = np.empty((C, 6))

    def control(self, n: int) -> None:
        """The closed-loop trials' activations of step n (the open loops' are set already).

        The law runs on every closed-loop row, those of ended and diverged runs too (whole-array
        operations cost the same): an ended run's reference past its end is NaN, so its rows,
        activations and commands there are NaN, which `result` cuts off; a diverged run's stay
        NaN from its divergence on (set again here). `physics` steps the running trials only."""
        C = self.C
        if C:
            rows, qd_in = self.cl.step(n, self.qlog[:C], self.hinge, self.rows_buf)
            self.forward(rows, out=self.acts[:C, n])
            self.cmd_v[:C, n] = qd_in
            if self.dead_closed.size:
                self.acts[self.dead_closed, n] = self.cmd_v[self.dead_closed, n] = np.nan

    def physics(self, n: int) -> None:
        """One mj_step of every running trial with its activations of step n; logs qpos."""
        a_n, q_n = self.acts[:, n], self.qlog[:, n]
        t0 = time.perf_counter()
        C, ids = self.C, self.batch_ids
        if C and (ids is None or ids.size):
            nqc = self.nq[0]  # the closed loops' model
            if ids is None:
                self.b_ctrl[:] = a_n[:C]
                self.batch.step()
                q_n[:C, :nqc] = self.b_qpos
            else:
                self.b_ctrl[ids] = a_n[ids]
                self.batch.step(ids)
                q_n[ids, :nqc] = self.b_qpos[ids]
        models, datas, ctrl, qpos, nq, step = self.models, self.datas, self.ctrl_views, self.qpos_views, self.nq, mujoco.mj_step
        for b in self.order[self.n_order_batch:]:
            ctrl[b][:] = a_n[b]
            step(models[b], datas[b])
            q_n[b, : nq[b]] = qpos[b]
        self.t_physics += time.perf_counter() - t0

    def check(self, n: int) -> None:
        """Divergence checks after step n: a trial is checked every check_every steps and at its
        own last step, so a run shorter than the batch's longest (or ending mid-window) cannot
        leave its tail unchecked; then drop the trials that ended or diverged from `order`."""
        window_end = (n + 1) % self.check_every == 0
        if window_end or n + 1 >= self.next_end:
            for b in self.order:
                if window_end or n + 1 == self.lengths[b]:
                    self._check_one(b, n)
        if n + 1 >= self.next_end or (self.any_dead and len(self.order) != int(self.alive[self.order].sum())):
            self.order = [b for b in self.order if self.alive[b] and n + 1 < self.lengths[b]]
            self.next_end = min((int(self.lengths[b]) for b in self.order), default=self.n_max)
            self._order_changed()

    def _order_changed(self) -> None:
        """The closed loops of `order` (its head) as the batch's ids; None while they are all of them."""
        self.n_order_batch = sum(b < self.C for b in self.order)
        self.batch_ids = None if self.n_order_batch == self.C else np.array(self.order[: self.n_order_batch], dtype=np.int64)

    def _check_one(self, b: int, n: int) -> None:
        if b < self.C:  # in the batch: its warning counters (lastinfo, number) and state rows
            counts = [int(self.batch.warning[b, w, 1]) for w in self.warn_ids]
            qpos, qvel = self.b_qpos[b], self.b_qvel[b]
        else:
            d = self.datas[b]
            counts, qpos, qvel = [d.warning[w].number for w in self.warn_ids], d.qpos, d.qvel
        if any(counts) or not (np.all(np.isfinite(qpos)) and np.all(np.isfinite(qvel))):
            self._diverge(b, n, counts)

    def _diverge(self, b: int, n: int, counts: Sequence[int]) -> None:
        """Flag trial b as diverged when the check after step n saw it (`counts`: its number of each
        of `warn_ids`; none raised means a non-finite state), NaN-filling its logs from the start of
        that check window. MuJoCo resets diverged data (time included), so the step count says
        when, not d.time."""
        start = (n // self.check_every) * self.check_every
        span = f"in steps {start}..{n}"
        active = [self.warnings[i] for i, c in enumerate(counts) if c]
        self.alive[b] = False
        self.any_dead = True
        self.dead_closed = np.flatnonzero(~self.alive[: self.C])
        self.diverged[b] = f"MuJoCo warning {', '.join(active)} {span}" if active else f"non-finite state {span}"
        # Angles and chassis are read from qlog after the loop, so they turn NaN with it.
        for arr in (self.qlog, self.acts, self.cmd_v):
            arr[b, start:] = np.nan

    def result(self, elapsed: float) -> Result:
        L, h0, trials = self.lengths, self.h0, self.trials
        cut = lambda arr: [arr[b, : L[b]] for b in range(self.B)]  # noqa: E731
        actual = [self.qlog[b, : L[b], h0[b] : h0[b] + 2].copy() for b in range(self.B)]
        chassis = [t.leg.chassis_from_qpos(self.qlog[b, : L[b], : self.nq[b]]) for b, t in enumerate(trials)]
        # activations: the maps' raw outputs (`_flag_invalid` clips them)
        return Result(cut(self.ref[..., [0, 3]]), actual, cut(self.acts), cut(self.cmd_v), chassis, self.diverged,
                      labels=[t.label for t in trials], steps=int(L.sum()),
                      timing={"physics": self.t_physics, "control": elapsed - self.t_physics,
                              "rollout": self.t_rollout, "rollout_steps": self.rollout_steps})


def _simulate_sorted(trials: Sequence[Trial], maps: MapBank, divergence_warnings: Sequence[str], check_every: int,
                     progress: Callable[[int, int], None] | None) -> Result:
    """`simulate` for trials ordered closed-loop first: set up, then control, physics and checks per step."""
    t_start = time.perf_counter()
    run = _Lockstep(trials, maps, divergence_warnings, check_every)
    for n in range(run.n_loop):
        run.control(n)
        run.physics(n)
        run.check(n)
        if progress is not None and ((n + 1) % 500 == 0 or n + 1 == run.n_loop):
            progress(n + 1, run.n_loop)
    res = run.result(time.perf_counter() - t_start)
    res.timing["loop_steps"] = run.n_loop
    return res


LOGGABLE = float(np.finfo(S.SIGNAL_TYPE.to_pandas_dtype()).max)  # the largest |value| a raw-log signal holds
VELOCITY_INPUTS = [KINEMATICS_COLUMNS.index(c) for c in ("qd_hip", "qd_knee")]  # the map inputs a command sets


def _outside_training(res: Result, trials: Sequence[Trial], maps: MapBank) -> list[np.ndarray]:
    """Per run and step: a joint's commanded velocity outside that velocity's range in the
    map's last fit (NaN steps of a diverged run are not counted)."""
    out = []
    for b, t in enumerate(trials):
        lo, hi = maps.x_min[t.map_index, VELOCITY_INPUTS], maps.x_max[t.map_index, VELOCITY_INPUTS]
        v = res.commanded_velocity[b]
        out.append(np.any((v < lo) | (v > hi), axis=1))
    return out


def _flag_invalid(res: Result, trials: Sequence[Trial], margin: float | None) -> None:
    """Flag (in place) the runs whose map output was non-finite at some step, whose commanded
    velocity the raw log cannot hold (huge gains: beyond float32), or whose hinge angles left
    their joint range by more than `margin` rad, NaN-filling them from that step;
    then clip every run's activations to the applied 0..1."""
    for b, t in enumerate(trials):
        raw = res.activations[b]
        if res.diverged[b] is None:
            reasons = {}
            bad = np.flatnonzero(~np.all(np.isfinite(raw), axis=1))
            if bad.size:
                reasons[int(bad[0])] = f"map output non-finite at step {bad[0]} (activations {raw[bad[0]].tolist()})"
            cmd = res.commanded_velocity[b]
            # (NaN compares False: a non-finite command is caught too.)
            big = np.flatnonzero(~np.all(np.abs(cmd) <= LOGGABLE, axis=1))
            if big.size:
                n, j = int(big[0]), int(np.flatnonzero(~(np.abs(cmd[big[0]]) <= LOGGABLE))[0])
                reasons[n] = (f"commanded {JOINTS[j]} velocity {cmd[n, j]:.3g} rad/s at step {n} is beyond what the raw "
                              f"log's {np.dtype(S.SIGNAL_TYPE.to_pandas_dtype())} holds (|v| <= {LOGGABLE:.3g})")
            if margin is not None:
                ang, rng = res.actual[b], t.leg.joint_limits
                lo, hi = t.leg.valid_range(margin)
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
