"""Learning from each experience: refinement studies with an open-loop and a closed-loop map.

A learner is one (trial, babbling duration): it babbles, trains an initial map, and copies it
into an `ol_map` and a `cl_map`. At every refinement r = 1..R each learner runs its configured
(controller, map) rows; the ol_map is then refit (warm start) on its open-loop run and the
cl_map on its closed-loop run, each on its own cumulative data: the babbling samples, always
kept, plus every earlier run of its own loop with the first `drop_fraction` of the run dropped.

All learners of a job run their runs in one lockstep batch and refit all their maps as one
batched training computation.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa

from g2p.artifacts import schema as S
from g2p.artifacts.parquet import ParquetSink, provenance, write_table
from g2p.babbling import babbling_activations, play_open_loop
from g2p.config import config_hash
from g2p.experiments.evaluate import run_label, write_frames
from g2p.experiments.spec import (
    CLOSED,
    MAPS,
    TRAINS_ON,
    RunSpec,
    job_reference,
    refinement_rows_error,
    simulation_options,
)
from g2p.inverse_map import MapBank, init_maps
from g2p.kinematics import kinematics
from g2p.pipeline import log_rollout
from g2p.plant import Leg
from g2p.progress import Progress
from g2p.simulate import Trial, simulate
from g2p.streams import cfg_rng
from g2p.training import columns_dataset, train


def refinement_data(actual: np.ndarray, activations: np.ndarray, dt: float, drop_fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """A run's training samples: (actual kinematics, applied activations) without its first share.

    actual: (N, 2) angles; activations: (N, 3). Returns ((M, 6), (M, 3)), M = N - round(f N).
    """
    if not 0.0 <= drop_fraction < 1.0:
        raise ValueError(f"drop_fraction must be in [0, 1), got {drop_fraction}")
    if actual.shape[0] != activations.shape[0]:
        raise ValueError(f"angles ({actual.shape[0]}) and activations ({activations.shape[0]}) differ in length")
    drop = int(round(drop_fraction * actual.shape[0]))
    return kinematics(actual, dt)[drop:], np.asarray(activations)[drop:]


@dataclass
class Learner:
    trial: int
    duration: float
    # Each map's growing data pool is kept in the trainer's precision (`map.dtype`) and layout
    # (samples as columns, `g2p.training.columns_dataset`): a refit reads the pool itself, the
    # trainer makes no copy of it, and a float32 pool is half the memory.
    dtype: np.dtype = np.dtype(np.float64)
    pool: dict = field(default_factory=dict)  # map name -> list of (N_IN + N_OUT, n) blocks

    @property
    def condition(self) -> str:
        return f"babbling={self.duration:g}s"

    def key(self, *extra: int) -> list[int]:
        return [self.trial, int(round(self.duration * 1000)), *extra]

    def add(self, m: str, block: np.ndarray) -> None:
        """Append a block of samples (`samples_block`'s, in the pool's dtype: kept, not copied) to map m's pool."""
        if block.dtype != self.dtype:
            raise TypeError(f"a pool block must be {self.dtype}, got {block.dtype}")
        self.pool.setdefault(m, []).append(block)

    def dataset(self, m: str) -> tuple[np.ndarray, np.ndarray]:
        """Map m's whole pool as one (x, y) pair of column views; the pool keeps that one block (its
        blocks are merged when a new one came), so a refit holds the pool once, not the blocks and a copy."""
        if len(self.pool[m]) > 1:
            self.pool[m] = [np.concatenate(self.pool[m], axis=1)]
        return columns_dataset(self.pool[m][0])


def samples_block(x: np.ndarray, y: np.ndarray, dtype: np.dtype) -> np.ndarray:
    """Samples x (n, N_IN), y (n, N_OUT) as one (N_IN + N_OUT, n) block of `dtype` (samples as columns)."""
    return np.ascontiguousarray(np.hstack([x, y]).T, dtype=dtype)


def run_refinement(cfg: dict, name: str, trials: Sequence[int], out_runs: str | Path, out_loss: str | Path) -> dict:
    """Run a shard of a refinement experiment; write raw frame logs and loss curves.

    Returns the wall-time split (physics, control, training, io, babbling) in seconds.
    """
    exp = cfg["experiment"][name]
    number, R = int(exp["number"]), int(exp["refinements"])
    rows = [tuple(r) for r in exp["rows"]]
    bad = refinement_rows_error(name, rows)
    if bad:
        raise ValueError(bad)
    dt = float(cfg["plant"]["timestep"])
    bab, mcfg = cfg["babbling"], cfg["map"]
    learners = [Learner(t, float(d), np.dtype(mcfg["dtype"])) for t in trials for d in exp["babbling_durations"]]
    prog = Progress(f"refine {name} trials {trials[0]}..{trials[-1]} ({len(learners)} learners x {R} refinements)")
    # training: the refits; initial_training: each learner's first map, reported apart.
    timing = dict.fromkeys(("babbling", "initial_training", "physics", "control", "training", "io"), 0.0)
    rollout = {"seconds": 0.0, "steps": 0}  # the open loops mujoco.rollout played (g2p.pipeline.log_rollout)

    # Babbling, batched per duration through mujoco.rollout.
    t0 = time.perf_counter()
    bleg = Leg.load(bab["plant"], cfg["plant"])
    babble_steps = 0
    for dur in sorted({learner.duration for learner in learners}):
        group = [learner for learner in learners if learner.duration == dur]
        n_steps = int(round(dur / dt))
        acts = np.stack([babbling_activations(cfg_rng(cfg, "refine_babble", number, *learner.key()), n_steps, bleg.model.nu,
                                              bab["switch_probability"], bab["initial_level"]) for learner in group])
        q = play_open_loop(bleg, acts)
        babble_steps += acts.shape[0] * n_steps
        if not np.all(np.isfinite(q)):
            raise FloatingPointError(f"babbling diverged for experiment {name}, duration {dur} s")
        for learner, qi, ai in zip(group, q, acts):
            # one copy in the pool's dtype, shared by both maps' pools (merging never writes into a block)
            block = samples_block(kinematics(qi, dt)[bab["drop_samples"]:], ai[bab["drop_samples"]:], learner.dtype)
            for m in MAPS:
                learner.add(m, block)
    timing["babbling"] = time.perf_counter() - t0

    # Initial maps: one per learner, copied into ol_map and cl_map (same weights and state).
    t0 = time.perf_counter()
    init = init_maps(len(learners), [cfg_rng(cfg, "refine_init", number, *learner.key()) for learner in learners],
                     mcfg["hidden"], mcfg["dtype"])
    shuffles = {(i, m): cfg_rng(cfg, "refine_shuffle", number, *learner.key(j))
                for i, learner in enumerate(learners) for j, m in enumerate(MAPS)}
    res = train(init, [learner.dataset(MAPS[0]) for learner in learners], [shuffles[(i, MAPS[0])] for i in range(len(learners))], mcfg)
    # Map bank layout: index 2*i is learner i's ol_map, 2*i + 1 its cl_map.
    bank = MapBank.concat([res.maps.select([i, i]) for i in range(len(learners))])
    loss_rows: list[dict] = []
    for i, learner in enumerate(learners):
        for m in MAPS:
            _loss_rows(loss_rows, name, learner, m, 0, res.loss_curves[i], learner.dataset(m)[0].shape[0])
    timing["initial_training"] = time.perf_counter() - t0
    prog.note(f"babbled and trained {len(learners)} initial maps")

    legs = Leg.load(exp["plant"], cfg["plant"])
    # In a pipeline job `cfg` holds exactly the sections the job depends on (its rule's params).
    base_meta = provenance(config_hash(cfg), cfg["seed"], {"experiment": name, "trials": list(trials)})
    sink = ParquetSink(out_runs, S.RAW_SCHEMA, base_meta, **S.RAW_WRITE_OPTIONS)
    try:
        steps = _refinement_rounds(cfg, name, learners, bank, shuffles, rows, legs, sink, loss_rows, timing, rollout,
                                   prog)
    except BaseException:
        sink.abort()
        raise
    t0 = time.perf_counter()
    extra = {"g2p.physics_steps": str(steps + babble_steps)}  # wall times go to the log (below), not the bytes
    log_rollout(rollout["seconds"], rollout["steps"])
    sink.close(extra)
    write_table(pa.Table.from_pylist(loss_rows, schema=S.LOSS_SCHEMA), out_loss, {**base_meta, **extra})
    timing["io"] += time.perf_counter() - t0
    prog.note("timing " + ", ".join(f"{k} {v:.1f}s" for k, v in timing.items()) + f"; {steps + babble_steps} physics steps")
    return timing


def _refinement_rounds(cfg: dict, name: str, learners: list[Learner], bank: MapBank, shuffles: dict, rows: list,
                       legs: Leg, sink: ParquetSink, loss_rows: list, timing: dict, rollout: dict,
                       prog: Progress) -> int:
    """Run refinements 1..R: every learner's rows in one lockstep batch, then one batched refit."""
    exp = cfg["experiment"][name]
    number, R = int(exp["number"]), int(exp["refinements"])
    dt = float(cfg["plant"]["timestep"])
    mcfg, ctrl = cfg["map"], cfg["controller"]
    drop_fraction = float(cfg["refinement"]["drop_fraction"])
    steps = 0
    for r in range(1, R + 1):
        runs, trials_, map_names = [], [], []
        for i, learner in enumerate(learners):
            ref, params = job_reference(cfg, name, learner.trial, draw=r if exp["new_task_each_refinement"] else 0)
            for c, m in rows:
                spec = RunSpec(name, learner.trial, c, learner.condition, learner.duration, exp["plant"], np.asarray(ctrl["P"], float),
                               np.asarray(ctrl["I"], float), int(ctrl["delay"]) if c == CLOSED else 0, ref, params,
                               learner=learner.trial)
                runs.append(spec)
                map_names.append(m)
                trials_.append(Trial(ref, legs, c, map_index=2 * i + MAPS.index(m), P=spec.P, I=spec.I,
                                     delay=spec.delay, label=f"{run_label(spec, m)}/refinement {r}"))
        result = simulate(trials_, bank, **simulation_options(cfg))
        timing["physics"] += result.timing["physics"]
        timing["control"] += result.timing["control"]
        rollout["seconds"] += result.timing["rollout"]
        rollout["steps"] += result.timing["rollout_steps"]
        steps += result.steps
        for j, why in enumerate(result.diverged):
            if why:
                prog.note(f"DIVERGED {result.labels[j]}: {why}")
        t0 = time.perf_counter()
        write_frames(sink, runs, result, dt, map_names, refinement=r)
        timing["io"] += time.perf_counter() - t0
        if r == R:
            break  # the last run is scored, not learned from
        # Refit every map on its own loop's run (maps whose run diverged keep their data and weights).
        t0 = time.perf_counter()
        refit, data, rngs = [], [], []
        for i, learner in enumerate(learners):
            for m in MAPS:
                j = next(k for k, (run, mn) in enumerate(zip(runs, map_names))
                         if mn == m and run.controller == TRAINS_ON[m] and run.trial == learner.trial and run.condition == learner.condition)
                if result.diverged[j]:
                    continue
                xk, yk = refinement_data(result.actual[j], result.activations[j], dt, drop_fraction)
                learner.add(m, samples_block(xk, yk, learner.dtype))
                refit.append(2 * i + MAPS.index(m))
                data.append(learner.dataset(m))
                rngs.append(shuffles[(i, m)])
        if refit:
            sub = bank.select(refit)
            if not cfg["refinement"]["warm_start"]:
                # keyed by the learner and map (as refine_shuffle), not by the slot: a slot is a
                # place in this job's bank, and the same slot of another shard is another learner
                sub = init_maps(len(refit), [cfg_rng(cfg, "refine_reinit", number, *learners[k // 2].key(k % 2), r)
                                             for k in refit], mcfg["hidden"], mcfg["dtype"])
            out = train(sub, data, rngs, mcfg)
            bank.assign(refit, out.maps)
            for k, idx in enumerate(refit):
                learner = learners[idx // 2]
                _loss_rows(loss_rows, name, learner, MAPS[idx % 2], r, out.loss_curves[k], data[k][0].shape[0])
        timing["training"] += time.perf_counter() - t0
        prog(r, R)
    return steps


def _loss_rows(rows: list, name: str, learner: Learner, m: str, r: int, curve: np.ndarray, samples: int) -> None:
    for e, loss in enumerate(curve):
        rows.append({S.EXPERIMENT: name, S.TRIAL: learner.trial, S.CONDITION: learner.condition, S.MAP: m,
                     S.REFINEMENT: r, S.EPOCH: e + 1, S.LOSS: float(loss), S.SAMPLES: samples})
