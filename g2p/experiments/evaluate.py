"""The evaluate stage: run a shard of an experiment's trials in lockstep and log every frame."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa

from g2p.artifacts import schema as S
from g2p.artifacts.parquet import provenance, write_table
from g2p.config import config_hash
from g2p.experiments.spec import RunSpec, experiment_runs
from g2p.inverse_map import MapBank
from g2p.plant import Leg
from g2p.progress import Progress
from g2p.simulate import Result, Trial, simulate


def to_trials(cfg: dict, runs: Sequence[RunSpec], map_index: Sequence[int] | None = None) -> list[Trial]:
    return [
        Trial(r.reference, Leg.load(r.plant, cfg["plant"]), r.controller,
              map_index=0 if map_index is None else int(map_index[i]), P=r.P, I=r.I, delay=r.delay,
              label=f"{r.experiment}/trial {r.trial}/{r.controller}{'/' + r.condition if r.condition else ''}")
        for i, r in enumerate(runs)
    ]


def frames_table(runs: Sequence[RunSpec], result: Result, dt: float, map_names: Sequence[str],
                 refinement: Sequence[int] | int = 0) -> pa.Table:
    """Long table of every frame of every run (schema `S.RAW_SCHEMA`)."""
    lengths = np.array([len(a) for a in result.actual])
    rep = lambda vals, dtype=None: np.repeat(np.asarray(vals, dtype=dtype), lengths)  # noqa: E731

    def rep_str(vals: Sequence[str]) -> pa.Array:
        # Repeat codes, not Python strings: arrow expands the few distinct values in C++.
        uniq, codes = np.unique(np.asarray(vals, dtype=object).astype(str), return_inverse=True)
        return pa.DictionaryArray.from_arrays(pa.array(np.repeat(codes.astype(np.int32), lengths)),
                                              pa.array(uniq.tolist(), pa.string())).cast(pa.string())

    refs = np.broadcast_to(np.asarray(refinement), (len(runs),))
    frame = np.concatenate([np.arange(n, dtype=np.int32) for n in lengths])
    cols = {
        S.EXPERIMENT: rep_str([r.experiment for r in runs]),
        S.TRIAL: rep([r.trial for r in runs], np.int32),
        S.CONTROLLER: rep_str([r.controller for r in runs]),
        S.CONDITION: rep_str([r.condition for r in runs]),
        S.CONDITION_VALUE: rep([r.condition_value for r in runs], float),
        S.MAP: rep_str(list(map_names)),
        S.REFINEMENT: rep(refs, np.int32),
        S.PLANT: rep_str([r.plant for r in runs]),
        S.FRAME_INDEX: frame,
        S.TIMESTAMP: (frame + 1) * dt,
    }
    for group, arrs in ((S.Q_DES, result.desired), (S.Q, result.actual), (S.ACT, result.activations),
                        (S.QD_CMD, result.commanded_velocity)):
        stacked = np.concatenate(arrs).astype(np.float32)
        for i, c in enumerate(group):
            cols[c] = stacked[:, i]
    ch = np.concatenate(result.chassis).astype(np.float32)
    cols[S.CHASSIS[0]], cols[S.CHASSIS[1]] = ch[:, 0], ch[:, 2]
    cols[S.DIVERGED] = rep([d is not None for d in result.diverged], bool)
    return pa.Table.from_pydict(cols, schema=S.RAW_SCHEMA)


def run_evaluate(cfg: dict, name: str, trials: Sequence[int], map_path: str | Path, out: str | Path) -> Path:
    """Simulate `trials` of experiment `name` (all their runs in one lockstep batch)."""
    runs = list(experiment_runs(cfg, name, trials))
    maps = MapBank.load(map_path)
    prog = Progress(f"evaluate {name} trials {trials[0]}..{trials[-1]} ({len(runs)} runs)")
    result = simulate(to_trials(cfg, runs), maps, divergence_warnings=cfg["plant"]["divergence_warnings"],
                      check_every=cfg["pipeline"]["check_every"], progress=prog)
    for i, why in enumerate(result.diverged):
        if why is not None:
            prog.note(f"DIVERGED {result.labels[i]}: {why}")
    prog.note(f"{result.steps} physics steps")
    table = frames_table(runs, result, float(cfg["plant"]["timestep"]), ["main"] * len(runs))
    meta = provenance(config_hash({k: cfg[k] for k in ("plant", "controller", "task")} | {"experiment": cfg["experiment"][name]}),
                      cfg["seed"], {"experiment": name, "trials": list(trials), "physics_steps": result.steps,
                                    "diverged": [[result.labels[i], w] for i, w in enumerate(result.diverged) if w]})
    return write_table(table, out, meta)
