"""The `record` config section: checks with clear errors, and the default set of recordings.

The pipeline (workflow/rules/record.smk) and the CLI both ask this module which runs and
summaries to record, so the default set is defined in one place: conf/record/default.yaml.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from g2p import paths
from g2p.artifacts import file_sha256

ALL = "all"
SAMPLE_TRIAL = "sample_trial"
RECORDINGS_DIR = Path(paths.RECORDINGS)


class RecordError(ValueError):
    """A recording cannot be made (missing or diverged log, bad selection); the message says why."""


# A Rerun file ends in a 32-byte trailer: the footer's offset and length, a checksum, this magic
# and a version. `rerun rrd verify` reads the footer but not its last bytes.
RRD_TRAILER, RRD_FOOTER_MAGIC = 32, b"RRF2FOOT"


def recording_damage(path: str | Path, need_digest: bool = False) -> str | None:
    """Why the .rrd at `path` is damaged, by what a read of its bytes shows (its SHA-256 against the
    one written beside it, its trailer), or None. `need_digest`: a missing .sha256 is damage too
    (the pipeline writes one beside each of its recordings)."""
    path = Path(path)
    digest = Path(paths.recording_digest(path))
    if digest.is_file():
        words = digest.read_text(encoding="utf-8", errors="replace").split()
        if not words or not re.fullmatch(r"[0-9a-f]{64}", words[0]):
            return f"the file written beside it to check it, {digest}, holds no SHA-256 (it is damaged itself)"
        if words[0] != file_sha256(path):
            return f"its SHA-256 is not the one written beside it in {digest} when it was recorded"
    elif need_digest:
        return f"{digest}, written beside it when it was recorded, is missing"
    size = path.stat().st_size
    with open(path, "rb") as f:
        f.seek(max(size - RRD_TRAILER, 0))
        tail = f.read()
    offset, length = (int.from_bytes(tail[i:i + 8], "little") for i in (0, 8))
    if size < RRD_TRAILER or tail[-12:-4] != RRD_FOOTER_MAGIC or offset + length + RRD_TRAILER != size:
        return "it does not end in a Rerun footer (cut short, or not a Rerun recording)"
    return None


def verified_recording(path: str | Path) -> Path:
    """`path`, an existing .rrd checked whole before any viewer opens it, else CorruptArtifactError
    naming it: its SHA-256 against the one written beside it (g2p's recordings), its trailer (a
    file cut short has none) and Rerun's own `rerun rrd verify` (every message decodes)."""
    from g2p.artifacts.parquet import corrupt, rebuild_command

    path = Path(path)
    if path.is_dir():
        raise RecordError(f"recording {path} is a directory; allowed: a Rerun recording file (.rrd)")
    if not path.is_file():
        raise RecordError(f"recording {path} does not exist" if not path.exists() else
                          f"recording {path} is not a regular file (a device, pipe or socket); allowed: a .rrd file")
    remedy = (f"The recording is damaged: make it again (one of the pipeline's with {rebuild_command(path)}; one "
              f"of your own with `g2p record ... --out {path}`), or copy it again from where it came from")
    why = recording_damage(path)
    if why:
        raise corrupt(path, why, remedy)
    digest = Path(paths.recording_digest(path))
    if not digest.is_file():
        print(f"g2p note: {path} has no {digest.name} beside it, so it is checked as a whole Rerun recording only, "
              f"not against the SHA-256 it was recorded with", file=sys.stderr)
    # The `rerun` entry point, which exits non-zero on a failed check (`python -m rerun_cli` does not).
    cmd = [sys.executable, "-c", "import sys; from rerun_cli.__main__ import main; sys.exit(main())",
           "rrd", "verify", str(path)]
    out = subprocess.run(cmd, capture_output=True, encoding="utf-8", errors="replace")
    if out.returncode != 0:
        said = " ".join((out.stdout + out.stderr).split())
        raise corrupt(path, f"it is not a whole Rerun recording (`rerun rrd verify`, exit status {out.returncode}: {said})",
                      remedy)
    return path


def _colour(value: Any, where: str, channels: tuple[int, ...] = (3, 4)) -> None:
    ok = isinstance(value, (list, tuple)) and len(value) in channels and all(
        isinstance(c, int) and 0 <= c <= 255 for c in value)
    if not ok:
        raise RecordError(f"config key record.{where}: {value!r} is not a colour; allowed: a list of "
                          f"{' or '.join(map(str, channels))} integers 0..255")


def _positive_int(value: Any, where: str) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise RecordError(f"config key record.{where}: {value!r}; allowed: an integer >= 1")


def _fraction(value: Any, where: str) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not 0 <= value <= 1:
        raise RecordError(f"config key record.{where}: {value!r}; allowed: a number in [0, 1]")


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _positive(value: Any, where: str) -> None:
    if not _number(value) or not value > 0:
        raise RecordError(f"config key record.{where}: {value!r}; allowed: a finite number > 0")


def _nonnegative(value: Any, where: str, unit: str = "") -> None:
    if not _number(value) or not value >= 0:
        raise RecordError(f"config key record.{where}: {value!r}; allowed: a finite number >= 0{unit and f' ({unit})'}")


def _names(value: Any, where: str, allowed: Iterable[str], configured: Iterable[str]) -> list[str]:
    """The names of `value` (ALL: every allowed one) that are configured: a name the config does
    not have is one deleted by ~experiment.NAME (g2p.validate refuses any other), left out."""
    allowed, configured = sorted(allowed), set(configured)
    if value == ALL:
        return allowed
    if not isinstance(value, (list, tuple)) or any(v not in allowed for v in value if v in configured):
        raise RecordError(f"config key record.{where}: {value!r}; allowed: {ALL!r} or a list of {allowed}")
    return [v for v in value if v in configured]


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
    for key in ("pose_every", "signal_every", "across_refinements"):
        _positive_int(rc["decimate"][key], f"decimate.{key}")
    for key in ("run_spacing", "floor_margin", "floor_thickness", "label_lift", "label_stagger"):
        _nonnegative(rc["layout"][key], f"layout.{key}")
    _positive(rc["pose_tolerance"], "pose_tolerance")
    st = rc["style"]
    _colour(st["tendon_idle"], "style.tendon_idle")
    for key in ("desired_lift", "condition_tint", "second_series_shade"):
        _fraction(st[key], f"style.{key}")
    for key in ("desired_alpha", "ghost_alpha"):
        if not isinstance(st[key], int) or not 0 <= st[key] <= 255:
            raise RecordError(f"config key record.style.{key}: {st[key]!r}; allowed: an integer 0..255")
    for key in ("desired_width", "run_width", "joint_path_radius", "coverage_radius", "label_dot_radius"):
        _positive(st[key], f"style.{key}")
    for ctrl in ("open", "closed"):
        _fraction(st["activation"]["shade"][ctrl], f"style.activation.shade.{ctrl}")
        _positive(st["activation"]["width"][ctrl], f"style.activation.width.{ctrl}")
    _positive(rc["summary"]["mean_width"], "summary.mean_width")
    for key in ("sd_tint", "member_tint"):
        _fraction(rc["summary"][key], f"summary.{key}")
    _positive(rc["babbling"]["window"], "babbling.window")
    _positive(rc["training"]["window"], "training.window")
    _positive_int(rc["babbling"]["coverage_every"], "babbling.coverage_every")
    d = np.asarray(rc["camera"]["direction"], float)
    if d.shape != (3,) or not np.linalg.norm(d) > 0:
        raise RecordError(f"config key record.camera.direction: {rc['camera']['direction']!r}; allowed: 3 numbers, "
                          f"not all zero")
    for key in ("distance", "distance_per_leg"):
        _nonnegative(rc["camera"][key], f"camera.{key}", "m")
    view = rc.get("view")  # a recording job's section leaves it out: the job serves no viewer
    if view is not None and view["grpc_port"] == view["web_viewer_port"]:
        raise RecordError(f"config key record.view.grpc_port: {view['grpc_port']!r} is record.view.web_viewer_port "
                          f"too; allowed: two different ports (the viewer serves its page on one, the recording on the other)")
    mc = rc["max_conditions"]
    if mc is not None and (not isinstance(mc, int) or isinstance(mc, bool) or mc < 1):
        raise RecordError(f"config key record.max_conditions: {mc!r}; allowed: null (all) or an integer >= 1")


def region(cfg: Mapping[str, Any]) -> tuple[Sequence[float], Sequence[float]]:
    """The (hip_range, knee_range) of `record.babbling.region_task`, the task outlined on the
    babbling recording's coverage view."""
    name = cfg["record"]["babbling"]["region_task"]
    task = cfg["task"].get(name) if isinstance(name, str) else None
    if not task or "hip_range" not in task or "knee_range" not in task:
        have = sorted(n for n, t in cfg["task"].items() if "hip_range" in t and "knee_range" in t)
        raise RecordError(f"config key record.babbling.region_task: {name!r} is not a task with a hip_range and a "
                          f"knee_range; allowed: {have}")
    return task["hip_range"], task["knee_range"]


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
    sample_learner(cfg)
    exps = cfg["experiment"]
    runs = [(n, sample_trial(cfg, n), None) for n in _names(s["evaluation"], "sample.evaluation", _kind(cfg, "evaluation"), exps)]
    runs += [(n, sample_trial(cfg, n), sample_refinements(cfg, n))
             for n in _names(s["refinement"], "sample.refinement", _kind(cfg, "refinement"), exps)]
    summaries = _names(s["summaries"], "sample.summaries", exps, exps)
    return Sample(tuple(runs), tuple(summaries))


def sample_learner(cfg: Mapping[str, Any], learner: int | None = None) -> int:
    """The main-map learner an evaluation recording shows: `learner`, else `record.sample.learner`."""
    n = int(cfg["main_map"].get("learners", 1))
    m = cfg["record"]["sample"]["learner"] if learner is None else learner
    if not isinstance(m, int) or isinstance(m, bool) or not 0 <= m < n:
        where = "record.sample.learner" if learner is None else "--learner"
        raise RecordError(f"{where}: {m!r}; allowed: an integer in 0..{n - 1} (main_map.learners = {n})")
    return m


def run_path(experiment: str, trial: int, refinement: int | None = None, root: Path | None = None,
             learner: int | None = None) -> Path:
    """Where a run recording goes (g2p.paths): the sample learner's at trial_<N>.rrd, another
    learner's at trial_<N>_learner_<M>.rrd, one refinement at trial_<N>_refinement_<R>.rrd."""
    if refinement is not None:
        rel = paths.recording_refinement_run(experiment, trial, refinement)
    elif learner is not None:
        rel = paths.recording_learner_run(experiment, trial, learner)
    else:
        rel = paths.recording_run(experiment, trial)
    return Path(rel) if root is None else Path(root) / Path(rel).relative_to(paths.RECORDINGS)


def summary_path(experiment: str, root: Path | None = None) -> Path:
    rel = paths.recording_summary(experiment)
    return Path(rel) if root is None else Path(root) / Path(rel).relative_to(paths.RECORDINGS)


def load_config(data_dir: str | Path) -> dict:
    """The pipeline's config snapshot in `data_dir`, completed with the current `record` section."""
    from g2p import config
    from g2p.pipeline import read_snapshot

    snap = Path(data_dir) / Path(paths.CONFIG_SNAPSHOT).name
    cfg = read_snapshot(snap) if snap.exists() else config.load()
    for group in ("record", "palette"):
        if group not in cfg:
            # Snapshots written before these groups existed: how to draw is not part of the run.
            cfg[group] = config.load()[group]
    check(cfg)
    return cfg
