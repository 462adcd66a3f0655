"""What the claims read: the metrics, the statistics and the raw logs of one working directory.

Every table is found by the pipeline's own layout (data/metrics/<experiment>.parquet,
data/stats/<experiment>.parquet, data/runs/<experiment>/shard_NNN.parquet) under a root
directory, so the same code reports on the main run and on each robustness seed's directory.
An experiment absent from the config makes its claims "not evaluated"; an experiment that is
configured but whose file is missing is an error (the report would otherwise be silently thin).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from g2p.artifacts import schema as S
from g2p.artifacts.parquet import read_meta, read_table


class NotEvaluable(Exception):
    """A claim cannot be evaluated on this config (e.g. its experiment is not configured)."""


def metrics_path(root: Path, name: str) -> Path:
    return Path(root) / "data" / "metrics" / f"{name}.parquet"


def stats_path(root: Path, name: str) -> Path:
    return Path(root) / "data" / "stats" / f"{name}.parquet"


def _missing(path: Path, what: str) -> FileNotFoundError:
    return FileNotFoundError(f"{what} {str(path)!r} does not exist; the report reads it: run the pipeline "
                             f"(`snakemake --cores 1 all`) so the stage that writes it has run")


@dataclass(frozen=True)
class Values:
    """One input's runs: per trial the value, and which runs diverged (their value is NaN)."""

    trials: np.ndarray
    values: np.ndarray
    diverged: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        return ~self.diverged & np.isfinite(self.values)

    @property
    def n_diverged(self) -> int:
        return int(self.diverged.sum())


@dataclass(frozen=True)
class Paired:
    """Two inputs' values on the trials both ran without diverging (trial order)."""

    trials: np.ndarray
    a: np.ndarray
    b: np.ndarray
    n_diverged: int    # runs (of either input) that diverged: their trials are left out
    n_missing: int     # trials run by only one input

    @property
    def n(self) -> int:
        return int(self.trials.size)


def select(table: pa.Table, **match: Any) -> pa.Table:
    """Rows whose columns equal the given values (e.g. controller="open", condition="")."""
    mask = None
    for col, v in match.items():
        if v is None:
            continue
        m = pc.equal(table[col], pa.scalar(v, table.schema.field(col).type))
        mask = m if mask is None else pc.and_(mask, m)
    return table if mask is None else table.filter(mask)


def values(table: pa.Table, column: str = S.ERROR, **match: Any) -> Values:
    """Per-trial `column` of the runs matching `match`; one run per trial or ValueError."""
    rows = select(table, **match)
    trials = np.asarray(rows[S.TRIAL].to_numpy(), dtype=int)
    if np.unique(trials).size != trials.size:
        raise ValueError(f"metrics rows matching {match} hold some trial more than once (trials {sorted(trials)}); "
                         f"narrow the selection (condition, map, refinement)")
    order = np.argsort(trials)
    v = np.asarray(rows[column].to_numpy(zero_copy_only=False), dtype=float)[order]
    div = np.asarray(rows[S.DIVERGED].to_numpy(zero_copy_only=False), dtype=bool)[order]
    return Values(trials[order], v, div)


def pair(a: Values, b: Values) -> Paired:
    """Match two inputs by trial; diverged runs and one-sided trials are dropped and counted."""
    ia = dict(zip(a.trials.tolist(), range(a.trials.size)))
    ib = dict(zip(b.trials.tolist(), range(b.trials.size)))
    both = sorted(set(ia) & set(ib))
    keep = [t for t in both if a.ok[ia[t]] and b.ok[ib[t]]]
    n_div = sum(int(a.diverged[ia[t]]) + int(b.diverged[ib[t]]) for t in both)
    missing = len(set(ia) ^ set(ib))
    return Paired(np.asarray(keep, dtype=int), np.asarray([a.values[ia[t]] for t in keep], dtype=float),
                  np.asarray([b.values[ib[t]] for t in keep], dtype=float), n_div, missing)


@dataclass
class Study:
    """The config and the artifacts of one working directory (`root`), read on demand."""

    cfg: Mapping[str, Any]
    root: Path
    _cache: dict = field(default_factory=dict)

    def experiment(self, name: str) -> Mapping[str, Any]:
        exps = self.cfg.get("experiment", {})
        if name not in exps:
            raise NotEvaluable(f"experiment {name!r} is not in the config (configured: {sorted(exps)})")
        return exps[name]

    def metrics(self, name: str) -> pa.Table:
        """data/metrics/<name>.parquet, checked against METRICS_SCHEMA and its experiment name."""
        self.experiment(name)
        key = ("metrics", name)
        if key not in self._cache:
            path = metrics_path(self.root, name)
            if not path.is_file():
                raise _missing(path, f"metrics file of experiment {name!r}")
            table = read_table(path)
            lacking = [c for c in S.METRICS_SCHEMA.names if c not in table.column_names]
            if lacking:
                raise ValueError(f"metrics file {str(path)!r} lacks columns {lacking}; it must follow METRICS_SCHEMA")
            found = sorted(set(table[S.EXPERIMENT].to_pylist()))
            if found and found != [name]:
                raise ValueError(f"metrics file {str(path)!r} holds experiments {found}; expected only {name!r}")
            self._cache[key] = table
        return self._cache[key]

    def metrics_meta(self, name: str) -> dict[str, str]:
        return read_meta(metrics_path(self.root, name))

    def stats(self) -> pa.Table:
        """data/stats/<stats.experiment>.parquet (the statistics stage's table)."""
        stats_cfg = self.cfg.get("stats")
        if not stats_cfg:
            raise NotEvaluable("the config has no `stats` section")
        name = stats_cfg["experiment"]
        self.experiment(name)
        key = ("stats", name)
        if key not in self._cache:
            path = stats_path(self.root, name)
            if not path.is_file():
                raise _missing(path, f"statistics table of experiment {name!r}")
            self._cache[key] = read_table(path)
        return self._cache[key]

    def raw_paths(self, name: str) -> list[Path]:
        """The experiment's raw-log shards (as many as the config makes)."""
        from g2p.experiments.spec import shards

        self.experiment(name)
        n = len(shards(dict(self.cfg), name))
        return [Path(self.root) / "data" / "runs" / name / f"shard_{i:03d}.parquet" for i in range(n)]

    def raw(self, name: str) -> pa.Table:
        key = ("raw", name)
        if key not in self._cache:
            paths = self.raw_paths(name)
            for p in paths:
                if not p.is_file():
                    raise _missing(p, f"raw-log shard of experiment {name!r}")
            self._cache[key] = pa.concat_tables([read_table(p) for p in paths])
        return self._cache[key]

    @property
    def dt(self) -> float:
        return float(self.cfg["plant"]["timestep"])


def mean_sd(x: np.ndarray) -> tuple[float, float]:
    """Mean and sample sd (ddof=1; NaN below two values) of the finite entries."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan
    return float(x.mean()), float(x.std(ddof=1)) if x.size > 1 else math.nan
