"""An experiment's raw run logs as every reader sees them: a shard's own frames, and the runs it
shares with an earlier experiment, which are stored once, in that experiment's shard.

Two experiments' runs are one computation when `spec.borrowed_conditions` says so (experiment 8's
open loop and zero delay are experiment 2's two runs, say). The later experiment's evaluate shard
simulates and stores only the others, and names the shared ones in its footer (`SHARED_KEY`): for
each source shard, its path relative to this shard, a SHA-256 of the source's Parquet footer when
this shard was written (so a source rewritten since is refused, never relabelled), how its
conditions are labelled here, and the shard's whole run order. `read_runs` and `iter_shared`
read them back from the source, labelled as this experiment's runs (experiment, condition,
condition value), so that a shard reads exactly as if it had simulated and stored every run.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from g2p.artifacts import schema as S
from g2p.artifacts.parquet import corrupt, filter_columns, read_meta, read_table

SHARED_KEY = "g2p.shared_runs"
# A run of an evaluation shard is one (trial, learner, controller, condition).
RUN_ID = (S.TRIAL, S.LEARNER, S.CONTROLLER, S.CONDITION)
# What the reader needs of every frame to place and relabel it.
_PLACING = (*RUN_ID, S.EXPERIMENT, S.CONDITION_VALUE, S.FRAME_INDEX)


def footer_digest(path: str | Path) -> str:
    """SHA-256 of a Parquet file's footer (its schema, metadata and every column chunk's offsets,
    sizes and statistics): two files with other frames have other footers."""
    with open(path, "rb") as f:
        f.seek(-8, 2)
        n = int.from_bytes(f.read(4), "little")
        f.seek(-8 - n, 2)
        return hashlib.sha256(f.read(n)).hexdigest()


@dataclass(frozen=True)
class Shared:
    """Runs a shard shares with one source shard: `labels` maps the source's (controller,
    condition) to this experiment's (condition, condition value); `runs` are their (trial,
    learner) pairs."""

    file: Path
    digest: str
    experiment: str
    labels: dict[tuple[str, str], tuple[str, float]]
    runs: frozenset[tuple[int, int]]

    def to_json(self, shard: Path) -> dict:
        return {"file": Path(_relpath(self.file, shard.parent)).as_posix(), "sha256": self.digest,
                "experiment": self.experiment,
                "labels": [[c, sc, cond, None if math.isnan(v) else v] for (c, sc), (cond, v) in sorted(self.labels.items())],
                "runs": sorted([list(r) for r in self.runs])}


def _relpath(path: Path, start: Path) -> str:
    return os.path.relpath(os.path.abspath(path), os.path.abspath(start))  # lexical, as the reader joins it


def shared_meta(shard: str | Path, experiment: str, shared: Sequence[Shared], order: Sequence[tuple]) -> dict[str, str]:
    """The footer entry of a shard of `experiment` sharing `shared`, whose runs (its own and the
    shared ones, by RUN_ID) come in `order` (nothing for a shard that shares none)."""
    if not shared:
        return {}
    body = {"experiment": experiment, "sources": [s.to_json(Path(shard)) for s in shared],
            "order": [list(k) for k in order]}
    return {SHARED_KEY: json.dumps(body)}


@dataclass(frozen=True)
class Layout:
    """What a shard's footer says of the runs it shares: its experiment, the sources and the
    position of each run (by RUN_ID) in its run order."""

    experiment: str
    shared: list[Shared]
    order: dict[tuple, int]

    def positions(self, path: Path, keys: Sequence[tuple]) -> np.ndarray:
        try:
            return np.array([self.order[(int(t), int(m), str(c), str(cond))] for t, m, c, cond in keys], dtype=np.int64)
        except KeyError as exc:
            raise corrupt(path, f"run {exc.args[0]} (trial, learner, controller, condition) is not in its run order") from exc


def layout(path: str | Path) -> Layout | None:
    """The runs the raw shard at `path` shares with other shards (None: it shares none)."""
    path = Path(path)
    raw = read_meta(path).get(SHARED_KEY)
    if raw is None:
        return None
    try:
        body = json.loads(raw)
        shared = [Shared(Path(os.path.normpath(path.parent / s["file"])), str(s["sha256"]), str(s["experiment"]),
                         {(str(c), str(sc)): (str(cond), math.nan if v is None else float(v))
                          for c, sc, cond, v in s["labels"]},
                         frozenset((int(t), int(m)) for t, m in s["runs"])) for s in body["sources"]]
        order = {(int(t), int(m), str(c), str(cond)): i for i, (t, m, c, cond) in enumerate(body["order"])}
        return Layout(str(body["experiment"]), shared, order)
    except (ValueError, TypeError, KeyError) as exc:
        raise corrupt(path, f"its {SHARED_KEY} entry cannot be read ({exc})") from exc


def _narrowed(runs: frozenset[tuple[int, int]], filters) -> frozenset[tuple[int, int]]:
    """The (trial, learner) pairs of `runs` that a conjunction `filters` can keep, by its terms on
    trial and learner (the columns a shared run keeps under its new labels): so that a read of
    one trial decodes that trial's shared runs only."""
    if not (isinstance(filters, list) and all(isinstance(f, tuple) and len(f) == 3 for f in filters)):
        return runs  # a disjunction, or an expression: narrowed by nothing here, filtered after reading
    out = set(runs)
    for col, op, val in filters:
        if col in (S.TRIAL, S.LEARNER) and op in ("=", "==", "in"):
            allowed = set(val) if op == "in" else {val}
            i = 0 if col == S.TRIAL else 1
            out = {r for r in out if r[i] in allowed}
    return frozenset(out)


@functools.lru_cache(maxsize=1)
def _source_runs(file: Path, digest: str, labels: tuple, columns: tuple) -> pa.Table:
    """The frames of a source shard's runs of these (controller, condition) `labels`, every trial
    and learner: the shards of one experiment that share runs with one source (a sweep's five,
    say) decode it once between them (a read decodes every row group), in a job that reads them
    all (compute_metrics). Keyed by the source's footer digest, so a rewritten source is read again."""
    pick = [[(S.CONTROLLER, "=", c), (S.CONDITION, "=", sc)] for c, sc in labels]
    return read_table(file, columns=list(columns), filters=pick)


def _source_table(path: Path, s: Shared, columns: list[str], whole: bool = True) -> pa.Table:
    """Shared `s`'s frames (`columns` and what places them) as its source holds them (`whole`:
    they are all the runs the shard shares with that source); refused when the source changed
    since the shard at `path` was written, or lacks some of the runs."""
    if not s.file.is_file():
        raise corrupt(path, f"the runs it shares with {s.file} (experiment {s.experiment}) cannot be read: that file "
                            f"does not exist")
    try:
        digest = footer_digest(s.file)
    except (OSError, ValueError) as exc:
        raise corrupt(s.file, f"its footer cannot be read ({exc}); {path} shares runs stored in it") from exc
    if digest != s.digest:
        raise corrupt(path, f"the runs it shares with {s.file} (experiment {s.experiment}) were read from another "
                            f"version of that file (it was rewritten after this shard)")
    trials, learners = sorted({t for t, _ in s.runs}), sorted({m for _, m in s.runs})
    columns = list(dict.fromkeys(columns + list(_PLACING)))
    if whole:  # every run the shard shares: shards of one experiment decode the source once between them
        table = _source_runs(s.file, digest, tuple(sorted(s.labels)), tuple(columns))
        table = table.filter(pc.and_(pc.is_in(table[S.TRIAL], pa.array(trials, pa.int32())),
                                     pc.is_in(table[S.LEARNER], pa.array(learners, pa.int32()))))
    else:  # a few runs (one trial's, say): only theirs are kept
        pick = [[(S.TRIAL, "in", trials), (S.LEARNER, "in", learners), (S.CONTROLLER, "=", c), (S.CONDITION, "=", sc)]
                for c, sc in sorted(s.labels)]
        table = read_table(s.file, columns=columns, filters=pick)
    found_exps = sorted(set(pc.unique(table[S.EXPERIMENT]).to_pylist()))
    if found_exps and found_exps != [s.experiment]:
        raise corrupt(s.file, f"it holds runs of experiments {found_exps}, where experiment {s.experiment}'s runs "
                              f"were due ({path} shares them)")
    firsts = table.filter(pc.equal(table[S.FRAME_INDEX], 0))  # one row per run
    found = set(zip(*(firsts[c].to_pylist() for c in RUN_ID)))
    want = {(t, m, c, sc) for t, m in s.runs for c, sc in s.labels}
    if found != want:
        raise corrupt(path, f"{len(want - found)} of the {len(want)} runs it shares with {s.file} are not there "
                            f"(e.g. trial, learner, controller, condition {sorted(want - found)[:3]})")
    return table


def _relabel(table: pa.Table, s: Shared, experiment: str) -> pa.Table:
    """The source's frames labelled as `experiment`'s runs (its experiment, condition and value)."""
    n = table.num_rows
    cond = pa.nulls(n, pa.string())
    value = pa.nulls(n, pa.float64())
    for (c, sc), (nc, v) in s.labels.items():
        rows = pc.and_(pc.equal(table[S.CONTROLLER], c), pc.equal(table[S.CONDITION], sc))
        cond = pc.if_else(rows, pa.scalar(nc, pa.string()), cond)
        value = pc.if_else(rows, pa.scalar(v, pa.float64()), value)
    for col, values in ((S.EXPERIMENT, pa.repeat(pa.scalar(experiment, pa.string()), n)), (S.CONDITION, cond),
                        (S.CONDITION_VALUE, value)):
        table = table.set_column(table.schema.get_field_index(col), S.RAW_SCHEMA.field(col), values)
    return table


def iter_shared(path: str | Path, columns: list[str], filters=None, lay: Layout | None = None) -> Iterator[pa.Table]:
    """`columns` of the runs the shard at `path` shares, one table per source shard, each run whole
    and labelled as the shard's experiment's, `filters` applied after relabelling (nothing for a
    shard that shares none). `lay`: the shard's `layout`, if the caller has read it already."""
    path = Path(path)
    lay = lay or layout(path)
    if lay is None:
        return
    keep = pq.filters_to_expression(filters) if filters is not None else None
    read = list(dict.fromkeys(list(columns) + ((filter_columns(filters) or []) if filters is not None else [])))
    for s in lay.shared:
        runs = _narrowed(s.runs, filters)
        if not runs:
            continue
        t = _relabel(_source_table(path, replace(s, runs=runs), read, whole=runs == s.runs), s, lay.experiment)
        yield (t if keep is None else t.filter(keep)).select(list(dict.fromkeys(columns)))


def read_runs(path: str | Path, columns: list[str] | None = None, filters=None) -> pa.Table:
    """`columns` (default: all) of every run of the raw shard at `path`, its own and those it shares
    with another experiment's shard, in the shard's run order; `filters` as `read_table` takes
    them, applied to the runs as this experiment labels them."""
    path = Path(path)
    lay = layout(path)
    if lay is None:
        return read_table(path, columns=columns, filters=filters)
    want = list(columns) if columns is not None else list(S.RAW_SCHEMA.names)
    need = list(dict.fromkeys(want + list(_PLACING)))  # (both reads add the columns the filters name themselves)
    parts = [read_table(path, columns=need, filters=filters), *iter_shared(path, need, filters, lay)]
    table = pa.concat_tables(parts)
    if not table.num_rows:
        return table.select(want)
    # A run's frames are contiguous and ascending: a run starts where the frame index stops rising
    # or a key changes (a filter on a frame's values may keep frames of two runs that rise across).
    new = np.diff(table[S.FRAME_INDEX].to_numpy()) <= 0
    for c in RUN_ID:
        col = table[c]
        new |= pc.not_equal(col.slice(1), col.slice(0, table.num_rows - 1)).to_numpy(zero_copy_only=False)
    starts = np.flatnonzero(np.r_[True, new])
    keys = list(zip(*(table[c].take(pa.array(starts)).to_pylist() for c in RUN_ID)))
    ends = np.append(starts[1:], table.num_rows)
    rows = np.concatenate([np.arange(starts[i], ends[i]) for i in np.argsort(lay.positions(path, keys), kind="stable")])
    return table.take(pa.array(rows)).select(want)
