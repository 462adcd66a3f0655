"""The SLURM profile (profiles/slurm) on a real SLURM cluster, against a local run of the same target.

Marked `slurm`: these tests need the `cluster` extra and a running cluster that this user may
submit to; `.ci/run` brings up a one-node cluster on 127.0.0.1 (`.ci/slurm/up.sh`, as root) and
tears it down. Without one, deselect them: `pytest -m "not slurm"`. A selected test never skips:
no cluster is a failure that says how to start one.

The target is one experiment's metrics on the quick preset (babbling, map training, evaluate
shards, metrics); which jobs that is comes from the local run, never from a list here.
"""

from __future__ import annotations

import collections
import importlib.util
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yte

from g2p import paths

pytestmark = pytest.mark.slurm

REPO = Path(__file__).resolve().parents[1]
PROFILE = REPO / "profiles" / "slurm"
QUICK = ["preset=quick"]
TARGET = paths.metrics("cyclical")
RUN_TIMEOUT = 900  # s: a hang guard for one workflow run, not a timing claim
CANCEL_EXIT_TIMEOUT = 300  # s: a cancelled job must end the workflow (non-zero) within this
POLL = 1.0  # s between looks at the queue while waiting for a job to cancel

FINISHED = re.compile(r"Finished jobid: \d+ \(Rule: (\w+)\)")
SUBMITTED = re.compile(r"submitted with SLURM jobid (\d+)")
RUN_ID = re.compile(r"SLURM run ID: (\S+)")


def _slurm(*args: str) -> str:
    out = subprocess.run(args, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, f"{' '.join(args)} failed: {out.stderr}"
    return out.stdout


def _queue(run_id: str) -> dict[str, dict[str, str]]:
    """Every job of one workflow run that the controller knows (finished ones for MinJobAge)."""
    rows = _slurm("squeue", "--states=all", "--noheader", "--name", run_id, "--format=%i|%T|%P|%k")
    jobs = {}
    for line in rows.splitlines():
        jid, state, partition, comment = line.split("|", 3)
        jobs[jid] = {"state": state, "partition": partition, "comment": comment}
    return jobs


@pytest.fixture(scope="module")
def cluster() -> dict[str, str]:
    """The cluster's partitions ({name: "default" | ""}), after checking it answers."""
    hint = "start a one-node cluster with `bash .ci/slurm/up.sh` (as root) or deselect: pytest -m 'not slurm'"
    if importlib.util.find_spec("snakemake_executor_plugin_slurm") is None:
        pytest.fail("snakemake-executor-plugin-slurm is not installed: pip install -e '.[dev,cluster]'")
    if shutil.which("sbatch") is None:
        pytest.fail(f"no SLURM client (sbatch) on PATH: {hint}")
    # Without a slurm.conf a Slurm command looks for the controller in DNS: never run one then.
    conf = Path(os.environ.get("SLURM_CONF", "/etc/slurm/slurm.conf"))
    if not conf.is_file():
        pytest.fail(f"no SLURM configuration at {conf} (SLURM_CONF): {hint}")
    info = subprocess.run(["sinfo", "--noheader", "--format=%P|%T"], capture_output=True, text=True, timeout=60)
    if info.returncode != 0 or not info.stdout.strip():
        pytest.fail(f"the SLURM cluster of {conf} does not answer (sinfo: {info.stderr.strip()}): {hint}")
    parts = {}
    for line in info.stdout.splitlines():
        name, state = line.split("|")
        if state in ("idle", "mixed", "allocated", "completing"):
            parts[name.rstrip("*")] = "default" if name.endswith("*") else ""
    if not parts:
        pytest.fail(f"no partition of the SLURM cluster has a usable node: {info.stdout}")
    return parts


def _command(workdir: Path, *args: str, slurm: bool) -> list[str]:
    mode = ["--workflow-profile", str(PROFILE)] if slurm else ["--cores", "2"]
    return [sys.executable, "-m", "snakemake", "-s", str(REPO / "Snakefile"), "--directory", str(workdir),
            *mode, *args, "--config", f"overrides={json.dumps(QUICK)}"]


STARTED: list[tuple[subprocess.Popen, Path]] = []


def _start(workdir: Path, *args: str, slurm: bool, env=None, name: str = "run") -> tuple[subprocess.Popen, Path]:
    log = workdir.with_name(f"{workdir.name}.{name}.log")
    with open(log, "w") as out:  # the child keeps its own copy of the descriptor
        proc = subprocess.Popen(_command(workdir, *args, slurm=slurm), stdout=out, stderr=subprocess.STDOUT,
                                env=env, start_new_session=True)
    STARTED.append((proc, log))
    return proc, log


def _kill(proc: subprocess.Popen, log: Path) -> None:
    """Kill a run (the process group it leads) and cancel the SLURM jobs it submitted."""
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    for run_id in RUN_ID.findall(log.read_text()):
        subprocess.run(["scancel", "--name", run_id], timeout=60)


@pytest.fixture(autouse=True)
def _no_leftovers():
    """A run that a failing test leaves behind is killed and its jobs cancelled."""
    yield
    while STARTED:
        proc, log = STARTED.pop()
        if proc.poll() is None:
            _kill(proc, log)


def _finish(proc: subprocess.Popen, log: Path, timeout: float) -> str:
    """Wait for a run; a hang fails the test (the run is killed, its jobs cancelled)."""
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        _kill(proc, log)
        pytest.fail(f"snakemake did not end within {timeout} s; its log ends:\n{log.read_text()[-3000:]}")
    return log.read_text()


def _run(workdir: Path, *args: str, slurm: bool, env=None, name: str = "run") -> tuple[int, str]:
    proc, log = _start(workdir, *args, slurm=slurm, env=env, name=name)
    text = _finish(proc, log, RUN_TIMEOUT)
    return proc.returncode, text


def _finished_rules(log: str) -> collections.Counter:
    return collections.Counter(FINISHED.findall(log))


@pytest.fixture(scope="module")
def local_run(tmp_path_factory) -> dict:
    """The target run locally: its metrics' bytes and the rules of the jobs it ran."""
    workdir = tmp_path_factory.mktemp("local")
    code, log = _run(workdir, TARGET, slurm=False)
    assert code == 0, log[-3000:]
    rules = _finished_rules(log)
    assert rules, log[-3000:]
    return {"metrics": (workdir / TARGET).read_bytes(), "rules": rules}


def test_profile_groups_are_rules_of_the_workflow(tmp_path, cluster):
    """Every rule the profile groups exists (a renamed rule would silently leave its group), and
    the grouped DAG of the whole quick study is valid (a group must be closed under dependencies)."""
    with open(PROFILE / "config.yaml") as f:
        profile = yte.process_yaml(f, require_use_yte=True)
    listed = subprocess.run(_command(tmp_path, "--list-rules", slurm=True), capture_output=True, text=True,
                            timeout=RUN_TIMEOUT)
    assert listed.returncode == 0, listed.stderr[-3000:]
    rules = set(listed.stdout.split())
    assert set(profile["groups"]) <= rules, f"not rules of the workflow: {sorted(set(profile['groups']) - rules)}"
    dry = subprocess.run(_command(tmp_path, "--dry-run", "all", slurm=True), capture_output=True, text=True,
                         timeout=RUN_TIMEOUT)
    assert dry.returncode == 0, (dry.stdout + dry.stderr)[-3000:]
    for group in set(profile["groups"].values()) | {"learn"}:  # learn: set by the babble and train_map rules
        assert f"Group job {group} " in dry.stdout, f"no job of group {group} in the dry run of all"


def test_slurm_run_is_identical_to_local(tmp_path, cluster, local_run):
    """Every job goes through sbatch (the controller lists it COMPLETED under this run's name, in
    the partition the user's SBATCH_PARTITION names) and the metrics are byte-identical."""
    # A partition other than the default one, where the cluster has it: proves the user's setting wins.
    partition = next((p for p, d in cluster.items() if not d), next(iter(cluster)))
    env = dict(os.environ, SBATCH_PARTITION=partition)
    workdir = tmp_path / "slurm"
    code, log = _run(workdir, TARGET, slurm=True, env=env)
    assert code == 0, log[-3000:]
    (run_id,) = RUN_ID.findall(log)
    submitted = set(SUBMITTED.findall(log))
    jobs = _queue(run_id)
    assert submitted and set(jobs) == submitted, (jobs, submitted)
    assert {j["state"] for j in jobs.values()} == {"COMPLETED"}, jobs
    assert {j["partition"] for j in jobs.values()} == {partition}, jobs
    # Short jobs share submissions (the profile's groups): fewer SLURM jobs than workflow jobs.
    assert len(jobs) < sum(local_run["rules"].values()), jobs
    assert _finished_rules(log) == local_run["rules"]
    # Byte-identical: the metrics hold no wall time, host or path, so a run anywhere writes the same file.
    assert (workdir / TARGET).read_bytes() == local_run["metrics"]
    # numerics.isa reached every job through sbatch (--export=ALL): each ran the pinned kernels.
    lines = [ln for f in (workdir / "logs").glob("*/*.log") for ln in f.read_text().splitlines() if "numerics" in ln]
    assert lines and all("numerics.isa x86-64-v3" in ln and "WARNING" not in ln for ln in lines), lines[:3]


def _cancel_a_running_job(proc: subprocess.Popen, log: Path) -> str:
    """Once some job of the run has completed, scancel one that is running; its SLURM id."""
    deadline = time.monotonic() + RUN_TIMEOUT
    while time.monotonic() < deadline and proc.poll() is None:
        ids = RUN_ID.findall(log.read_text())
        jobs = _queue(ids[0]) if ids else {}
        states = {j["state"] for j in jobs.values()}
        running = sorted((jid for jid, j in jobs.items() if j["state"] == "RUNNING"), key=int)
        if "COMPLETED" in states and running:
            _slurm("scancel", running[-1])
            return running[-1]
        time.sleep(POLL)
    pytest.fail(f"no job to cancel: the run ended or never had a running job after a completed one\n"
                f"{log.read_text()[-3000:]}")


def test_cancelled_job_fails_the_run_and_a_rerun_resumes(tmp_path, cluster, local_run):
    """scancel one running job (no retries): the workflow exits non-zero within the limit, and after
    --unlock a rerun runs only the jobs that had not finished and writes the same metrics."""
    workdir = tmp_path / "cancel"
    proc, log = _start(workdir, TARGET, "--retries", "0", slurm=True)
    cancelled = _cancel_a_running_job(proc, log)
    text = _finish(proc, log, CANCEL_EXIT_TIMEOUT)
    assert proc.returncode != 0, text[-3000:]
    (run_id,) = RUN_ID.findall(text)
    assert _queue(run_id)[cancelled]["state"] == "CANCELLED"
    assert re.search(r"Error in (rule|group) ", text), text[-3000:]  # the job's failure, not something else
    done = _finished_rules(text)

    code, unlock = _run(workdir, "--unlock", TARGET, slurm=True, name="unlock")
    assert code == 0, unlock[-3000:]
    code, rerun = _run(workdir, TARGET, slurm=True, name="rerun")
    assert code == 0, rerun[-3000:]
    assert done and _finished_rules(rerun) == local_run["rules"] - done
    assert (workdir / TARGET).read_bytes() == local_run["metrics"]
