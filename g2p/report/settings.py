"""conf/report (group `report`, file claims.yaml), validated into plain settings.

Validation runs when the workflow loads (workflow/rules/report.smk), so an unknown claim id, a
missing threshold or a bad seed list fails before any job starts, naming the key and what is
allowed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from g2p.analysis.stats_settings import tail_resamples
from g2p.config import ConfigError
from g2p.report.checks import Bootstrap

# Keys every claim entry has, whatever its function; the rest are the claim's own parameters.
COMMON_KEYS = ("title", "paper", "figures")


@dataclass(frozen=True)
class ClaimConf:
    """One entry of report.claims: its id, the words it is shown with, and its parameters."""

    id: str
    title: str
    paper: str
    figures: tuple[str, ...]
    params: Mapping[str, Any]


@dataclass(frozen=True)
class Settings:
    bootstrap: Bootstrap
    bootstrap_seed: int
    claims: tuple[ClaimConf, ...]
    seeds: tuple[int, ...]
    seeds_ci_level: float
    side_by_side: Mapping[str, Any]
    published_simulation: Mapping[str, Any]


def _need(section: Mapping[str, Any], key: str, where: str) -> Any:
    if not isinstance(section, Mapping) or key not in section:
        have = sorted(section) if isinstance(section, Mapping) else section
        raise ConfigError(f"config key {where}.{key} is missing (conf/report/claims.yaml; have: {have})")
    return section[key]


def _level(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < 1:
        raise ConfigError(f"config key {where}: {v!r}; allowed: a number strictly between 0 and 1")
    return float(v)


def fraction(v: Any, where: str) -> float:
    """A number in (0, 1] (not a bool)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v <= 1:
        raise ConfigError(f"config key {where}: {v!r}; allowed: a number in (0, 1]")
    return float(v)


def integer(v: Any, where: str, low: int) -> int:
    """An integer >= low (not a bool)."""
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise ConfigError(f"config key {where}: {v!r}; allowed: an integer >= {low}")
    return int(v)


def number(v: Any, where: str, low: float | None = None) -> float:
    """A finite number (>= low when given); ConfigError names the key otherwise."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or v != v or v in (float("inf"), float("-inf")) \
            or (low is not None and v < low):
        raise ConfigError(f"config key {where}: {v!r}; allowed: a finite number" + (f" >= {low:g}" if low is not None
                                                                                     else ""))
    return float(v)


def band(v: Any, where: str, low: float | None = None) -> tuple[float, float]:
    """A [low, high] pair of finite numbers, low <= high (each >= `low` when given)."""
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise ConfigError(f"config key {where}: {v!r}; allowed: a [low, high] pair of finite numbers")
    lo, hi = (number(x, f"{where}[{i}]", low) for i, x in enumerate(v))
    if lo > hi:
        raise ConfigError(f"config key {where}: {list(v)!r}; allowed: a [low, high] pair with low <= high")
    return lo, hi


def names(v: Any, where: str) -> list[str]:
    """A non-empty list of distinct experiment names."""
    if not isinstance(v, (list, tuple)) or not v or len(set(map(str, v))) != len(v):
        raise ConfigError(f"config key {where}: {v!r}; allowed: a non-empty list of distinct experiment names")
    return [experiment(x, f"{where}[{i}]") for i, x in enumerate(v)]


def controllers(v: Any, where: str) -> list[str]:
    """A list of distinct controllers (open, closed); may be empty."""
    if not isinstance(v, (list, tuple)) or any(c not in ("open", "closed") for c in v) or len(set(v)) != len(v):
        raise ConfigError(f"config key {where}: {v!r}; allowed: a list of distinct controllers from [open, closed]")
    return [str(c) for c in v]


def row(v: Any, where: str) -> tuple[str, str]:
    """A (controller, map) row."""
    if not isinstance(v, (list, tuple)) or len(v) != 2 or v[0] not in ("open", "closed") or \
            not (isinstance(v[1], str) and v[1]):
        raise ConfigError(f"config key {where}: {v!r}; allowed: a [controller, map] pair, controller open or closed")
    return str(v[0]), str(v[1])


def rows(v: Any, where: str) -> list[tuple[str, str]]:
    if not isinstance(v, (list, tuple)) or not v:
        raise ConfigError(f"config key {where}: {v!r}; allowed: a non-empty list of [controller, map] rows")
    return [row(r, f"{where}[{i}]") for i, r in enumerate(v)]


def experiment(v: Any, where: str) -> str:
    if not isinstance(v, str) or not v:
        raise ConfigError(f"config key {where}: {v!r}; allowed: an experiment name (conf/experiment/<name>.yaml)")
    return v


def load_settings(cfg: Mapping[str, Any]) -> Settings:
    """Settings from a full config holding a `report` section; ConfigError names a bad key."""
    from g2p.report.claims import REGISTRY, check_fit  # the registry imports nothing from here at import time

    if "report" not in cfg:
        raise ConfigError("config has no `report` section; add `- report: claims` to conf/config.yaml defaults")
    rep = cfg["report"]
    boot = _need(rep, "bootstrap", "report")
    level = _level(_need(boot, "ci_level", "report.bootstrap"), "report.bootstrap.ci_level")
    # A percentile interval needs a resample beyond each end: n_boot >= 2 / (1 - ci_level).
    bootstrap = Bootstrap(integer(_need(boot, "n_boot", "report.bootstrap"), "report.bootstrap.n_boot",
                                  tail_resamples(level)), level)
    seed = integer(_need(boot, "seed", "report.bootstrap"), "report.bootstrap.seed", 0)
    entries = _need(rep, "claims", "report")
    if not isinstance(entries, Mapping) or not entries:
        raise ConfigError(f"config key report.claims: {entries!r}; allowed: a non-empty mapping of claim id -> "
                          f"settings, ids from {sorted(REGISTRY)}")
    unknown = [cid for cid in entries if cid not in REGISTRY]
    if unknown:
        raise ConfigError(f"config key report.claims.{unknown[0]}: claim id {unknown[0]!r} is unknown; allowed: "
                          f"{sorted(REGISTRY)} (a new claim is a function registered in g2p/report/claims.py)")
    order = _need(rep, "order", "report")
    if not isinstance(order, (list, tuple)) or len(set(order)) != len(order) or set(order) != set(entries):
        raise ConfigError(f"config key report.order: {order!r}; allowed: every id of report.claims "
                          f"({sorted(entries)}) exactly once, in the table's row order")
    claims = []
    for cid in order:
        entry = entries[cid]
        where = f"report.claims.{cid}"
        if not isinstance(entry, Mapping):
            raise ConfigError(f"config key {where}: {entry!r}; allowed: a mapping with keys {list(COMMON_KEYS)} "
                              f"and the claim's parameters")
        title, paper = (_need(entry, k, where) for k in ("title", "paper"))
        for key, v in (("title", title), ("paper", paper)):
            if not isinstance(v, str) or not v.strip():
                raise ConfigError(f"config key {where}.{key}: {v!r}; allowed: a non-empty string")
        figures = _need(entry, "figures", where)
        if not isinstance(figures, (list, tuple)) or not all(isinstance(f, str) and f for f in figures):
            raise ConfigError(f"config key {where}.figures: {figures!r}; allowed: a list of figure names "
                              f"(reports/figures/<name>.png)")
        params = {k: v for k, v in entry.items() if k not in COMMON_KEYS}
        missing = [k for k in REGISTRY[cid].params if k not in params]
        if missing:
            raise ConfigError(f"config keys {[f'{where}.{k}' for k in missing]} are missing; claim {cid!r} needs "
                              f"{list(REGISTRY[cid].params)}")
        if REGISTRY[cid].check is not None:
            REGISTRY[cid].check(cfg, params, where)
        check_fit(cfg, cid, params, where)
        claims.append(ClaimConf(str(cid), title.strip(), paper.strip(), tuple(figures), params))
    rob = _need(rep, "robustness", "report")
    seeds = _need(rob, "seeds", "report.robustness")
    if not isinstance(seeds, (list, tuple)) or not seeds:
        raise ConfigError(f"config key report.robustness.seeds: {seeds!r}; allowed: a non-empty list of integers >= 0")
    seeds = tuple(integer(s, "report.robustness.seeds[]", 0) for s in seeds)
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"config key report.robustness.seeds: {list(seeds)} repeats a seed; allowed: distinct seeds")
    side = _need(rep, "side_by_side", "report")
    for key in ("tasks", "cycle_period"):
        _need(side, key, "report.side_by_side")
    names(side["tasks"], "report.side_by_side.tasks")
    experiment(side["cycle_period"], "report.side_by_side.cycle_period")
    return Settings(bootstrap, seed, tuple(claims), seeds,
                    _level(_need(rob, "ci_level", "report.robustness"), "report.robustness.ci_level"),
                    dict(side), dict(_need(rep, "published_simulation", "report")))
