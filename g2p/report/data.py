"""What the claims read: the metrics, the statistics and the raw logs of one working directory.

Every table is found by the pipeline's own layout (g2p.paths: metrics, stats, run shards) under
a root directory, so the same code reports on the main run and on each robustness seed's directory.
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

from g2p import paths
from g2p.analysis.paired import Paired, Values, pair, select, values
from g2p.artifacts.parquet import read_meta, read_table
from g2p.artifacts.runs import read_runs

__all__ = ["NotEvaluable", "Paired", "Study", "Values", "mean_sd", "pair", "select", "values"]


class NotEvaluable(Exception):
    """A claim cannot be evaluated on this config (e.g. its experiment is not configured)."""


def _missing(path: Path, what: str) -> FileNotFoundError:
    return FileNotFoundError(f"{what} {str(path)!r} does not exist; the report reads it: run the pipeline "
                             f"(`snakemake --cores 1 all`) so the stage that writes it has run")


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
            path = paths.under(self.root, paths.metrics(name))
            if not path.is_file():
                raise _missing(path, f"metrics file of experiment {name!r}")
            from g2p.analysis.tables import read_metrics

            # columns (a table without learners is one learner) and experiment checked by read_metrics
            self._cache[key] = read_metrics(path, name)
        return self._cache[key]

    def metrics_meta(self, name: str) -> dict[str, str]:
        return read_meta(paths.under(self.root, paths.metrics(name)))

    def stats(self) -> pa.Table:
        """data/stats/<stats.experiment>.parquet (the statistics stage's table)."""
        stats_cfg = self.cfg.get("stats")
        if not stats_cfg:
            raise NotEvaluable("the config has no `stats` section")
        name = stats_cfg["experiment"]
        self.experiment(name)
        key = ("stats", name)
        if key not in self._cache:
            path = paths.under(self.root, paths.stats(name))
            if not path.is_file():
                raise _missing(path, f"statistics table of experiment {name!r}")
            self._cache[key] = read_table(path)
        return self._cache[key]

    def raw_paths(self, name: str) -> list[Path]:
        """The experiment's raw-log shards (as many as the config makes)."""
        from g2p.experiments.spec import shards

        self.experiment(name)
        n = len(shards(dict(self.cfg), name))
        return [paths.under(self.root, paths.run_shard(name, i)) for i in range(n)]

    def raw(self, name: str) -> pa.Table:
        key = ("raw", name)
        if key not in self._cache:
            paths = self.raw_paths(name)
            for p in paths:
                if not p.is_file():
                    raise _missing(p, f"raw-log shard of experiment {name!r}")
            self._cache[key] = pa.concat_tables([read_runs(p) for p in paths])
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
