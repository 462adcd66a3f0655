"""Glue between Snakemake and the library: config snapshot, per-job parameters, job logging.

Rules pass each job only the config sections it depends on (as JSON `params`), so Snakemake's
params rerun-trigger reruns exactly the jobs whose parameters changed.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import platform
import re
import sys
import time
import traceback
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from g2p.artifacts.parquet import corrupt, write_text

# Sections every resolved config has: a snapshot without one is cut short or not a snapshot.
SNAPSHOT_SECTIONS = ("experiment", "main_map", "map", "plant", "seed")


def snapshot_config(cfg: Mapping[str, Any], path: str | Path) -> Path:
    """Write the resolved config as YAML (the job of rule config_snapshot, which Snakemake reruns
    when the config changes; nothing else writes it)."""
    return write_text(yaml.safe_dump(dict(cfg), sort_keys=True), Path(path))


def changed_keys(a: Any, b: Any, prefix: str = "") -> list[str]:
    """The dotted keys at which two resolved configs differ (a list or a leaf compared whole)."""
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        return [k for key in sorted(set(a) | set(b), key=str)
                for k in changed_keys(a.get(key), b.get(key), f"{prefix}{key}.")]
    return [] if a == b else [prefix.rstrip(".") or "<root>"]


def read_snapshot(path: str | Path) -> dict[str, Any]:
    """The config snapshot at `path` (rule config_snapshot's output); a damaged one (not UTF-8, not
    YAML, not a mapping, a section missing) raises CorruptArtifactError naming it and its remedy."""
    path = Path(path)
    try:
        cfg = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as e:
        raise corrupt(path, f"not readable YAML ({type(e).__name__})") from None
    if not isinstance(cfg, dict):
        raise corrupt(path, f"holds a {type(cfg).__name__}, not a config")
    missing = [k for k in SNAPSHOT_SECTIONS if k not in cfg]
    if missing:
        raise corrupt(path, f"has no {missing} (cut short?)")
    return cfg


def earlier_run_note(cfg: Mapping[str, Any], path: str | Path, report: bool = False) -> str | None:
    """What the Snakefile says when the working directory's config snapshot (`path`) is another
    config's: its outputs are that run's, so a target (a report of it included) needs the same
    overrides. None when there is no snapshot or it is this config. `report`: the invocation is
    `snakemake --report`, which the Snakefile then refuses (the report would describe a run this
    directory does not hold)."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        old = read_snapshot(path)
    except ValueError as e:  # CorruptArtifactError: the note names the file and the command that rewrites it
        return f"g2p note: {e}"
    keys = changed_keys(old, dict(cfg))
    if not keys:
        return None
    by_section: dict[str, list[str]] = {}
    for k in keys:
        by_section.setdefault(k.split(".", 1)[0], []).append(k)
    where = ", ".join(ks[0] if len(ks) == 1 else f"{s} ({len(ks)} keys)" for s, ks in by_section.items())
    if report:
        return (f"g2p error: snakemake --report describes this working directory's run, which was made with another "
                f"config ({path} differs from this invocation's in {where}). Pass the --config overrides the run "
                f"had (after the quick first look: --config overrides='[\"preset=quick\"]'), or run `all` with this "
                f"config first. No report written.")
    return (f"g2p note: this working directory's outputs were made with another config ({path} differs from this "
            f"invocation's in {where}: other overrides, an edited conf/ or {path}, or another g2p version). Jobs whose "
            f"parameters changed will run again; to build on that run or report it (snakemake --report), pass the "
            f"--config overrides it was run with.")


# `pipeline` keys that decide how the work is cut into jobs or run, never what a job writes: left
# out of every job's params, so that a change reruns no job for them. max_jobs is a guard checked
# at config load (raising it reruns only the config snapshot and the report); malloc_mmap_threshold
# reaches the jobs through their environment (`malloc_environment`); maps_per_job groups the
# learners a train_map job fits (bit for bit each fitted alone), yet regrouping still reruns the
# train_map jobs, whose set of inputs changes, and so the jobs that read their maps. What a job asks
# its executor for (memory, time) is the `resources` section, which no job's params hold.
EXECUTION_ONLY = ("maps_per_job", "max_jobs", "malloc_mmap_threshold")


def job_resources(cfg: Mapping[str, Any], rule: str, *, learners: int = 0, steps: int = 0) -> dict[str, int]:
    """What a job of `rule` asks its executor for (conf/resources, Snakemake's `mem_mb` in MB and
    `runtime` in minutes): the rule's base, grown by the learners of a group job (babble, train_map)
    or by the physics steps of an evaluate job, rounded up."""
    r = cfg["resources"][rule]
    mem = (float(r["mem_mb"]) + float(r.get("mem_mb_per_learner", 0)) * learners
           + float(r.get("mem_mb_per_million_steps", 0)) * steps / 1e6)
    runtime = float(r["runtime"]) + float(r.get("runtime_per_learner", 0)) * learners
    return {"mem_mb": math.ceil(mem), "runtime": math.ceil(runtime)}


def _describe(sections: Mapping[str, Any]) -> str:
    """A job config's sections by name and a digest of their whole content."""
    digest = hashlib.sha256(json.dumps(sections, sort_keys=True).encode()).hexdigest()[:16]
    name = sections.get("experiment_name")
    keys = [f"experiment {name}" if k == "experiment" and name else k for k in sections
            if k not in ("experiment_name", "task_modules")]
    return f"sections {', '.join(keys)} (sha256 {digest})"


class JobParams(str):
    """A job's config sections as JSON (what the job reads).

    Snakemake keeps `repr` of each param to see whether it changed, and prints both the old and the
    new one in the job's reason: the repr is the sections' names and a digest of the whole JSON,
    so any change still reruns the job, and a reason line stays one short line instead of the
    sections dumped twice (tens of kB per job)."""

    def __repr__(self) -> str:
        return repr(_describe(json.loads(self)))


def stage_params(cfg: Mapping[str, Any], keys: Iterable[str], extra: Mapping[str, Any]) -> JobParams:
    """JSON of the named top-level sections (without `EXECUTION_ONLY`); `experiment=NAME` selects one
    experiment, `experiments=[NAME, ...]` those (a figure of several experiments)."""
    out: dict[str, Any] = {k: cfg[k] for k in keys}
    if "experiments" in extra and "experiment" in out:
        out["experiment"] = {n: cfg["experiment"][n] for n in extra["experiments"] if n in cfg["experiment"]}
    if "pipeline" in out:
        out["pipeline"] = {k: v for k, v in out["pipeline"].items() if k not in EXECUTION_ONLY}
    if "experiment" in extra:
        from g2p.experiments.spec import borrowed_conditions

        name = extra["experiment"]
        # and the experiments whose runs it shares (they decide which ones: spec.borrowed_conditions)
        sources = sorted({src for src, _ in borrowed_conditions(cfg, name).values()})
        out["experiment"] = {name: cfg["experiment"][name], **{s: cfg["experiment"][s] for s in sources}}
        out["experiment_name"] = name
        if "task" in out:  # only this experiment's task, so editing another task reruns nothing here
            task = cfg["experiment"][name]["task"]
            out["task"] = {task: cfg.get("task", {}).get(task) or {}}
    # The task modules only where a task the job reads comes from one: adding a module (and an
    # experiment with its task) reruns no job of the other experiments, nor babbling or training.
    from g2p.tasks import builtin

    uses_module = any(not builtin(str(e.get("task"))) for e in (out.get("experiment") or {}).values())
    out["task_modules"] = list(cfg.get("task_modules") or []) if uses_module else []
    if "numerics" in cfg:  # the kernels decide a job's bits: a change reruns every job
        out["numerics"] = cfg["numerics"]
    out.update({k: v for k, v in extra.items() if k not in ("experiment", "experiments")})
    return JobParams(json.dumps(out, sort_keys=True))


# The machine's mujoco.rollout speed as a job found it: seconds and steps of the open loops it
# played with `mujoco.rollout` alone, one line in the job's log (wall times stay out of artifacts,
# which are the same bytes for the same config). The report's floor prices the run's steps at it
# (g2p.report.provenance.physics_floor).
ROLLOUT_LINE = re.compile(r"^\[rollout\] (?P<s>[0-9.e+-]+) s for (?P<n>[0-9]+) steps$", re.MULTILINE)


def log_rollout(seconds: float, steps: int) -> None:
    print(f"[rollout] {float(seconds)!r} s for {int(steps)} steps", flush=True)


# Which vector kernels every job computes with (config `numerics.isa`). torch, MKL and numpy each
# pick their kernels for the CPU they run on at start-up, and the kernels round differently: the
# same config trained bit-different maps on a CPU with AVX-512 than on one without, and every
# number after the maps followed (three machines gave 4, 6 and 7 of 11 claims holding). With
# "x86-64-v3" every job runs the AVX2 kernels of all three (and of OpenBLAS) whatever the x86-64 CPU, so a config
# gives the same artifacts on any machine with AVX2; "native" lets each machine use its fastest.
TORCH_CAPABILITY_ENV, MKL_CBWR_ENV, NUMPY_DISABLE_ENV = "ATEN_CPU_CAPABILITY", "MKL_CBWR", "NPY_DISABLE_CPU_FEATURES"
OPENBLAS_CORETYPE_ENV = "OPENBLAS_CORETYPE"  # numpy's and scipy's OpenBLAS: its kernels by CPU name
_PINNED = {"x86-64-v3": {"torch": "AVX2", "mkl": "AVX2", "openblas": "Haswell"}}
NUMERICS_ISAS = (*_PINNED, "native")
# The line `numerics_in_use` ends a job's log with, and its warning (the report's provenance counts them).
NUMERICS_LINE = re.compile(r"^\[[a-z_0-9]+\] (?:(WARNING) numerics|numerics\.isa .*?(?:torch kernels (\w+))?$)",
                           re.MULTILINE)


def _x86() -> bool:
    return platform.machine().lower() in ("x86_64", "amd64")


def _numpy_dispatch() -> tuple[list[str], dict[str, bool]]:
    """numpy's runtime-dispatched kernel targets and which of them this process enabled."""
    try:
        from numpy._core import _multiarray_umath as um  # numpy >= 2
    except ImportError:  # numpy 1.x
        from numpy.core import _multiarray_umath as um
    return list(um.__cpu_dispatch__), dict(um.__cpu_features__)


def _beyond_avx2(target: str) -> bool:
    return target.startswith("AVX512") or target == "X86_V4"


def numerics_environment(cfg: Mapping[str, Any]) -> dict[str, str]:
    """The environment that makes every job use the kernels of `numerics.isa` (empty for
    "native", and on a CPU that is not x86-64, where the setting has no meaning)."""
    isa = str(cfg["numerics"]["isa"])
    if isa not in NUMERICS_ISAS:
        raise ValueError(f"numerics.isa: {isa!r}; allowed: {list(NUMERICS_ISAS)}")
    if isa == "native" or not _x86():
        return {}
    dispatch, _ = _numpy_dispatch()
    pin = _PINNED[isa]
    return {TORCH_CAPABILITY_ENV: pin["torch"].lower(), MKL_CBWR_ENV: pin["mkl"], OPENBLAS_CORETYPE_ENV: pin["openblas"],
            NUMPY_DISABLE_ENV: " ".join(d for d in dispatch if _beyond_avx2(d))}


def numerics_in_use(cfg: Mapping[str, Any]) -> tuple[str, str | None]:
    """What this process computes with, as one log line, and a warning when it is not what
    `numerics.isa` asks for (e.g. a CPU without AVX2, or a job started outside Snakemake)."""
    isa = str(cfg["numerics"]["isa"])
    dispatch, on = _numpy_dispatch()
    numpy_on = [d for d in dispatch if on.get(d)]
    parts = [f"numerics.isa {isa}", f"numpy kernels {' '.join(numpy_on) or 'baseline'}",
             f"MKL_CBWR {os.environ.get(MKL_CBWR_ENV, 'unset')}",
             f"OpenBLAS core {os.environ.get(OPENBLAS_CORETYPE_ENV, 'unset')}"]
    torch = sys.modules.get("torch")
    if torch is not None:
        parts.append(f"torch kernels {torch.backends.cpu.get_cpu_capability()}")
    wrong = []
    if isa in _PINNED and _x86():
        if any(_beyond_avx2(d) for d in numpy_on):
            wrong.append("numpy dispatches AVX-512 kernels")
        if not on.get("AVX2", False):
            wrong.append("this CPU has no AVX2")
        if torch is not None and torch.backends.cpu.get_cpu_capability() != _PINNED[isa]["torch"]:
            wrong.append(f"torch runs {torch.backends.cpu.get_cpu_capability()} kernels")
        for env, want in ((MKL_CBWR_ENV, _PINNED[isa]["mkl"]), (OPENBLAS_CORETYPE_ENV, _PINNED[isa]["openblas"])):
            if os.environ.get(env) != want:
                wrong.append(f"{env} is not {want}")
    warning = (f"WARNING numerics: {isa} asked for, but {'; '.join(wrong)}: this job's results may differ in their "
               "last bits from another machine's (run it through snakemake, which sets numerics_environment)") if wrong else None
    return ", ".join(parts), warning


MALLOC_MMAP_THRESHOLD_ENV = "MALLOC_MMAP_THRESHOLD_"  # glibc reads it when a process starts


def malloc_environment(cfg: Mapping[str, Any]) -> dict[str, str]:
    """The environment that makes every job's C library map each allocation of at least
    `pipeline.malloc_mmap_threshold` bytes and hand it back when freed (glibc's M_MMAP_THRESHOLD;
    other C libraries ignore the variable). glibc's default threshold rises to the largest block
    freed (up to 32 MB); from then on a refine job's pools, re-allocated bigger at each refit, leave
    holes on the heap that only grow it. 0: the C library's default (nothing set). The Snakefile
    puts this in its own environment when it loads, which every job inherits (a local job's process,
    a cluster job's submission); it is in no job's params, so a change reruns no job."""
    n = int(cfg["pipeline"]["malloc_mmap_threshold"])
    return {MALLOC_MMAP_THRESHOLD_ENV: str(n)} if n > 0 else {}


def torch_threads(n: int) -> None:
    """torch's intra-op threads in this process, without importing torch in a job that never
    trains (its import costs seconds): set now if torch is loaded, else in OMP_NUM_THREADS, which
    torch reads when it is imported."""
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(n)
    else:
        os.environ["OMP_NUM_THREADS"] = str(n)


class JobConfig(dict):
    """A figure job's config sections (the `config` param of rule plot_figure).

    Snakemake compares params by `repr` and the HTML report's job-parameters panel prints them
    with `str`: both name the sections and a digest of their whole content (as `JobParams`), so
    any change of a section reruns the figure, and neither dumps the sections.
    """

    @classmethod
    def of(cls, cfg: Mapping[str, Any], sections: Sequence[str], experiment: str = "",
           experiments: Sequence[str] = ()) -> JobConfig:
        """`experiment`: the one experiment a figure draws; `experiments`: those a figure of several draws."""
        extra = {"experiment": experiment} if experiment else {"experiments": list(experiments)} if experiments else {}
        return cls(json.loads(stage_params(cfg, sections, extra)))

    def __str__(self) -> str:
        return _describe(self)

    def __repr__(self) -> str:
        return repr(_describe(self))

    __format__ = lambda self, spec: format(str(self), spec)  # noqa: E731  (f-strings use __format__)


@contextlib.contextmanager
def job(smk) -> Iterator[dict]:
    """Run a Snakemake script body with stdout/stderr in its log and its config parsed.

    Yields the job's config dict; an exception is written to the log with its traceback and
    re-raised so Snakemake marks the job failed (and removes its outputs).
    """
    log = Path(smk.log[0]) if smk.log else None
    params = getattr(smk.params, "cfg", None)
    cfg = json.loads(params) if params else {}
    stream = open(log, "w", buffering=1) if log else sys.stderr
    old = sys.stdout, sys.stderr
    sys.stdout = sys.stderr = stream
    t0 = time.perf_counter()
    try:
        mmap = os.environ.get(MALLOC_MMAP_THRESHOLD_ENV)
        print(f"[{smk.rule}] start {time.strftime('%Y-%m-%d %H:%M:%S')}"
              + (f" ({MALLOC_MMAP_THRESHOLD_ENV}={mmap})" if mmap else ""), flush=True)
        if cfg.get("task_modules"):
            from g2p.config import import_task_modules

            import_task_modules(cfg)
        if "pipeline" in cfg:
            torch_threads(int(cfg["pipeline"].get("torch_threads", 1)))
        yield cfg
        if "numerics" in cfg:  # after the work: torch's kernel level is known once torch is in use
            line, warning = numerics_in_use(cfg)
            print(f"[{smk.rule}] {line}", flush=True)
            if warning:
                print(f"[{smk.rule}] {warning}", flush=True)
        print(f"[{smk.rule}] done in {time.perf_counter() - t0:.2f} s", flush=True)
    except BaseException:
        traceback.print_exc(file=stream)
        raise
    finally:
        sys.stdout, sys.stderr = old
        if log:
            stream.close()
