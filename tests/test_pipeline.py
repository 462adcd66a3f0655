"""The Snakemake pipeline end to end on the quick preset, in a temporary working directory.

One real run is interrupted with SIGKILL part-way and restarted; the tests then check the
artifacts (schema, provenance, metrics recomputed from the raw logs), idempotence, selective
reruns after a parameter change, and that a new task (a registered function plus one config
file) is scheduled by the pipeline.
"""

from __future__ import annotations

import base64
import json
import os
import platform
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

from g2p import paths as g2p_paths
from g2p.analysis.tables import metrics_from_files
from g2p.artifacts import schema as S
from g2p.artifacts.parquet import read_meta
from g2p.artifacts.runs import read_runs
from g2p.inverse_map import MapBank
from g2p.pipeline import MALLOC_MMAP_THRESHOLD_ENV, NUMERICS_ISAS, malloc_environment, numerics_environment

REPO = Path(__file__).resolve().parents[1]
QUICK = ["preset=quick"]


def smk(workdir: Path, *args: str, overrides=QUICK, extra_config=(), env=None, **kw) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "snakemake", "-s", str(REPO / "Snakefile"), "--directory", str(workdir),
           "--cores", "2", *args, "--config", f"overrides={json.dumps(list(overrides))}", *extra_config]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, **kw)


def _incomplete(workdir: Path) -> set[str]:
    """Outputs Snakemake itself marks incomplete (their job had not finished when it was killed)."""
    marks = workdir / ".snakemake" / "incomplete"
    names = set()
    for m in marks.rglob("*") if marks.exists() else ():
        if not m.is_file():
            continue
        try:  # Snakemake names each marker by the urlsafe base64 of the output path
            names.add(base64.urlsafe_b64decode(m.name.encode()).decode())
        except (ValueError, UnicodeDecodeError):
            continue
    return names


def _outputs(workdir: Path, skip: set[str] = frozenset()) -> dict[str, float]:
    files = [p for p in (workdir / "data").rglob("*") if p.is_file() and p.suffix in (".parquet", ".safetensors")]
    out = {str(p.relative_to(workdir)): p.stat().st_mtime_ns for p in files}
    return {k: v for k, v in out.items() if k not in skip}


@pytest.fixture(scope="session")
def run_dir(tmp_path_factory) -> dict:
    workdir = tmp_path_factory.mktemp("pipeline")
    cmd = [sys.executable, "-m", "snakemake", "-s", str(REPO / "Snakefile"), "--directory", str(workdir),
           "--cores", "2", "all", "--config", f"overrides={json.dumps(QUICK)}"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 300
    # Kill once some evaluate shards are done but the run is far from finished.
    while time.time() < deadline and proc.poll() is None:
        shards = list((workdir / "data" / "runs").glob("*/shard_*.parquet"))
        if len(shards) >= 3:
            break
        time.sleep(0.2)
    assert proc.poll() is None, "the pipeline finished before it could be interrupted"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    # A job with several outputs may have renamed some of them before the kill; Snakemake marks
    # such a job incomplete and reruns it. Everything else that exists is a finished job's output.
    pending = _incomplete(workdir)
    before = _outputs(workdir, skip=pending)
    for name in before:  # whatever exists after a hard kill is complete and readable
        if name.endswith(".parquet"):
            pq.read_table(workdir / name)
    # A hard kill leaves Snakemake's lock behind; the README's recovery is --unlock, then rerun.
    assert smk(workdir, "--unlock").returncode == 0
    res = smk(workdir, "all")
    assert res.returncode == 0, res.stderr[-3000:]
    # temporary files of the killed jobs are gone once their jobs have rerun
    leftovers = [p for p in workdir.rglob("*.tmp") if ".snakemake" not in p.parts]
    return {"dir": workdir, "before": before, "after": _outputs(workdir), "leftovers": leftovers, "log": res.stderr,
            "pending": pending}


def test_restart_after_kill_keeps_finished_jobs(run_dir):
    before, after = run_dir["before"], run_dir["after"]
    assert before, "nothing had finished before the kill"
    unchanged = [k for k in before if after.get(k) == before[k]]
    # Every output that was complete at the kill is reused, not recomputed.
    assert len(unchanged) == len(before), set(before) - set(unchanged)
    assert not run_dir["leftovers"]
    assert len(after) > len(before)


def test_second_run_has_nothing_to_do(run_dir):
    res = smk(run_dir["dir"], "all", "-n")
    assert res.returncode == 0, res.stderr[-2000:]
    assert "Nothing to be done" in res.stdout + res.stderr


def test_the_advice_for_a_damaged_file_rebuilds_it_and_what_reads_it(run_dir):
    """An integrity error tells the user `snakemake --cores all all --forcerun <file>`; in a finished
    run that schedules that file's job and everything downstream of it (dry run). Deleting the file
    alone does not: Snakemake sees nothing to do."""
    from g2p.artifacts.parquet import corrupt

    shard = "data/runs/cyclical/shard_000.parquet"
    advice = str(corrupt(shard, "checksum mismatch"))
    cmd = advice.split("`")[1].split()
    assert cmd[:4] == ["snakemake", "--cores", "all", "all"] and cmd[-2:] == ["--forcerun", shard]
    res = smk(run_dir["dir"], *cmd[3:], "-n")
    assert res.returncode == 0, res.stderr[-2000:]
    table = (res.stdout + res.stderr).split("Job stats:")[1].split("total")[0]
    jobs = {line.split()[0]: int(line.split()[1]) for line in table.splitlines()[3:] if line.strip()}
    # cyclical's shard, and delay's and pi_sensitivity's shards, which copy runs from it
    assert jobs["evaluate"] >= 3 and {"compute_metrics", "write_report"} <= set(jobs), table
    assert "babble_0" not in jobs and "train_map_0" not in jobs and "refine" not in jobs, table


def test_raw_logs_schema_and_provenance(run_dir):
    shards = sorted((run_dir["dir"] / "data" / "runs").glob("*/shard_*.parquet"))
    assert shards
    for p in shards:
        f = pq.ParquetFile(p)
        assert f.schema_arrow.remove_metadata().equals(S.RAW_SCHEMA), p
        meta = read_meta(p)
        assert len(meta["g2p.config_hash"]) == 16
        assert meta["g2p.seed"] == "2019"
        versions = json.loads(meta["g2p.versions"])
        assert versions["mujoco"] != "not installed" and "torch" in versions
        assert int(meta["g2p.physics_steps"]) > 0
    # Each simulating job's own mujoco.rollout speed (the report's floor) is in its log, at most its
    # physics; no wall time is in an artifact (the same config gives the same bytes).
    from g2p.pipeline import ROLLOUT_LINE

    for rule in ("evaluate", "refine"):
        for log in sorted((run_dir["dir"] / "logs" / rule).glob("*.log")):
            found = ROLLOUT_LINE.findall(log.read_text())
            if log.stem.startswith(("cyclical_", "switched_maps_")):  # open loops of their own
                assert len(found) == 1 and int(found[0][1]) > 0 and float(found[0][0]) > 0, log
    written = sorted((run_dir["dir"] / "data").rglob("*.parquet"))
    assert any("training" in p.parts for p in written), "the refinement loss tables are among them"
    for p in written:
        assert not [k for k in read_meta(p) if "rollout" in k or "timing" in k], p
    t = pq.read_table(shards[0])
    for key in S.RUN_KEYS + S.FRAME_KEYS:
        assert t[key].null_count == 0
    fi = t[S.FRAME_INDEX].to_numpy()
    starts = np.flatnonzero(fi == 0)
    assert np.all(np.diff(fi)[np.diff(fi) != 1] < 0)  # frames run 0..N-1 within a run
    assert starts.size >= 2


def test_metrics_recomputed_from_raw_logs_equal_written(run_dir):
    d = run_dir["dir"]
    for mfile in sorted((d / "data" / "metrics").glob("*.parquet")):
        written = pq.read_table(mfile)
        assert written.schema.remove_metadata().equals(S.METRICS_SCHEMA)
        shards = sorted((d / "data" / "runs" / mfile.stem).glob("shard_*.parquet"))
        again = metrics_from_files(shards)
        assert again.num_rows == written.num_rows
        for col in (S.RMSE_HIP, S.RMSE_KNEE, S.ERROR):
            np.testing.assert_array_equal(again[col].to_numpy(), written[col].to_numpy())
        # and the error is the RMSE of the logged angles, recomputed by hand for the first run (in a
        # shard that shares runs with another experiment's, read from there: delay's open loop)
        t = read_runs(shards[0])
        n = int(written[S.N_FRAMES][0].as_py())
        qd = np.column_stack([t[c].to_numpy()[:n].astype(float) for c in S.Q_DES])
        q = np.column_stack([t[c].to_numpy()[:n].astype(float) for c in S.Q])
        assert written[S.ERROR][0].as_py() == pytest.approx(np.sqrt(((qd - q) ** 2).mean(0)).mean(), rel=1e-12)


def test_closed_loop_beats_open_loop_in_quick_run(run_dir):
    m = pq.read_table(run_dir["dir"] / "data" / "metrics" / "cyclical.parquet").to_pandas()
    ol = m[m.controller == "open"].set_index(["trial", "learner"]).error
    cl = m[m.controller == "closed"].set_index(["trial", "learner"]).error
    assert len(ol) == 3 * 2  # the quick preset: 3 tasks x 2 learners
    assert (cl < ol.loc[cl.index]).all()


def test_one_learner_is_the_first_learner_of_many(run_dir, tmp_path):
    """main_map.learners = 1 gives exactly learner 0's rows of the 2-learner run (same maps, same
    raw frames), so a learner's results never depend on how many learners run."""
    res = smk(tmp_path, "data/metrics/cyclical.parquet", overrides=QUICK + ["main_map.learners=1"])
    assert res.returncode == 0, res.stderr[-3000:]
    one = pq.read_table(tmp_path / "data" / "metrics" / "cyclical.parquet").to_pandas()
    many = pq.read_table(run_dir["dir"] / "data" / "metrics" / "cyclical.parquet").to_pandas()
    first = many[many.learner == 0].reset_index(drop=True)
    assert set(one.learner) == {0} and len(one) == len(first)
    for col in (S.TRIAL, S.CONTROLLER, S.RMSE_HIP, S.RMSE_KNEE, S.ERROR):
        assert one[col].tolist() == first[col].tolist()
    m0 = sorted((tmp_path / "data" / "maps").rglob("*.safetensors"))
    assert [p.name for p in m0] == ["map_60s_seed0.safetensors"]
    # The same map, byte for byte, though the full run fitted it in one batch with another learner's
    # (pipeline.maps_per_job) and this run alone.
    other = run_dir["dir"] / m0[0].relative_to(tmp_path)
    assert m0[0].read_bytes() == other.read_bytes()
    assert MapBank.load(m0[0]).n_iter[0] > 0


def test_parameter_change_reruns_only_dependents(run_dir):
    res = smk(run_dir["dir"], "all", "-n", "--quiet", "rules",
              overrides=QUICK + ["+experiment.cyclical.task_params.period=3.0"])
    assert res.returncode == 0, res.stderr[-2000:]
    out = res.stdout + res.stderr
    assert "evaluate" in out and "compute_metrics" in out
    assert "babble" not in out and "train_map" not in out and "refine" not in out
    # the evaluate jobs that rerun are those of the changed experiment and of the experiments that
    # share runs with it (delay, pi_sensitivity: those runs are no longer cyclical's, so they
    # simulate them now), none of the others
    res = smk(run_dir["dir"], "all", "-n", overrides=QUICK + ["+experiment.cyclical.task_params.period=3.0"])
    jobs = [line for line in (res.stdout + res.stderr).splitlines() if line.strip().startswith("wildcards:")]
    evaluated = {w.split("experiment=")[1].split(",")[0] for w in jobs if "shard=" in w}
    assert evaluated == {"cyclical", "delay", "pi_sensitivity"}


def test_a_task_default_reruns_the_babbling_recording_only_for_the_region_it_outlines(run_dir):
    """record_babbling outlines record.babbling.region_task's region: editing another task's
    defaults (or adding a task) leaves it alone; editing that task's reruns it."""
    def rules(*overrides):
        res = smk(run_dir["dir"], "all", "-n", "--quiet", "rules", overrides=QUICK + list(overrides))
        assert res.returncode == 0, res.stderr[-2000:]
        return res.stdout + res.stderr

    from g2p import config

    assert config.load(QUICK)["record"]["babbling"]["region_task"] == "point_to_point"
    out = rules("task.cyclical.cycles=3")
    assert "evaluate" in out and "record_babbling" not in out, out[-2000:]
    assert "record_babbling" in rules("task.point_to_point.hold=3.0")


def test_a_working_directory_of_another_config_is_named_before_anything_runs(run_dir, tmp_path):
    """A target without the overrides the directory was run with: the Snakefile says so, naming
    where the configs differ; `snakemake --report` of that run is refused with the remedy, before
    Snakemake reads an output."""
    res = smk(run_dir["dir"], "all", "-n", "--quiet", overrides=[])
    note = [line for line in res.stderr.splitlines() if line.startswith("g2p note:")]
    assert len(note) == 1 and "outputs were made with another config" in note[0], res.stderr[-2000:]
    assert "main_map (2 keys)" in note[0] and "experiment (" in note[0] and "--config overrides" in note[0]
    report = tmp_path / "r.html"
    res = smk(run_dir["dir"], "--report", str(report), overrides=[])
    err = [line for line in res.stderr.splitlines() if line.startswith("g2p ")]
    assert res.returncode == 2 and len(err) == 1 and err[0].startswith("g2p error: snakemake --report describes"), res.stderr[-2000:]
    assert "main_map (2 keys)" in err[0] and "preset=quick" in err[0] and "No report written" in err[0]
    assert "Missing metadata" not in res.stderr and not report.exists()
    assert "g2p note" not in smk(run_dir["dir"], "all", "-n", "--quiet").stderr  # the run's own overrides: none
    assert "g2p note" not in smk(run_dir["dir"], "--unlock", overrides=[]).stderr  # README's recovery line: no outputs touched


def test_the_html_report_lists_every_recording(run_dir, tmp_path):
    """The front page names each recording with its `g2p view` command, the 12 experiments'
    same-named summary.rrd files included (Snakemake's own file list keeps one per name)."""
    report = tmp_path / "r.html"
    res = smk(run_dir["dir"], "--report", str(report))
    assert res.returncode == 0, res.stderr[-2000:]
    recordings = sorted(p.relative_to(run_dir["dir"]).as_posix() for p in (run_dir["dir"] / "reports").rglob("*.rrd"))
    assert len([r for r in recordings if r.endswith("/summary.rrd")]) > 1, recordings
    text = report.read_text()
    listed = sorted(set(re.findall(r"g2p view (reports/[^<\s\\\"']+\.rrd)", text)))
    assert listed == recordings


def test_a_report_with_a_damaged_recording_is_refused_by_name(run_dir, tmp_path):
    """`snakemake --report` embeds every recording as a download: one whose bytes no longer match
    the SHA-256 written beside it is refused, named with the command that makes it again, and no
    report is written (the recording is left as it was found)."""
    rec = run_dir["dir"] / "reports" / "recordings" / "cyclical" / "trial_0.rrd"
    damaged = bytearray(rec.read_bytes())
    damaged[len(damaged) // 2] ^= 0x01
    report = tmp_path / "r.html"
    err = _report_refused(run_dir["dir"], rec, bytes(damaged), report)
    assert err.startswith("g2p error: 1 file(s) the report would ship or was computed from are damaged: "
                          "reports/recordings/cyclical/trial_0.rrd: its SHA-256 is not the one written beside it"), err
    assert "--forcerun reports/recordings/cyclical/trial_0.rrd" in err and "No report written" in err
    assert not report.exists()
    # a metrics table the report's numbers came from, cut short, is refused the same way
    metrics = run_dir["dir"] / g2p_paths.metrics("cyclical")
    err = _report_refused(run_dir["dir"], metrics, metrics.read_bytes()[: metrics.stat().st_size // 2], report)
    assert err.startswith("g2p error: 1 file(s) the report would ship or was computed from are damaged: "
                          "data/metrics/cyclical.parquet: its footer cannot be read"), err
    assert "--forcerun data/metrics/cyclical.parquet" in err and not report.exists()


def _report_refused(root, path, damaged: bytes, report) -> str:
    """`snakemake --report` with `path` holding `damaged` for the while: exit 2 and one g2p line,
    returned; the file is put back as it was found (bytes and mtime)."""
    whole, stat = path.read_bytes(), path.stat()
    try:
        path.write_bytes(damaged)
        res = smk(root, "--report", str(report))
    finally:
        path.write_bytes(whole)
        os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    err = [line for line in res.stderr.splitlines() if line.startswith("g2p ")]
    assert res.returncode == 2 and len(err) == 1, res.stderr[-2000:]
    return err[0]


def test_the_earlier_run_note_reads_a_snapshot_or_says_it_cannot(tmp_path):
    from g2p import config
    from g2p.pipeline import earlier_run_note, snapshot_config

    cfg = config.load(["preset=quick"])
    assert earlier_run_note(cfg, tmp_path / "none.yaml") is None
    snap = snapshot_config(cfg, tmp_path / "config.yaml")
    assert earlier_run_note(cfg, snap) is None
    note = earlier_run_note(config.load(["preset=quick", "seed=5"]), snap)
    assert "differs from this invocation's in report.bootstrap.seed, seed, stats.bootstrap_seed: other overrides" in note
    snap.write_bytes(b"\xff\xfe: [")
    note = earlier_run_note(cfg, snap)
    assert "not readable YAML" in note and f"--forcerun {snap}" in note, note


@pytest.mark.parametrize("damage, why", [
    (lambda text: b"\xff\xfe" + text, "not readable YAML"),  # not UTF-8
    (lambda text: text[: len(text) // 2] + b"\n  - [", "not readable YAML"),  # cut mid-line
    (lambda text: b"\n".join(text.splitlines()[:200]), "has no ["),  # cut at a line: sections missing
    (lambda text: b"- 1\n- 2\n", "holds a list, not a config"),
])
def test_a_damaged_config_snapshot_is_refused_by_name_by_each_reader(tmp_path, damage, why):
    from g2p import config
    from g2p.artifacts.parquet import CorruptArtifactError
    from g2p.pipeline import snapshot_config
    from g2p.record.settings import load_config
    from g2p.report.provenance import load_snapshot

    snap = snapshot_config(config.load(["preset=quick"]), tmp_path / "data" / "config.yaml")
    snap.write_bytes(damage(snap.read_bytes()))
    for read in (lambda: load_config(tmp_path / "data"), lambda: load_snapshot(tmp_path)):
        with pytest.raises(CorruptArtifactError, match=re.escape(str(snap)) + ".*" + re.escape(why) + ".*--forcerun"):
            read()


def test_a_lost_intermediate_file_is_made_again(run_dir, tmp_path):
    """A raw shard (and loss table) lost after its metrics were made, as when a job is killed after
    Snakemake removed its old outputs: `all` makes it again and what reads it, not "nothing to do"."""
    work = tmp_path / "work"
    shutil.copytree(run_dir["dir"], work, symlinks=True)
    for f in ("data/runs/refine_same_task/shard_000.parquet", "data/training/refine_same_task/shard_000.parquet",
              "data/maps/published/map_60s_seed1.safetensors"):
        (work / f).unlink()
    res = smk(work, "all", "-n")
    assert res.returncode == 0, res.stderr[-2000:]
    out = res.stdout + res.stderr
    table = out.split("Job stats:")[1].split("total")[0]
    jobs = {line.split()[0] for line in table.splitlines()[3:] if line.strip()}
    assert {"refine", "compute_metrics", "evaluate"} <= jobs and any(j.startswith("train_map") for j in jobs), table
    assert "experiment=refine_same_task" in out


def test_a_changed_experiment_replots_only_its_figures_and_says_why_in_short(run_dir):
    """A figure of several experiments reads only theirs (delay is in neither across_tasks nor
    learners); a job's reason names its changed params by section and digest, not the sections."""
    res = smk(run_dir["dir"], "all", "-n", overrides=QUICK + ["experiment.delay.closed_sweep.values=[0,5]"])
    assert res.returncode == 0, res.stderr[-2000:]
    out = res.stdout + res.stderr
    figures = set(re.findall(r"figure=(\w+)", out))
    assert "error_vs_delay" in figures and not figures & {"across_tasks", "learners", "error_vs_period"}, figures
    reasons = [line for line in out.splitlines() if "Params have changed" in line]
    assert reasons and max(map(len, reasons)) < 600, max(reasons, key=len)[:300]
    assert any("experiment delay, " in line and "(sha256 " in line for line in reasons), reasons


@pytest.mark.parametrize("change", ["pipeline.max_jobs=30000", "pipeline.malloc_mmap_threshold=0",
                                    "resources.evaluate.mem_mb=2500", "resources.refine.runtime=300"])
def test_an_execution_setting_reruns_only_the_snapshot_and_the_report(run_dir, change):
    """pipeline.max_jobs only guards the job count, malloc_mmap_threshold reaches the jobs through
    their environment (g2p.pipeline.EXECUTION_ONLY), and conf/resources is what jobs ask their
    executor for: no job's params hold them, so changing one (a bigger study, another allocator
    setting, more memory or time asked for) reruns the config snapshot and what reads it, nothing else."""
    res = smk(run_dir["dir"], "all", "-n", overrides=QUICK + [change])
    assert res.returncode == 0, res.stderr[-2000:]
    table = (res.stdout + res.stderr).split("Job stats:")[1].split("total")[0]
    jobs = {line.split()[0] for line in table.splitlines()[3:] if line.strip()}
    assert jobs == {"config_snapshot", "write_report", "report_front_page", "all"}, table


def test_a_learn_job_asks_for_resources_by_its_group_size(run_dir):
    """The babble and train_map rules' mem_mb and runtime grow with their group of learners (a
    cluster job of many learners is not killed for asking too little): 1 vs 2 learners per job."""
    for per_job, mem, minutes in ((1, 1200, 14), (2, 1400, 18)):
        res = smk(run_dir["dir"], "data/maps/published/map_60s_seed0.safetensors", "-n", "--forcerun", "babble_0",
                  overrides=QUICK + [f"pipeline.maps_per_job={per_job}"])
        assert res.returncode == 0, res.stderr[-2000:]
        train = (res.stdout + res.stderr).split("rule train_map_0:")[1].split("resources:")[1].splitlines()[0]
        assert f"mem_mb={mem}," in train and f"runtime={minutes}," in train, train


def test_every_job_asks_what_conf_resources_says(run_dir):
    """Each rule's request comes from conf/resources, one entry per rule and no entry unused
    (babble_<g> and train_map_<g> share theirs); an override reaches the scheduler's view."""
    used = set(re.findall(r'job_resources\("(\w+)"', "".join(p.read_text() for p in (REPO / "workflow/rules").glob("*.smk"))))
    conf = yaml.safe_load((REPO / "conf/resources/default.yaml").read_text())
    assert used == set(conf), (used ^ set(conf))
    res = smk(run_dir["dir"], "all", "-n", "--forceall",
              overrides=QUICK + ["resources.refine.mem_mb=1234", "resources.plot_figure.runtime=77"])
    assert res.returncode == 0, res.stderr[-2000:]
    out = res.stdout + res.stderr
    refine = out.split("rule refine:")[1].split("resources:")[1].splitlines()[0]
    figure = out.split("rule plot_figure:")[1].split("resources:")[1].splitlines()[0]
    assert "mem_mb=1234," in refine and "runtime=120," in refine, refine
    assert "runtime=77," in figure and "mem_mb=2000," in figure, figure


def test_an_evaluate_job_asks_for_memory_by_its_physics_steps(run_dir):
    """The evaluate rule's mem_mb is resources.evaluate's mem_mb + MB per million of the job's
    own physics steps (g2p.experiments.spec.evaluate_mem_mb), as the scheduler sees it."""
    from g2p.config import resolved
    from g2p.experiments import spec

    over = QUICK + ["resources.evaluate.mem_mb=777", "resources.evaluate.mem_mb_per_million_steps=123"]
    steps = spec.shard_steps(resolved(over), "cyclical", 0)
    res = smk(run_dir["dir"], g2p_paths.run_shard("cyclical", 0), "-n", "--forcerun", "evaluate", overrides=over)
    assert res.returncode == 0, res.stderr[-2000:]
    block = (res.stdout + res.stderr).split("rule evaluate:")[1].split("resources:")[1].splitlines()[0]
    assert steps > 0 and f"mem_mb={int(np.ceil(777 + 123 * steps / 1e6))}," in block, block


def _toy_project(tmp_path: Path) -> tuple[Path, dict]:
    """A project of one's own (README "Adding a task"): conf/ plus an experiment `toy` whose task
    `toy_sine` a module registers. Returns its conf dir and the environment that imports the module."""
    conf = tmp_path / "conf"
    shutil.copytree(REPO / "conf", conf)
    (tmp_path / "toy_tasks.py").write_text(
        "import numpy as np\n"
        "from g2p.tasks import register\n\n"
        "@register('toy_sine')\n"
        "def toy_sine(*, rng, dt, period, cycles, amplitude):\n"
        "    t = np.arange(int(round(period * cycles / dt))) * dt\n"
        "    return np.stack([amplitude * np.sin(2 * np.pi * t / period), -0.5 + 0 * t], axis=1)\n"
    )
    (conf / "experiment" / "toy.yaml").write_text(
        "number: 99\ntitle: Toy sine\nkind: evaluation\nplant: in_air\ntrials: 3\ntask: toy_sine\n"
        "task_params: {period: 2.0, cycles: 2, amplitude: 0.3}\ntrial_sweep: null\nclosed_sweep: null\nsample_trial: 0\n"
    )
    return conf, dict(os.environ, PYTHONPATH=f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")


def test_adding_a_task_module_reruns_only_its_experiment(run_dir, tmp_path):
    """After a finished run, a new experiment on a module's task (task_modules) schedules its own
    evaluate shards and what reads every experiment, never the babbling, the maps, the refinement
    studies or another experiment's runs: only jobs whose tasks come from a module carry the module."""
    conf, env = _toy_project(tmp_path)
    res = smk(run_dir["dir"], "all", "-n", overrides=QUICK + ["task_modules=[toy_tasks]"],
              extra_config=[f"conf_dir={conf}"], env=env)
    assert res.returncode == 0, res.stderr[-3000:]
    out = res.stdout + res.stderr
    table = out.split("Job stats:")[1].split("total")[0]
    jobs = {line.split()[0] for line in table.splitlines()[3:] if line.strip()}
    learning = ("babble", "train_map", "refine", "calibrate", "statistics", "record_babbling", "record_training")
    assert jobs and not [j for j in jobs if j.startswith(learning)], table
    evaluated = set(re.findall(r"experiment=(\w+)", out.split("Job stats:")[0]))
    assert "evaluate" in jobs and evaluated <= {"toy"}, evaluated


def test_new_task_is_scheduled(tmp_path):
    conf, env = _toy_project(tmp_path)
    res = smk(tmp_path / "work", "data/metrics/toy.parquet", "-n", overrides=QUICK + ["task_modules=[toy_tasks]"],
              extra_config=[f"conf_dir={conf}"], env=env)
    assert res.returncode == 0, res.stderr[-3000:]
    out = res.stdout + res.stderr
    assert "experiment=toy" in out and "compute_metrics" in out
    # without the registered function the same config fails at load, naming the task
    res = smk(tmp_path / "work", "data/metrics/toy.parquet", "-n", extra_config=[f"conf_dir={conf}"], env=env)
    assert res.returncode != 0 and "toy_sine" in res.stdout + res.stderr


FRAGMENTING = """
import numpy as np
big = np.ones(4_000_000); del big  # a freed 32 MB block: glibc's default threshold rises to it
pools, keep = [np.ones(250_000) for _ in range(30)], []
for r in range(30):  # pools re-allocated bigger each round, as a refine job's, with small blocks kept in between
    for i in range(30):
        pools[i] = np.concatenate([pools[i], np.ones(12_500)])
        keep.append(np.ones(2_000))
hwm = next(int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmHWM"))
print(hwm // 1024, sum(p.nbytes for p in pools) >> 20)
"""


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="the threshold is glibc's (other C libraries ignore it)")
def test_the_mmap_threshold_keeps_growing_pools_from_fragmenting_the_heap(run_dir):
    """pipeline.malloc_mmap_threshold (1 MiB by default) reaches every job through its environment
    and bounds what re-allocated pools cost: the same allocations peak ~50 MiB lower with it than
    with the C library's default."""
    starts = [line for f in (run_dir["dir"] / "logs").glob("*/*.log") for line in f.read_text().splitlines()
              if re.match(r"^\[[a-z_0-9]+\] start ", line)]
    assert len(starts) > 50 and all(line.endswith(f"({MALLOC_MMAP_THRESHOLD_ENV}=1048576)") for line in starts), starts[:3]
    peak = {}
    for nbytes in (0, 1 << 20):
        env = {k: v for k, v in os.environ.items() if k != MALLOC_MMAP_THRESHOLD_ENV}
        env.update(malloc_environment({"pipeline": {"malloc_mmap_threshold": nbytes}}))
        out = subprocess.run([sys.executable, "-c", FRAGMENTING], capture_output=True, text=True, check=True, env=env)
        peak[nbytes], live = map(int, out.stdout.split())
    assert live == 143
    assert peak[1 << 20] < peak[0] - 30, peak


TRAIN_ONE = """
import hashlib, json, numpy as np, torch
from g2p import config
from g2p.inverse_map import init_maps
from g2p.pipeline import numerics_in_use
from g2p.training import train
torch.set_num_threads(1)
cfg = config.load([])
rng = np.random.default_rng(0)
x, y = rng.normal(size=(3000, 6)), rng.uniform(size=(3000, 3))
res = train(init_maps(2, [np.random.default_rng(k) for k in range(2)], 15, "float32"), [(x, y)] * 2,
            [np.random.default_rng(9 + k) for k in range(2)], dict(cfg["map"], max_epochs=3))
w = np.concatenate([res.maps.W1.ravel(), res.maps.W2.ravel(), res.maps.b1.ravel(), res.maps.b2.ravel()])
q = np.exp(np.linspace(-5, 5, 10001)) + np.sin(np.linspace(0, 40, 10001))
line, warning = numerics_in_use(cfg)
print(json.dumps({"maps": hashlib.sha256(w.tobytes()).hexdigest(), "numpy": hashlib.sha256(q.tobytes()).hexdigest(),
                  "line": line, "warning": warning}))
"""


def _train_one(extra: dict) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("ATEN_CPU_CAPABILITY", "MKL_CBWR", "NPY_DISABLE_CPU_FEATURES",
                                                             "MKL_ENABLE_INSTRUCTIONS", "OPENBLAS_CORETYPE")}
    env.update(extra)
    out = subprocess.run([sys.executable, "-c", TRAIN_ONE], capture_output=True, text=True, check=True, env=env)
    return json.loads(out.stdout.splitlines()[-1])


@pytest.mark.skipif(platform.machine().lower() not in ("x86_64", "amd64"), reason="numerics.isa pins x86-64 kernels only")
def test_pinned_numerics_give_an_avx2_machines_bits(run_dir, quick_cfg):
    """numerics.isa x86-64-v3 reaches every job through its environment, and a job then computes
    what a CPU without AVX-512 computes: here emulated by also restricting MKL to AVX2 instructions,
    as MKL's dispatch on such a CPU would."""
    pinned = numerics_environment(quick_cfg)
    assert (pinned["ATEN_CPU_CAPABILITY"], pinned["MKL_CBWR"], pinned["OPENBLAS_CORETYPE"]) == ("avx2", "AVX2", "Haswell")
    assert numerics_environment({"numerics": {"isa": "native"}}) == {}
    with pytest.raises(ValueError, match=r"numerics.isa: 'avx9'; allowed: \['x86-64-v3', 'native'\]"):
        numerics_environment({"numerics": {"isa": "avx9"}})
    assert NUMERICS_ISAS == ("x86-64-v3", "native")
    here = _train_one(pinned)
    assert "torch kernels AVX2" in here["line"] and "AVX512" not in here["line"] and here["warning"] is None, here
    avx2_cpu = _train_one({**pinned, "MKL_ENABLE_INSTRUCTIONS": "AVX2"})
    assert (avx2_cpu["maps"], avx2_cpu["numpy"]) == (here["maps"], here["numpy"])
    # unpinned, the process is told so (on an AVX-512 CPU it also computes other bits)
    assert _train_one({})["warning"] is not None
    # every job of the quick run logged the pinned kernels, and those that trained ran torch's AVX2 ones
    lines = [line for f in (run_dir["dir"] / "logs").glob("*/*.log") for line in f.read_text().splitlines()
             if "numerics" in line]
    assert lines and not [ln for ln in lines if "WARNING" in ln], lines[:3]
    assert any("torch kernels AVX2" in ln for ln in lines)
    assert all("numerics.isa x86-64-v3" in ln for ln in lines)
    # and the report's provenance says so
    report = (run_dir["dir"] / "reports" / "report.md").read_text()
    line = next(ln for ln in report.splitlines() if ln.startswith("- Vector kernels"))
    assert line.startswith("- Vector kernels (`numerics.isa`): x86-64-v3; ") and "(torch: AVX2)" in line, line
    assert line.endswith("none warned."), line


@pytest.mark.parametrize("torch_first", [False, True])
def test_a_job_sets_torch_threads_without_importing_torch(torch_first):
    # A job that never trains must not pay torch's import (seconds per job); one that does gets
    # the configured intra-op threads whether torch was imported before the job or after.
    code = f"""
import sys, types
{"import torch" if torch_first else ""}
from g2p.pipeline import job
smk = types.SimpleNamespace(log=[], params=types.SimpleNamespace(cfg='{{"pipeline": {{"torch_threads": 1}}}}'), rule="x")
with job(smk) as cfg:
    loaded = "torch" in sys.modules
import torch
print(loaded, torch.get_num_threads())
"""
    env = {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    # torch's own default is one thread per core (2 here): 1 is the config's
    assert out.stdout.split() == [str(torch_first), "1"]
