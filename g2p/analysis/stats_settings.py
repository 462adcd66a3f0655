"""conf/stats validated: the statistics stage's settings (tests, pairs, labels, bootstrap)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from g2p.artifacts import schema as S
from g2p.config import ConfigError

ANOVA, WILCOXON, PAIRED_T = "anova_f_oneway", "wilcoxon_signed_rank", "paired_t"
TESTS = (ANOVA, WILCOXON, PAIRED_T)
EFFECT_SIZES = {ANOVA: "eta_squared", WILCOXON: "rank_biserial_r", PAIRED_T: "cohens_d_z"}
TEST_LABELS = {ANOVA: "one-way ANOVA (f_oneway)", WILCOXON: "Wilcoxon signed-rank", PAIRED_T: "paired t"}
EFFECT_LABELS = {"eta_squared": "η²", "rank_biserial_r": "rank-biserial r", "cohens_d_z": "Cohen's d_z"}
ZERO_METHODS = ("wilcox", "pratt", "zsplit")
WILCOXON_METHODS = ("auto", "exact", "asymptotic")
# Float per-run metrics a comparison may use (the others are counts, flags or labels).
METRIC_COLUMNS = (S.ERROR, S.RMSE_HIP, S.RMSE_KNEE, S.FORWARD_TRAVEL, S.CHASSIS_DROP)


@dataclass(frozen=True)
class Arm:
    """One input of a comparison: the runs of `controller` with inverse map `map`."""

    controller: str
    map: str


@dataclass(frozen=True)
class Pair:
    """Two inputs compared on the same tasks; differences are A - B."""

    id: str
    a: Arm
    b: Arm
    published_anova_p: float | None = None   # the authors' stored results


# The keys of the `stats` section (conf/stats/default.yaml), each read by from_config.
STATS_KEYS = ("experiment", "metric", "alpha", "ci_level", "n_boot", "bootstrap_seed", "bootstrap_max_values", "tests",
              "wilcoxon", "labels", "pairs")


def tail_resamples(level: Any) -> int:
    """The fewest resamples whose percentile interval at `level` has a resample beyond each end."""
    return math.ceil(2.0 / (1.0 - float(level))) if isinstance(level, (int, float)) and 0 < level < 1 else 1


@dataclass(frozen=True)
class Settings:
    """conf/stats, validated."""

    experiment: str
    metric: str
    alpha: float
    ci_level: float
    n_boot: int
    bootstrap_max_values: int
    bootstrap_seed: int
    tests: tuple[str, ...]
    zero_method: str
    wilcoxon_method: str
    controller_labels: Mapping[str, str]
    map_labels: Mapping[str, str]
    pairs: tuple[Pair, ...]

    @classmethod
    def from_config(cls, stats: Mapping[str, Any]) -> Settings:
        """Validate the `stats` config section; ConfigError names the key and what is allowed."""
        missing = [k for k in STATS_KEYS if k not in stats]
        if missing:
            raise ConfigError(f"config keys {['stats.' + k for k in missing]} are missing (conf/stats/default.yaml)")
        for key in ("alpha", "ci_level"):
            v = stats[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < 1:
                raise ConfigError(f"config key stats.{key}: {v!r}; allowed: a number strictly between 0 and 1")
        # A percentile interval needs a resample in each tail: n_boot >= 2 / (1 - ci_level).
        for key, low in (("n_boot", tail_resamples(stats["ci_level"])), ("bootstrap_seed", 0), ("bootstrap_max_values", 1)):
            v = stats[key]
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                why = f" (a {stats['ci_level']:g} percentile interval needs a resample beyond each end)" if key == "n_boot" else ""
                raise ConfigError(f"config key stats.{key}: {v!r}; allowed: an integer >= {low}{why}")
        if stats["metric"] not in METRIC_COLUMNS:
            raise ConfigError(f"config key stats.metric: {stats['metric']!r}; allowed: {list(METRIC_COLUMNS)}")
        tests = tuple(stats["tests"])
        bad = [t for t in tests if t not in TESTS]
        if not tests or bad or len(set(tests)) != len(tests):
            raise ConfigError(f"config key stats.tests: {list(tests)!r}; allowed: a non-empty list without repeats "
                              f"of {list(TESTS)}")
        w = stats["wilcoxon"]
        if w.get("zero_method") not in ZERO_METHODS:
            raise ConfigError(f"config key stats.wilcoxon.zero_method: {w.get('zero_method')!r}; allowed: {list(ZERO_METHODS)}")
        if w.get("method") not in WILCOXON_METHODS:
            raise ConfigError(f"config key stats.wilcoxon.method: {w.get('method')!r}; allowed: {list(WILCOXON_METHODS)}")
        labels = stats["labels"]
        for part in ("controller", "map"):
            lab = labels.get(part) if isinstance(labels, Mapping) else None
            if not isinstance(lab, Mapping) or not lab or not all(isinstance(v, str) and v for v in lab.values()):
                raise ConfigError(f"config key stats.labels.{part}: {lab!r}; allowed: a non-empty mapping of "
                                  f"{part} name -> description")
        pairs = []
        if not stats["pairs"]:
            raise ConfigError("config key stats.pairs is empty; allowed: a list of {id, a, b} pairs")
        for i, p in enumerate(stats["pairs"]):
            where = f"stats.pairs[{i}]"
            if not isinstance(p, Mapping) or not all(k in p for k in ("id", "a", "b")):
                raise ConfigError(f"config key {where}: {p!r}; allowed: a mapping with keys id, a, b")
            for r in ("a", "b"):
                if not isinstance(p[r], Mapping) or set(p[r]) != {"controller", "map"}:
                    raise ConfigError(f"config key {where}.{r}: {p[r]!r}; allowed: a mapping with keys controller, map")
            arms = [Arm(str(p[r].get("controller")), str(p[r].get("map"))) for r in ("a", "b")]
            pub = p.get("published_anova_p")
            if pub is not None and (isinstance(pub, bool) or not isinstance(pub, (int, float)) or not 0 <= pub <= 1):
                raise ConfigError(f"config key {where}.published_anova_p: {pub!r}; allowed: null or a p-value in [0, 1]")
            pairs.append(Pair(str(p["id"]), arms[0], arms[1], None if pub is None else float(pub)))
        settings = cls(experiment=str(stats["experiment"]), metric=str(stats["metric"]), alpha=float(stats["alpha"]),
                       ci_level=float(stats["ci_level"]), n_boot=int(stats["n_boot"]),
                       bootstrap_max_values=int(stats["bootstrap_max_values"]),
                       bootstrap_seed=int(stats["bootstrap_seed"]), tests=tests, zero_method=w["zero_method"],
                       wilcoxon_method=w["method"], controller_labels=dict(labels["controller"]),
                       map_labels=dict(labels["map"]), pairs=tuple(pairs))
        ids = [p.id for p in pairs]
        if len(set(ids)) != len(ids):
            raise ConfigError(f"config key stats.pairs: pair ids {ids} repeat; allowed: unique ids")
        for i, p in enumerate(pairs):
            try:
                settings.check_pair(p.a, p.b, p.id)
            except ValueError as exc:
                raise ConfigError(f"config key stats.pairs[{i}]: {exc}") from exc
        return settings

    def describe(self, arm: Arm, role: str = "input") -> str:
        """Words for an input, e.g. "closed loop + CL map"; an unknown controller or map raises."""
        if arm.controller not in self.controller_labels:
            raise ValueError(f"{role} {arm}: controller {arm.controller!r} is unknown; allowed controllers: "
                             f"{sorted(self.controller_labels)}")
        if arm.map not in self.map_labels:
            raise ValueError(f"{role} {arm}: map {arm.map!r} is unknown; allowed maps: {sorted(self.map_labels)}")
        return f"{self.controller_labels[arm.controller]} + {self.map_labels[arm.map]}"

    def check_pair(self, arm_a: Arm, arm_b: Arm, pair_id: str) -> tuple[str, str]:
        """Descriptions of both inputs; raises for an unknown label or an input compared with itself."""
        desc = self.describe(arm_a, f"input A of pair {pair_id!r}"), self.describe(arm_b, f"input B of pair {pair_id!r}")
        if arm_a == arm_b:
            raise ValueError(f"pair {pair_id!r} compares {desc[0]!r} with itself; inputs A and B must differ")
        return desc


def load_settings(cfg: Mapping[str, Any]) -> Settings:
    """Settings from a full (or `params_of`) config holding a `stats` section."""
    if "stats" not in cfg:
        raise ConfigError("config has no `stats` section; add `- stats: default` to conf/config.yaml defaults")
    return Settings.from_config(cfg["stats"])
