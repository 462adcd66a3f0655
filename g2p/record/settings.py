"""The `record` config section: checks with clear errors, and the default set of recordings.

The pipeline (workflow/rules/record.smk) and the CLI both ask this module which runs and
summaries to record, so the default set is defined in one place: conf/record/default.yaml.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ALL = "all"
SAMPLE_TRIAL = "sample_trial"
RECORDINGS_DIR = Path("reports") / "recordings"


class RecordError(ValueError):
    """A recording cannot be made (missing or diverged log, bad selection); the message says why."""


def _colour(value: Any, where: str, channels: tuple[int, ...] = (3, 4)) -> None:
    ok = isinstance(value, (list, tuple)) and len(value) in channels and all(
        isinstance(c, int) and 0 <= c <= 255 for c in value)
    if not ok:
        raise RecordError(f"config key record.{where}: {value!r} is not a colour; allowed: a list of "
                          f"{' or '.join(map(str, channels))} integers 0..255")


def _positive_int(value: Any, where: str) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise RecordError(f"config key record.{where}: {value!r}; allowed: an integer >= 1")


def _names(value: Any, where: str, allowed: Iterable[str]) -> list[str]:
    allowed = sorted(allowed)
    if value == ALL:
        return allowed
    if not isinstance(value, (list, tuple)) or any(v not in allowed for v in value):
        raise RecordError(f"config key record.{where}: {value!r}; allowed: {ALL!r} or a list of {allowed}")
    return list(value)


def check(cfg: Mapping[str, Any]) -> None:
    """Raise RecordError naming the first bad value of `cfg["record"]` (the sample's experiment
    names are checked by `sample_set`, which needs every experiment's config)."""
    if "record" not in cfg:
        raise RecordError("the config has no `record` section; add `- record: default` to conf/config.yaml defaults")
    try:
        _check(cfg["record"])
    except KeyError as exc:
        raise RecordError(f"config section record lacks key {exc}; compare it with conf/record/default.yaml "
                          f"(a stale config snapshot? rerun the pipeline to refresh data/config.yaml)") from exc


def _check(rc: Mapping[str, Any]) -> None:
    for key in ("pose_every", "signal_every"):
        _positive_int(rc["decimate"][key], f"decimate.{key}")
    for key in ("run_spacing", "floor_margin", "floor_thickness"):
        v = rc["layout"][key]
        if not isinstance(v, (int, float)) or v < 0:
            raise RecordError(f"config key record.layout.{key}: {v!r}; allowed: a number >= 0")
    if not isinstance(rc["pose_tolerance"], (int, float)) or rc["pose_tolerance"] <= 0:
        raise RecordError(f"config key record.pose_tolerance: {rc['pose_tolerance']!r}; allowed: a number > 0")
    st = rc["style"]
    for key in ("tendon_idle", "desired"):
        _colour(st[key], f"style.{key}")
    _colour(st["ghost"], "style.ghost", (4,))
    for ctrl in ("open", "closed"):
        pal = st["palette"].get(ctrl)
        if not pal:
            raise RecordError(f"config key record.style.palette.{ctrl}: needs at least one colour")
        for i, c in enumerate(pal):
            _colour(c, f"style.palette.{ctrl}[{i}]")
    shades = st["muscle_shade"]
    if not isinstance(shades, (list, tuple)) or len(shades) != 3 or any(not 0 <= s <= 1 for s in shades):
        raise RecordError(f"config key record.style.muscle_shade: {shades!r}; allowed: 3 numbers in [0, 1]")
    d = np.asarray(rc["camera"]["direction"], float)
    if d.shape != (3,) or not np.linalg.norm(d) > 0:
        raise RecordError(f"config key record.camera.direction: {rc['camera']['direction']!r}; allowed: 3 numbers, "
                          f"not all zero")
    for key in ("distance", "distance_per_leg"):
        v = rc["camera"][key]
        if not isinstance(v, (int, float)) or v < 0:
            raise RecordError(f"config key record.camera.{key}: {v!r}; allowed: a number >= 0 (m)")
    mc = rc["max_conditions"]
    if mc is not None and (not isinstance(mc, int) or isinstance(mc, bool) or mc < 1):
        raise RecordError(f"config key record.max_conditions: {mc!r}; allowed: null (all) or an integer >= 1")


@dataclass(frozen=True)
class Sample:
    """The default recordings: run recordings as (experiment, trial, refinements or None)."""

    runs: tuple[tuple[str, int, tuple[int, ...] | None], ...]
    summaries: tuple[str, ...]


def _kind(cfg: Mapping[str, Any], kind: str) -> list[str]:
    return sorted(n for n, e in cfg["experiment"].items() if e["kind"] == kind)


def sample_trial(cfg: Mapping[str, Any], name: str) -> int:
    """The trial the default set records of experiment `name`."""
    t = cfg["record"]["sample"]["trial"]
    exp = cfg["experiment"][name]
    trial = int(exp.get("sample_trial", 0)) if t == SAMPLE_TRIAL else t
    if not isinstance(trial, int) or not 0 <= trial < int(exp["trials"]):
        raise RecordError(f"config key record.sample.trial: {t!r} gives trial {trial!r} for experiment {name!r}; "
                          f"allowed: {SAMPLE_TRIAL!r} or an integer in 0..{int(exp['trials']) - 1}")
    return trial


def sample_refinements(cfg: Mapping[str, Any], name: str) -> tuple[int, ...]:
    """Refinements (1..R) the default recording of refinement experiment `name` plays:
    every `refinement_every`-th from the first, and always the last."""
    every = cfg["record"]["sample"]["refinement_every"]
    _positive_int(every, "sample.refinement_every")
    R = int(cfg["experiment"][name]["refinements"])
    return tuple(sorted(set(range(1, R + 1, every)) | {R}))


def sample_set(cfg: Mapping[str, Any]) -> Sample:
    """Which runs and summaries the pipeline records (validated against the experiments)."""
    check(cfg)
    s = cfg["record"]["sample"]
    if s["diverged"] not in ("fail", "skip"):
        raise RecordError(f"config key record.sample.diverged: {s['diverged']!r}; allowed: ['fail', 'skip']")
    runs = [(n, sample_trial(cfg, n), None) for n in _names(s["evaluation"], "sample.evaluation", _kind(cfg, "evaluation"))]
    runs += [(n, sample_trial(cfg, n), sample_refinements(cfg, n))
             for n in _names(s["refinement"], "sample.refinement", _kind(cfg, "refinement"))]
    summaries = _names(s["summaries"], "sample.summaries", cfg["experiment"])
    return Sample(tuple(runs), tuple(summaries))


def run_path(experiment: str, trial: int, refinement: int | None = None, root: Path = RECORDINGS_DIR) -> Path:
    """Where a run recording goes: <root>/<experiment>/trial_<N>[_refinement_<R>].rrd."""
    tail = "" if refinement is None else f"_refinement_{refinement}"
    return Path(root) / experiment / f"trial_{trial}{tail}.rrd"


def summary_path(experiment: str, root: Path = RECORDINGS_DIR) -> Path:
    return Path(root) / experiment / "summary.rrd"
