"""Where the report's numbers come from: config hash, versions, git revision, per-stage cost.

Wall times come from the Snakemake benchmark files (benchmarks/<rule>/*.tsv, column `s`) of
the heavy rules, and otherwise from the "done in X s" line g2p.pipeline.job writes to every
job's log (logs/<rule>/*.log). Physics steps come from the artifacts' own metadata
(`g2p.physics_steps`): the babbling files for `babble`, and the metrics of each experiment
(summed over its raw-log shards) for `evaluate` and `refine` by the experiment's kind.
"""

from __future__ import annotations

import csv
import json
import os
import re
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from g2p import paths
from g2p.artifacts.parquet import git_revision, package_versions, read_meta
from g2p.config import config_hash
from g2p.pipeline import NUMERICS_LINE, ROLLOUT_LINE

DONE = re.compile(r"^\[(?P<rule>[A-Za-z0-9_]+)\] done in (?P<s>[0-9.]+) s\s*$", re.MULTILINE)
# The rule that runs each experiment kind (workflow/rules/evaluate.smk, refine.smk).
KIND_RULE = {"evaluation": "evaluate", "refinement": "refine"}
BABBLE_RULE = "babble"


@dataclass
class Stage:
    """One rule's cost: jobs, summed and longest job wall time (s), physics steps when it simulates."""

    rule: str
    jobs: int = 0
    wall_s: float = 0.0
    longest_s: float = 0.0
    source: str = ""
    physics_steps: int | None = None


def _benchmark_seconds(path: Path) -> float:
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh, delimiter="\t"))
    if not rows or "s" not in rows[0]:
        raise ValueError(f"benchmark file {str(path)!r} has no `s` column (Snakemake benchmark format expected)")
    return sum(float(r["s"]) for r in rows) / len(rows)  # repeated benchmarks: their mean


def stages(cfg: Mapping[str, Any], root: Path, exclude: tuple[str, ...] = ()) -> list[Stage]:
    """Every rule that left a benchmark or a finished log under `root`, with its physics steps.

    A job is one file stem under benchmarks/<rule>/ or logs/<rule>/ (the rules name both after
    the same wildcards); its time is the benchmark's when there is one, else the log's.
    """
    root = Path(root)
    jobs: dict[str, dict[str, tuple[float, str]]] = {}
    bench, logs = root / "benchmarks", root / "logs"
    for d in sorted(p for p in logs.glob("*") if p.is_dir()) if logs.is_dir() else []:
        for f in sorted(d.glob("*.log")):
            found = DONE.findall(f.read_text(errors="replace"))
            if found:
                jobs.setdefault(d.name, {})[f.stem] = (float(found[-1][1]), "log")
    for d in sorted(p for p in bench.glob("*") if p.is_dir()) if bench.is_dir() else []:
        for f in sorted(d.glob("*.tsv")):
            jobs.setdefault(d.name, {})[f.stem] = (_benchmark_seconds(f), "benchmark")
    out: dict[str, Stage] = {}
    for rule, timed in jobs.items():
        if rule in exclude:
            continue
        secs = [t for t, _ in timed.values()]
        sources = sorted({src for _, src in timed.values()})
        out[rule] = Stage(rule, len(secs), sum(secs), max(secs), " + ".join(sources))
    for rule, n in physics_steps(cfg, root).items():
        out.setdefault(rule, Stage(rule, source="none"))
        out[rule].physics_steps = n
    return [out[k] for k in sorted(out)]


def physics_steps(cfg: Mapping[str, Any], root: Path) -> dict[str, int]:
    """Physics steps per simulating rule, from the artifacts' metadata."""
    root = Path(root)
    out: dict[str, int] = {}
    # every learner's babbling, whatever its link-inertia folder (g2p.paths.babbling)
    babbling = sorted((root / Path(paths.babbling("x", "x", "x")).parent.parent).rglob("*.parquet"))
    if babbling:
        out[BABBLE_RULE] = sum(int(read_meta(p).get("g2p.physics_steps", 0)) for p in babbling)
    for name, exp in sorted(cfg.get("experiment", {}).items()):
        path = paths.under(root, paths.metrics(name))
        rule = KIND_RULE.get(exp.get("kind", ""))
        if rule and path.is_file():
            out[rule] = out.get(rule, 0) + int(read_meta(path).get("g2p.physics_steps", 0))
    return out


def load_snapshot(root: Path) -> dict[str, Any]:
    """data/config.yaml of a working directory (the resolved config the pipeline ran with)."""
    path = paths.under(root, paths.CONFIG_SNAPSHOT)
    if not path.is_file():
        raise FileNotFoundError(f"config snapshot {str(path)!r} does not exist; the Snakefile writes it when the "
                                f"workflow loads (run `snakemake` in {str(Path(root))!r})")
    from g2p.pipeline import read_snapshot

    return read_snapshot(path)


def artifact_rows(cfg: Mapping[str, Any], root: Path) -> list[dict[str, Any]]:
    """Per experiment: its metrics file's config hash, seed, versions and physics steps."""
    rows = []
    for name in sorted(cfg.get("experiment", {})):
        path = paths.under(root, paths.metrics(name))
        if not path.is_file():
            continue
        meta = read_meta(path)
        rows.append({"experiment": name, "path": str(path.relative_to(root)), "config_hash": meta.get("g2p.config_hash", ""),
                     "seed": meta.get("g2p.seed", ""), "physics_steps": int(meta.get("g2p.physics_steps", 0)),
                     "versions": json.loads(meta.get("g2p.versions", "{}"))})
    return rows


def render(cfg: Mapping[str, Any], root: Path, exclude: tuple[str, ...] = ()) -> list[str]:
    """Markdown lines of the provenance section."""
    root = Path(root)
    snap = load_snapshot(root)
    now = package_versions()
    arts = artifact_rows(cfg, root)
    lines = ["## Provenance", "",
             f"- Config hash (`g2p.config.config_hash` of `data/config.yaml`): `{config_hash(snap)}`; root seed "
             f"{snap.get('seed')}.",
             f"- Git revision of the code that wrote this report: `{git_revision()}`.",
             "- Package versions now: " + ", ".join(f"{k} {v}" for k, v in sorted(now.items())) + "."]
    differing = sorted({a["experiment"] for a in arts if a["versions"] and a["versions"] != now})
    if differing:
        lines.append(f"- **Artifacts written with other package versions:** {', '.join(differing)} (see their "
                     f"`g2p.versions` metadata).")
    elif arts:
        lines.append("- Every metrics file records the same package versions (`g2p.versions` metadata).")
    lines.append(kernels_text(snap, root))
    lines += ["", "Per stage (rule): jobs, wall time summed over its jobs and of its longest job, and the physics "
              "steps the stage simulated (artifact metadata `g2p.physics_steps`). Jobs run side by side, so the "
              "summed time is compute time, not elapsed time.", "",
              "| stage | jobs | wall time, sum (s) | longest job (s) | timed by | physics steps |",
              "| --- | --- | --- | --- | --- | --- |"]
    total_steps = 0
    for st in stages(cfg, root, exclude):
        steps = "— (does not simulate)" if st.physics_steps is None else f"{st.physics_steps:,}"
        total_steps += st.physics_steps or 0
        words = {"benchmark": "benchmarks/*.tsv", "log": "job log", "none": "not timed"}
        timed = " + ".join(words[src] for src in st.source.split(" + "))
        wall = f"{st.wall_s:.1f}" if st.jobs else "—"
        longest = f"{st.longest_s:.1f}" if st.jobs else "—"
        lines.append(f"| {st.rule} | {st.jobs} | {wall} | {longest} | {timed} | {steps} |")
    lines += ["", f"Physics steps in total: {total_steps:,}.", ""]
    lines += physics_floor(root, total_steps)
    lines += ["| metrics file | config hash | seed | physics steps |", "| --- | --- | --- | --- |"]
    for a in arts:
        lines.append(f"| `{a['path']}` | `{a['config_hash']}` | {a['seed']} | {a['physics_steps']:,} |")
    return lines


def kernels_text(snap: Mapping[str, Any], root: Path) -> str:
    """The provenance line of the vector kernels: the snapshot's `numerics.isa`, and what the jobs'
    logs say they ran (`g2p.pipeline.numerics_in_use`): how many logged it, which torch kernels the
    jobs that trained or refined ran, and how many warned that the machine could not honour it."""
    isa = (snap.get("numerics") or {}).get("isa", "not set")
    logged = warned = 0
    torch: set[str] = set()
    logs = Path(root) / "logs"
    for f in sorted(logs.glob("*/*.log")) if logs.is_dir() else []:
        for m in NUMERICS_LINE.finditer(f.read_text(errors="replace")):
            if m[1]:
                warned += 1
            else:
                logged += 1
                torch |= {m[2]} if m[2] else set()
    text = (f"- Vector kernels (`numerics.isa`): {isa}; {logged} job logs record the kernels they ran (torch: "
            f"{', '.join(sorted(torch)) or 'not loaded'})")
    if warned:
        return text + f"; **{warned} jobs warned that this machine could not run them** (see `WARNING numerics` in logs/)."
    return text + ", none warned."


def rollout_seconds(root: Path) -> tuple[float, int]:
    """Seconds and steps of the open loops the run's jobs played with `mujoco.rollout`, summed over
    every job log that states them (`g2p.pipeline.log_rollout`)."""
    seconds, steps = 0.0, 0
    logs = Path(root) / "logs"
    for f in sorted(logs.glob("*/*.log")) if logs.is_dir() else []:
        for m in ROLLOUT_LINE.finditer(f.read_text(errors="replace")):
            seconds, steps = seconds + float(m["s"]), steps + int(m["n"])
    return seconds, steps


def machine_cores() -> int:
    """The CPUs this process may run on (its affinity mask: a container's or `taskset`'s limit,
    which `os.cpu_count()` ignores)."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except AttributeError:  # no affinity call on this platform
        return os.cpu_count() or 1


def physics_floor(root: Path, total_steps: int) -> list[str]:
    """The run's physics floor: total physics steps x the us per step of `mujoco.rollout` on the
    same model, divided by the CPUs this machine lets the run use; and the elapsed time since the run's config
    snapshot, against it. Two prices per step, both measured in this run: the `calibrate` job's
    (data/calibration.json: best of a few rollouts, taken early, alone or beside one job), and the
    rollouts inside the evaluate and refine jobs themselves (every open loop is one
    `mujoco.rollout` call; each job's log states their seconds and steps), which see the machine
    as the study's own jobs found it, over the whole run."""
    cal_path, snap_path = Path(root) / paths.CALIBRATION, Path(root) / paths.CONFIG_SNAPSHOT
    if not cal_path.is_file():
        return [f"Physics floor: not computed (`{paths.CALIBRATION}` is missing; rule `calibrate` writes it).", ""]
    from g2p.experiments.calibrate import read_calibration

    cal = read_calibration(cal_path)
    cores = machine_cores()
    elapsed = time.time() - snap_path.stat().st_mtime if snap_path.is_file() else float("nan")
    us_cal = float(cal["us_per_step"])
    floor = total_steps * us_cal * 1e-6 / cores
    lines = [f"Physics floor: {total_steps:,} steps × {us_cal:.2f} µs per step "
             f"(`mujoco.rollout`, one thread, the calibration job of this run: `{paths.CALIBRATION}`) ÷ {cores} cores "
             f"(the CPUs this machine lets the run use; a run given fewer with `--cores` cannot reach it) = "
             f"**{floor:.0f} s**. Elapsed since the config snapshot (the run's first job) until this report: "
             f"{elapsed:.0f} s, **{elapsed / floor:.2f} × the floor** (a resumed or partial run makes this "
             f"ratio meaningless)."]
    seconds, steps = rollout_seconds(root)
    if steps:
        us_run = seconds / steps * 1e6
        floor_run = total_steps * us_run * 1e-6 / cores
        lines[0] += (f" Priced at the rollouts inside the study's own jobs ({steps:,} open-loop steps in "
                     f"{seconds:.1f} s: {us_run:.2f} µs per step, {us_run / us_cal:.2f} × the calibration's), "
                     f"the floor is **{floor_run:.0f} s** and the run **{elapsed / floor_run:.2f} ×** it.")
    return [*lines, ""]
