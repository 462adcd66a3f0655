"""Select one trial's runs from an experiment's raw frame logs, refusing logs that cannot be drawn.

A run is one (controller, condition, map, refinement) of the trial. Runs of the same
(controller, condition, map) at successive refinements form a track; a recording draws one leg
per track and plays its refinements one after another.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from g2p.artifacts import schema as S
from g2p.artifacts.parquet import read_meta
from g2p.artifacts.runs import read_runs
from g2p.record.settings import RecordError


@dataclass
class RunLog:
    """One run's frames, sorted by frame_index; `signals` maps a raw-log column to (N,) values."""

    experiment: str
    trial: int
    controller: str
    condition: str
    map: str
    refinement: int
    plant: str
    frame_index: np.ndarray
    timestamp: np.ndarray
    signals: dict[str, np.ndarray]

    @property
    def n_frames(self) -> int:
        return int(self.frame_index.shape[0])

    def column(self, name: str) -> np.ndarray:
        return self.signals[name]

    def stack(self, names: Sequence[str]) -> np.ndarray:
        return np.column_stack([self.signals[c] for c in names])


@dataclass
class Track:
    """The runs of one (controller, condition, map) at the selected refinements, in order."""

    controller: str
    condition: str
    map: str
    runs: list[RunLog] = field(default_factory=list)
    # False when every track of the recording has this condition, so naming it tells nothing.
    show_condition: bool = True

    @property
    def label(self) -> str:
        """Human-readable name: controller, then map (unless "main") and condition if any."""
        parts = [self.controller]
        if self.map != "main":
            parts.append(self.map)
        if self.condition and self.show_condition:
            parts.append(self.condition)
        return " ".join(parts)

    @property
    def slug(self) -> str:
        """The label as one entity-path part (letters, digits, `_`, `-`, `.` only)."""
        return "".join(ch if ch.isalnum() or ch in "_-." else "_" for ch in self.label.replace(" ", "_"))


def shard_paths(data_dir: str | Path, experiment: str) -> list[Path]:
    """The raw-log shards of an experiment under <data_dir>/runs/<experiment>/."""
    folder = Path(data_dir) / "runs" / experiment
    paths = sorted(folder.glob("shard_*.parquet"))
    if not paths:
        have = sorted(p.name for p in (Path(data_dir) / "runs").glob("*") if p.is_dir())
        raise RecordError(f"no raw logs for experiment {experiment!r}: {folder}/shard_*.parquet does not exist "
                          f"(experiments with logs under {Path(data_dir) / 'runs'}: {have}); make them first: "
                          f"`snakemake --cores all data/metrics/{experiment}.parquet` in the working directory whose "
                          f"data folder {str(data_dir)!r} is")
    return paths


# The learner column (which main map ran the run); logs written before it hold learner 0 only.
LEARNER = getattr(S, "LEARNER", "learner")
REASON = getattr(S, "DIVERGENCE_REASON", "divergence_reason")


def _has_learner(paths: Sequence[Path]) -> bool:
    return all(LEARNER in pq.read_schema(p).names for p in paths)


def _read(paths: Sequence[Path], trial: int, refinements: Sequence[int] | None, learner: int | None) -> pa.Table:
    filters = [(S.TRIAL, "=", int(trial))]
    if learner is not None:
        filters.append((LEARNER, "=", int(learner)))
    if refinements is not None:
        filters.append((S.REFINEMENT, "in", [int(r) for r in refinements]))
    parts = [read_runs(p, filters=filters) for p in paths]
    return pa.concat_tables(parts) if parts else pa.table({})


def _logged(paths: Sequence[Path], column: str, trial: int | None = None) -> list:
    vals: set = set()
    for p in paths:
        t = read_runs(p, columns=list(dict.fromkeys([S.TRIAL, column])))
        if trial is not None:
            t = t.filter(pc.equal(t[S.TRIAL], trial))
        vals |= set(pc.unique(t[column]).to_pylist())
    return sorted(vals)


def _divergence_reasons(paths: Sequence[Path]) -> dict[str, str]:
    out: dict[str, str] = {}
    for p in paths:
        try:
            out.update(dict(json.loads(read_meta(p).get("g2p.diverged", "[]"))))
        except (ValueError, TypeError):
            continue  # a malformed note only loses the reason text; the diverged flag still stops the recording
    return out


class DivergedRun(RecordError):
    """The run diverged: its log is NaN from the divergence on."""


DIVERGED_POLICIES = ("fail", "skip")


@dataclass
class Selection:
    """The tracks to draw and, under the "skip" policy, why each left-out track was left out."""

    tracks: list[Track]
    skipped: list[str]


def load_tracks(paths: Sequence[str | Path], experiment: str, trial: int,
                refinements: Sequence[int] | None = None, diverged: str = "fail", learner: int | None = None) -> Selection:
    """The tracks of `trial`, each run checked to be complete and finite.

    refinements: the refinement indices to keep (None: every logged one). learner: the runs of
    that learner only (evaluation experiments; None: the trial's own, as in refinement studies;
    a log without the learner column holds learner 0 only). diverged: "fail"
    raises on a diverged run; "skip" leaves out the track it belongs to (and still raises if
    nothing is left). Raises RecordError when the trial or a refinement is not logged, a run
    holds non-finite values without being marked diverged, its frames are not 0..N-1, or a
    track misses one of the selected refinements.
    """
    if diverged not in DIVERGED_POLICIES:
        raise RecordError(f"diverged={diverged!r}; allowed: {list(DIVERGED_POLICIES)}")
    paths = [Path(p) for p in paths]
    if not paths:
        raise RecordError(f"no raw-log files given for experiment {experiment!r}")
    for p in paths:
        if not p.exists():
            raise RecordError(f"raw log {p} does not exist")
    if learner is not None and not _has_learner(paths):
        if learner != 0:
            raise RecordError(f"learner {learner} of experiment {experiment!r}: its raw logs have no {LEARNER!r} column "
                              f"(written before learners), so they hold learner 0 only")
        learner = None
    table = _read(paths, trial, refinements, learner)
    if table.num_rows == 0:
        if learner is not None and learner not in _logged(paths, LEARNER):
            raise RecordError(f"learner {learner} of experiment {experiment!r} is not in its raw logs; logged learners: "
                              f"{_span(_logged(paths, LEARNER))}")
        trials = _logged(paths, S.TRIAL)
        if trial not in trials:
            raise RecordError(f"trial {trial} of experiment {experiment!r} is not in its raw logs; logged trials: "
                              f"{_span(trials)}")
        raise RecordError(f"refinement(s) {list(refinements or [])} of experiment {experiment!r} trial {trial} are not "
                          f"logged; logged refinements: {_logged(paths, S.REFINEMENT, trial)}")
    names = set(pc.unique(table[S.EXPERIMENT]).to_pylist())
    if names != {experiment}:
        raise RecordError(f"the raw logs given for experiment {experiment!r} hold runs of {sorted(names)}")
    reasons = _divergence_reasons(paths)
    cols = {c: table[c].to_numpy(zero_copy_only=False) for c in table.column_names}
    keys = np.stack([cols[S.CONTROLLER].astype(str), cols[S.CONDITION].astype(str), cols[S.MAP].astype(str),
                     cols[S.REFINEMENT].astype(str)], axis=1)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    tracks: dict[tuple[str, str, str], Track] = {}
    skipped: dict[tuple[str, str, str], str] = {}
    # Runs in the order the log holds them (open loop first, then each condition), not sorted by name.
    for g in np.argsort(first):
        rows = np.flatnonzero(inverse == g)
        rows = rows[np.argsort(cols[S.FRAME_INDEX][rows], kind="stable")]
        run = RunLog(experiment, int(trial), str(cols[S.CONTROLLER][rows[0]]), str(cols[S.CONDITION][rows[0]]),
                     str(cols[S.MAP][rows[0]]), int(cols[S.REFINEMENT][rows[0]]), str(cols[S.PLANT][rows[0]]),
                     cols[S.FRAME_INDEX][rows].astype(np.int64), cols[S.TIMESTAMP][rows].astype(float),
                     {c: cols[c][rows].astype(float) for c in S.SIGNALS})
        key = (run.controller, run.condition, run.map)
        why = [w for w in cols.get(REASON, np.array([], str))[rows] if w] if REASON in cols else []
        try:
            _check_run(run, bool(cols[S.DIVERGED][rows].any()), reasons, why[0] if why else None)
        except DivergedRun as exc:
            if diverged == "fail":
                raise
            skipped.setdefault(key, str(exc))
        tracks.setdefault(key, Track(*key)).runs.append(run)
    # A leg plays through every selected refinement, so one diverged run leaves out its whole track.
    out = [t for k, t in tracks.items() if k not in skipped]
    if not out:
        raise RecordError(f"nothing to record for {experiment} trial {trial}: every run was left out; "
                          + "; ".join(skipped.values()))
    if len({t.condition for t in out}) == 1:
        for t in out:
            t.show_condition = False
    wanted = sorted({r.refinement for t in out for r in t.runs})
    for t in out:
        t.runs.sort(key=lambda r: r.refinement)
        have = [r.refinement for r in t.runs]
        if have != wanted:
            raise RecordError(f"{experiment} trial {trial} {t.label}: logged at refinements {have}, but the other runs "
                              f"are at {wanted}; a recording plays every leg through the same refinements")
    for ref in wanted:
        lengths = {t.label: r.n_frames for t in out for r in t.runs if r.refinement == ref}
        if len(set(lengths.values())) > 1:
            raise RecordError(f"{experiment} trial {trial} refinement {ref}: runs of one task differ in length "
                              f"({lengths} frames), so they cannot play side by side")
    return Selection(out, list(skipped.values()))


def run_name(run: RunLog) -> str:
    cond = f"/{run.condition}" if run.condition else ""
    ref = f"/refinement {run.refinement}" if run.refinement else ""
    return f"{run.experiment}/trial {run.trial}/{run.controller}{cond}/map {run.map}{ref}"


def _check_run(run: RunLog, diverged: bool, reasons: dict[str, str], logged: str | None) -> None:
    """logged: the run's divergence_reason column (logs before that column: the file's note)."""
    name = run_name(run)
    if diverged:
        label = f"{run.experiment}/trial {run.trial}/{run.controller}{'/' + run.condition if run.condition else ''}"
        why = logged or reasons.get(label, "no reason logged")
        raise DivergedRun(f"cannot record {name}: the run diverged ({why}); its log is NaN from the divergence on, "
                          f"so there is no motion to draw")
    bad = [c for c, v in run.signals.items() if not np.all(np.isfinite(v))]
    if bad:
        raise RecordError(f"cannot record {name}: non-finite values in columns {bad}")
    if run.n_frames == 0 or not np.array_equal(run.frame_index, np.arange(run.n_frames)):
        raise RecordError(f"cannot record {name}: its frames are not 0..{run.n_frames - 1} (a truncated or duplicated log)")


def _span(values: list[int]) -> str:
    if values and values == list(range(values[0], values[-1] + 1)) and len(values) > 3:
        return f"{values[0]}..{values[-1]}"
    return str(values)


def spread_conditions(tracks: Sequence[Track], limit: int | None) -> list[Track]:
    """Keep the tracks of at most `limit` sweep conditions, evenly spaced from first to last in
    log (sweep) order; tracks without a condition (the open loop of a sweep) always stay."""
    conds = list(dict.fromkeys(t.condition for t in tracks if t.condition))
    if limit is None or len(conds) <= limit:
        return list(tracks)
    keep = {conds[i] for i in np.unique(np.round(np.linspace(0, len(conds) - 1, limit)).astype(int))}
    return [t for t in tracks if not t.condition or t.condition in keep]
