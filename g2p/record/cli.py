"""`g2p record` and `g2p view`: thin wrappers over record_run and the Rerun viewer.

Both read the config the pipeline ran with (the snapshot <data>/config.yaml) so a recording
poses the same plant the logs came from; without a snapshot they compose conf/ afresh.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

from g2p import paths
from g2p.artifacts.parquet import CorruptArtifactError
from g2p.record.logs import shard_paths
from g2p.record.run import record_run
from g2p.record.screenshot import (
    check_ports_free,
    serve_command,
    stop_group,
    stopped_on_signals,
    viewer_url,
    with_ports,
)
from g2p.record.settings import RecordError, load_config, run_path, sample_refinements, verified_recording


def _inside(path: str | Path, folder: str) -> bool:
    return Path(path).resolve().is_relative_to(Path(folder).resolve())


def record(experiment: str, trial: int, refinement: int | None = None, data_dir: str | Path = "data",
           out: str | Path | None = None, learner: int | None = None, trial_name: str = "--trial") -> Path:
    """Record one trial from <data_dir>/runs/<experiment>/.

    refinement None: an evaluation experiment's only run set, or a learning study's sampled
    refinements (`record.sample.refinement_every`), exactly as the pipeline records them at the
    same default path; an integer records that one refinement. learner None: the sample
    learner (`record.sample.learner`), at the pipeline's path; another learner of an evaluation
    experiment goes to trial_<N>_learner_<M>.rrd. `trial_name`: how a bad trial is named in the error.
    """
    cfg = load_config(data_dir)
    if experiment not in cfg["experiment"]:
        raise RecordError(f"unknown experiment {experiment!r}; allowed: {sorted(cfg['experiment'])}")
    exp = cfg["experiment"][experiment]
    learning = exp["kind"] == "refinement"
    if not 0 <= trial < int(exp["trials"]):  # before any log is read (a huge number overflows a filter)
        raise RecordError(f"{trial_name} {trial}: experiment {experiment!r} has trials 0..{int(exp['trials']) - 1}")
    if refinement is not None and not (learning and 1 <= refinement <= int(exp["refinements"])):
        allowed = f"1..{int(exp['refinements'])}" if learning else "none (an evaluation experiment does not refine)"
        raise RecordError(f"--refinement {refinement}: experiment {experiment!r} has refinements {allowed}")
    if learner is not None and learning:
        raise RecordError(f"--learner {learner}: experiment {experiment!r} is a refinement study, whose learner is "
                          f"its trial; use --trial")
    if out is None:
        out = run_path(experiment, trial, refinement, learner=learner)
    elif Path(out).suffix != ".rrd" or Path(out).is_dir():
        raise RecordError(f"--out {str(out)!r}: allowed: a file path ending in .rrd (a recording; an existing "
                          f".rrd and its .rrd.sha256 are replaced, nothing else is)")
    elif _inside(out, paths.RECORDINGS) and Path(out).resolve() != Path(run_path(experiment, trial, refinement,
                                                                                   learner=learner)).resolve():
        # the pipeline's recordings are its outputs: another run's file there would pass for that run's
        raise RecordError(f"--out {str(out)!r} is in the pipeline's {paths.RECORDINGS}/, where each file is one run's "
                          f"recording; allowed: this run's own path there (the default, no --out) or a path outside it")
    if refinement is not None:
        refs: list[int] | None = [refinement]
    elif learning:
        refs = list(sample_refinements(cfg, experiment))
    else:
        refs = None
    losses = sorted((Path(data_dir) / "training" / experiment).glob("shard_*.parquet")) if learning else []
    return record_run(cfg, shard_paths(data_dir, experiment), experiment, trial, out, refs, learner=learner,
                      loss_paths=losses)


def record_command(args: argparse.Namespace) -> int:
    """`g2p record EXPERIMENT --trial N [--refinement R] [--data DIR] [--out PATH]`."""
    try:
        path = record(args.experiment, args.trial, args.refinement, args.data, args.out, getattr(args, "learner", None))
    except RecordError as exc:
        print(f"g2p record: {exc}", file=sys.stderr)
        return 2
    print(f"{path} ({path.stat().st_size / 1e6:.2f} MB)")
    return 0


def _viewer_command(path: Path, view_cfg: dict) -> list[str]:
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or sys.platform in ("darwin", "win32"):
        return [sys.executable, "-m", "rerun_cli", str(path)]
    # No display: serve the web viewer on the configured local address instead of a window.
    return serve_command(path, view_cfg)


def resolve_target(target: str, data_dir: str | Path) -> Path:
    """An existing .rrd as is; EXPERIMENT or EXPERIMENT/TRIAL is recorded first (trial 0 by default)."""
    p = Path(target)
    if p.suffix == ".rrd":
        return verified_recording(p)
    name, _, trial = target.partition("/")
    if trial and not trial.isdigit():
        raise RecordError(f"view target {target!r}: the trial after '/' must be an integer, e.g. cyclical/0")
    return record(name, int(trial or 0), None, data_dir, trial_name=f"view target {target!r}: trial")


def view_command(args: argparse.Namespace) -> int:
    """`g2p view TARGET [--data DIR] [--port N] [--grpc-port M]`: open a recording (recording a run first if needed)."""
    try:
        path = resolve_target(args.target, args.data)
        view = with_ports(load_config(args.data)["record"]["view"], args.port, args.grpc_port)
        cmd = _viewer_command(path, view)
        if "--web-viewer" in cmd:
            check_ports_free(view)
    except (RecordError, CorruptArtifactError) as exc:
        print(f"g2p view: {exc}", file=sys.stderr)
        return 2
    if "--web-viewer" in cmd:
        print(f"no display: open {viewer_url(view)} in a browser (Ctrl-C stops the server)")
    return run_viewer(cmd)


def run_viewer(cmd: list[str]) -> int:
    """Run the viewer in its own process group and stop that whole group when it ends, on Ctrl-C or
    on SIGTERM/SIGHUP: `python -m rerun_cli` starts the viewer binary as a child, which would
    otherwise keep running (and keep its ports) after g2p view is gone."""
    proc = subprocess.Popen(cmd, start_new_session=True)
    try:
        with stopped_on_signals():
            return proc.wait()
    except KeyboardInterrupt:
        return 130
    finally:
        stop_group(proc)
