"""The evaluate stage: run a shard of an experiment (its learners x its trials) in lockstep and log
every frame."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from g2p.artifacts import schema as S
from g2p.artifacts.parquet import ParquetSink, corrupt, provenance, read_table
from g2p.artifacts.runs import RUN_ID, Shared, footer_digest, shared_meta
from g2p.config import config_hash
from g2p.experiments.spec import (
    RunSpec,
    borrowed_conditions,
    computed,
    experiment_runs,
    link_inertia,
    plant_cfg,
    simulation_options,
)
from g2p.inverse_map import MapBank
from g2p.pipeline import log_rollout
from g2p.plant import Leg
from g2p.progress import Progress
from g2p.simulate import Result, Trial, simulate


def run_label(r: RunSpec, map_name: str = "") -> str:
    """A run's name for progress lines and error messages (its identity is the key columns)."""
    parts = [r.experiment, f"trial {r.trial}", f"learner {r.learner}", r.controller, r.condition, map_name]
    return "/".join(p for p in parts if p)


def to_trials(cfg: dict, runs: Sequence[RunSpec], map_index: Sequence[int], plant: dict | None = None) -> list[Trial]:
    plant = plant or cfg["plant"]
    legs = {v: Leg.load(v, plant) for v in dict.fromkeys(r.plant for r in runs)}  # one per variant (the same cached model)
    return [Trial(r.reference, legs[r.plant], r.controller, map_index=int(map_index[i]), P=r.P, I=r.I,
                  delay=r.delay, label=run_label(r)) for i, r in enumerate(runs)]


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
        S.LEARNER: rep([r.learner for r in runs], np.int32),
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
    cols[S.QD_CMD_OUTSIDE] = np.concatenate(result.outside_training)
    cols[S.DIVERGED] = rep([d is not None for d in result.diverged], bool)
    cols[S.DIVERGENCE_REASON] = rep_str([d or "" for d in result.diverged])
    return pa.Table.from_pydict(cols, schema=S.RAW_SCHEMA)


def subset(result: Result, idx: Sequence[int]) -> Result:
    """The runs at `idx` of a result (lists are sliced, nothing is copied)."""
    pick = lambda vals: [vals[i] for i in idx]  # noqa: E731
    return Result(pick(result.desired), pick(result.actual), pick(result.activations),
                  pick(result.commanded_velocity), pick(result.chassis), pick(result.diverged),
                  pick(result.outside_training), labels=pick(result.labels),
                  steps=int(sum(len(result.actual[i]) for i in idx)))


def write_frames(sink: ParquetSink, runs: Sequence[RunSpec], result: Result, dt: float, map_names: Sequence[str],
                 refinement: Sequence[int] | int = 0, runs_per_group: int = 50) -> None:
    """Append every run's frames to `sink`, a row group per `runs_per_group` runs (bounded memory)."""
    refs = np.broadcast_to(np.asarray(refinement), (len(runs),))
    for s in range(0, len(runs), runs_per_group):
        idx = range(s, min(s + runs_per_group, len(runs)))
        sink.write(frames_table([runs[i] for i in idx], subset(result, idx), dt, [map_names[i] for i in idx],
                                refinement=refs[list(idx)]))


def shared_sources(cfg: dict, name: str, runs: Sequence[RunSpec], sources: dict[str, Sequence[str | Path]]
                   ) -> tuple[list[Shared], list[list]]:
    """Where those of experiment `name`'s `runs` that another experiment computes
    (`spec.borrowed_conditions`) are stored: one `Shared` per source shard of `sources[experiment]`
    that holds some, checked to hold every one; and their divergences ([run label, why]),
    labelled as this experiment's runs. Only the key columns of the sources are read."""
    borrowed = borrowed_conditions(cfg, name)
    wanted = {}  # source experiment -> [(controller, the source's condition, this condition, its value, runs)]
    for (ctrl, cond), (src, src_cond) in sorted(borrowed.items()):
        group = [r for r in runs if (r.controller, r.condition) == (ctrl, cond)]
        if not group:
            continue
        if src not in sources:
            raise ValueError(f"experiment {name}: its {ctrl} loop runs ({cond or 'default'}) are experiment {src}'s; "
                             f"give {src}'s raw shards")
        wanted.setdefault(src, []).append((ctrl, src_cond, cond, float(group[0].condition_value), group))
    by_key = {(r.trial, r.learner, r.controller, r.condition): r for r in runs}
    shared, diverged, found = [], [], set()
    cols = [*RUN_ID, S.EXPERIMENT, S.DIVERGED, S.DIVERGENCE_REASON]
    for src, borrows in sorted(wanted.items()):
        labels = {(ctrl, sc): (cond, value) for ctrl, sc, cond, value, _ in borrows}
        back = {(ctrl, sc): cond for ctrl, sc, cond, _, _ in borrows}
        # One read of each shard's key columns for everything it gives, one row per run.
        filters = [[(S.TRIAL, "in", sorted({r.trial for r in group})), (S.LEARNER, "in", sorted({r.learner for r in group})),
                    (S.CONTROLLER, "=", ctrl), (S.CONDITION, "=", sc), (S.FRAME_INDEX, "=", 0)]
                   for ctrl, sc, _, _, group in borrows]  # a run's first frame: its keys and divergence
        for path in sources[src]:
            read = read_table(path, columns=cols, filters=filters)
            foreign = sorted(set(pc.unique(read[S.EXPERIMENT]).to_pylist()) - {src})
            if foreign:  # a shard of another experiment put in its place: its runs are not these
                raise corrupt(path, f"it holds runs of experiments {foreign}, where experiment {src}'s runs were due "
                                    f"(experiment {name} shares them)")
            here = {(t, m, c, back[(c, sc)]) for t, m, c, sc in zip(*(read[c].to_pylist() for c in RUN_ID))} & set(by_key)
            if not here:
                continue
            if here & found:  # one source shard given twice, or two holding the same run
                raise ValueError(f"experiment {name}: the runs {sorted(here & found)[:3]} (trial, learner, controller, "
                                 f"condition) are in two of the shards given for experiment {src}: {path} and another; "
                                 f"give each shard once")
            pairs = frozenset((t, m) for t, m, _, _ in here)
            whole = {(t, m, c, cond) for t, m in pairs for (c, _), (cond, _) in labels.items()}
            if here != whole:  # a reader takes each (trial, learner) of a source whole
                raise corrupt(path, f"it holds only some of the runs of experiment {src} that experiment {name} shares, "
                                    f"e.g. not {sorted(whole - here)[:3]} (trial, learner, controller, condition)")
            found |= here
            shared.append(Shared(Path(path), footer_digest(path), src, labels, pairs))
            bad = read.filter(read[S.DIVERGED])
            for t, m, c, sc, why in set(zip(*(bad[k].to_pylist() for k in (*RUN_ID, S.DIVERGENCE_REASON)))):
                if (t, m, c, back[(c, sc)]) in by_key:
                    diverged.append([run_label(by_key[(t, m, c, back[(c, sc)])]), why])
    want = {k for k, r in by_key.items() if (r.controller, r.condition) in borrowed}
    if found != want:
        missing = sorted(want - found)[:3]
        raise ValueError(f"experiment {name}: {len(want)} runs are shared with other experiments' raw shards "
                         f"{sorted(sources)}, {len(want - found)} are not there (e.g. trial, learner, controller, "
                         f"condition {missing}); rerun their evaluate jobs")
    return shared, sorted(diverged)


def learner_map(cfg: dict, learner: int, path: str | Path, inertia: str) -> MapBank:
    """Learner `learner`'s main map from `path`, refused (CorruptArtifactError naming the file) when
    the file says it is another's: a map trained under another seed key or study seed, or from the
    babbling of another plant's link inertia or of another duration."""
    from g2p.experiments.spec import main_map_identity

    bank = MapBank.load(path)
    want = main_map_identity(cfg, learner, inertia)
    have = {k: bank.meta.get(k) for k in want}
    if have != want:
        said = ", ".join(f"{k} {have[k]}" for k in want)
        needed = ", ".join(f"{k} {want[k]}" for k in want if have[k] != want[k])
        raise corrupt(path, f"it holds the map of {said}, where learner {learner} needs {needed} (a map of another "
                            f"learner, study or plant)")
    return bank


def run_evaluate(cfg: dict, name: str, shard_learners: Sequence[int], trials: Sequence[int],
                 map_paths: Sequence[str | Path], out: str | Path,
                 sources: dict[str, Sequence[str | Path]] | None = None) -> Path:
    """Simulate `trials` of experiment `name` under each learner of the shard (all runs in one
    lockstep batch); `map_paths[i]` is learner `shard_learners[i]`'s map. The runs another
    experiment computes are neither simulated nor stored again: the shard names them in its raw
    shards `sources` (`shared_sources`, read back by `g2p.artifacts.runs`)."""
    if len(map_paths) != len(shard_learners):
        raise ValueError(f"{len(map_paths)} map files for {len(shard_learners)} learners {list(shard_learners)}")
    every = list(experiment_runs(cfg, name, trials, learner_ids=shard_learners))
    runs = computed(cfg, name, every)
    shared, shared_diverged = shared_sources(cfg, name, every, sources or {})
    inertia = link_inertia(cfg, name)
    maps = MapBank.concat([learner_map(cfg, int(m), p, inertia) for m, p in zip(shard_learners, map_paths)])
    slot = {int(m): i for i, m in enumerate(shard_learners)}
    plant = plant_cfg(cfg, inertia)
    prog = Progress(f"evaluate {name} learners {list(shard_learners)} trials {trials[0]}..{trials[-1]} ({len(runs)} runs)")
    result = simulate(to_trials(cfg, runs, [slot[r.learner] for r in runs], plant), maps,
                      **simulation_options(cfg), progress=prog) if runs else None
    diverged = [] if result is None else [[result.labels[i], w] for i, w in enumerate(result.diverged) if w]
    for label, why in diverged:
        prog.note(f"DIVERGED {label}: {why}")
    steps = 0 if result is None else result.steps
    n_shared = len(every) - len(runs)
    prog.note(f"{steps} physics steps" + (f"; {n_shared} runs shared with {sorted({s.experiment for s in shared})} "
                                          f"(stored there)" if shared else ""))
    # In a pipeline job `cfg` holds exactly the sections the job depends on (its rule's params).
    meta = provenance(config_hash(cfg), cfg["seed"], {"experiment": name, "trials": list(trials), "learners": list(shard_learners),
                                    "maps": [str(p) for p in map_paths]})
    order = [(r.trial, r.learner, r.controller, r.condition) for r in every]
    with ParquetSink(out, S.RAW_SCHEMA, meta, **S.RAW_WRITE_OPTIONS) as sink:
        if result is not None:
            write_frames(sink, runs, result, float(cfg["plant"]["timestep"]), ["main"] * len(runs))
            log_rollout(result.timing["rollout"], result.timing["rollout_steps"])  # for the report's floor (not in the artifact)
        return sink.close({"g2p.physics_steps": str(steps), "g2p.diverged": json.dumps(diverged + shared_diverged),
                           **shared_meta(out, name, shared, order)})
