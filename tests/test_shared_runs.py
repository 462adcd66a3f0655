"""Runs two experiments share are simulated and stored once: the later experiment's shard names
them in the earlier one's, and its logs and metrics read exactly as if it had simulated them itself."""

from __future__ import annotations

import copy
import json
import os
import re
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

from g2p.analysis.tables import metrics_from_files, write_metrics
from g2p.artifacts import schema as S
from g2p.artifacts.parquet import CorruptArtifactError, read_meta, read_table, write_table
from g2p.artifacts.runs import SHARED_KEY, read_runs
from g2p.experiments import evaluate, spec
from g2p.experiments.evaluate import run_evaluate
from g2p.record.logs import load_tracks

KEYS = [S.TRIAL, S.LEARNER, S.CONTROLLER, S.CONDITION, S.FRAME_INDEX]


@pytest.fixture
def map_files(learner_maps):
    return learner_maps


def sorted_table(path) -> pa.Table:
    return pq.read_table(path).sort_by([(k, "ascending") for k in KEYS])


def assert_tables_equal(a: pa.Table, b: pa.Table) -> None:
    assert a.num_rows == b.num_rows and a.schema.names == b.schema.names
    for c in a.schema.names:
        x, y = a[c].to_numpy(zero_copy_only=False), b[c].to_numpy(zero_copy_only=False)
        if x.dtype.kind == "f":
            np.testing.assert_array_equal(x, y, err_msg=c)  # NaN == NaN here
        else:
            assert (x == y).all(), c


def test_which_runs_are_shared(quick_cfg):
    assert spec.borrowed_conditions(quick_cfg, "delay") == {("open", ""): ("cyclical", ""),
                                                            ("closed", "delay=0"): ("cyclical", "")}
    assert spec.borrowed_conditions(quick_cfg, "pi_sensitivity") == {("open", ""): ("cyclical", ""),
                                                                     ("closed", "gain_exponent=0"): ("cyclical", "")}
    # Another plant, inertia or task stream is another computation; so is a source with fewer trials.
    for name in ("cyclical", "cyclical_exact_inertia", "gantry", "point_to_point", "cycle_period", "posture"):
        assert spec.borrowed_conditions(quick_cfg, name) == {}, name
    few = copy.deepcopy(quick_cfg)
    few["experiment"]["cyclical"]["trials"] = 1
    assert spec.borrowed_conditions(few, "delay") == {}
    # The lowest-numbered experiment computes a shared run; the others copy it, never a copy.
    swapped = copy.deepcopy(quick_cfg)
    swapped["experiment"]["cyclical"]["number"] = 99
    assert spec.borrowed_conditions(swapped, "delay") == {}
    assert spec.borrowed_conditions(swapped, "pi_sensitivity") == {("open", ""): ("delay", ""),
                                                                   ("closed", "gain_exponent=0"): ("delay", "delay=0")}
    assert spec.borrowed_conditions(swapped, "cyclical") == {}  # delay has 2 of its 3 trials: not a source


def test_shared_runs_are_stored_once_and_read_as_the_experiments_own(cfg, map_files, tmp_path, in_tmp_dir,
                                                                      monkeypatch):
    learners, trials = [0, 1], [0, 1]
    # The source in two shards (one per learner), as the pipeline shards it.
    (tmp_path / "runs" / "cyclical").mkdir(parents=True)
    cyc = [run_evaluate(cfg, "cyclical", [m], trials, map_files[m:m + 1], tmp_path / "runs" / "cyclical" / f"shard_{m}.parquet")
           for m in learners]
    reads = []

    def counted(path, *args, **kwargs):
        reads.append((str(path), kwargs.get("columns")))
        return read_table(path, *args, **kwargs)

    monkeypatch.setattr(evaluate, "read_table", counted)
    shared = run_evaluate(cfg, "delay", learners, trials, map_files, tmp_path / "runs" / "delay" / "shard_0.parquet",
                          sources={"cyclical": cyc})
    # Two of delay's conditions come from cyclical; each source shard is read once, its key columns only.
    assert len(spec.borrowed_conditions(cfg, "delay")) == 2
    assert sorted(p for p, _ in reads) == sorted(str(c) for c in cyc)
    assert all(S.Q[0] not in cols for _, cols in reads)
    # The same experiment with every run simulated by itself: cyclical numbered after it.
    alone = copy.deepcopy(cfg)
    alone["experiment"]["cyclical"]["number"] = 99
    full = run_evaluate(alone, "delay", learners, trials, map_files, tmp_path / "delay_full.parquet")
    # The shard stores only its own runs: 2 of its 4 runs per trial and learner ...
    own = read_table(shared)
    assert sorted(set(own[S.CONDITION].to_pylist())) == ["delay=10", "delay=20"]
    assert own.num_rows == read_table(full).num_rows // 2
    # ... and reads frame for frame, in the same order, as if it had simulated and stored every run.
    assert_tables_equal(read_runs(shared), read_table(full))
    for filters in ([(S.TRIAL, "=", 1)], [(S.CONDITION, "in", ["", "delay=20"]), (S.LEARNER, "=", 0)],
                    [(S.CONDITION_VALUE, "=", 0.0)], [(S.TRIAL, "=", 7)]):
        assert_tables_equal(read_runs(shared, filters=filters), read_table(full, filters=filters))
    cols = [S.TRIAL, S.CONDITION, S.Q[1]]
    assert_tables_equal(read_runs(shared, columns=cols), read_table(full, columns=cols))
    # A filter on columns not read, or on a frame's values (the kept frames of two runs may then
    # rise across them: the runs still come apart, each in its place).
    mid = float(np.median(read_table(full, columns=[S.Q[0]])[S.Q[0]].to_numpy()))
    for filters in ([(S.MAP, "=", "main"), (S.REFINEMENT, "=", 0)], [(S.Q[0], ">", mid)],
                    [[(S.TRIAL, "=", 0)], [(S.QD_CMD_OUTSIDE, "=", True)]]):
        assert_tables_equal(read_runs(shared, columns=cols, filters=filters), read_table(full, columns=cols, filters=filters))
    # A source shard given twice is refused: its runs would be read twice.
    with pytest.raises(ValueError, match=r"are in two of the shards given for experiment cyclical.*give each shard once"):
        run_evaluate(cfg, "delay", learners, trials, map_files, tmp_path / "delay3.parquet",
                     sources={"cyclical": [cyc[0], *cyc]})
    # Its metrics too, row for row in the same order, as the experiment's own keys.
    a = metrics_from_files([shared], cfg, "delay")
    b = metrics_from_files([full], alone, "delay")
    assert_tables_equal(a, b)
    assert set(a[S.EXPERIMENT].to_pylist()) == {"delay"}
    assert sorted(set(a[S.CONDITION].to_pylist())) == ["", "delay=0", "delay=10", "delay=20"]
    # The metrics file names the shards its runs came from: its own, and those it shares runs of.
    meta = read_meta(write_metrics([shared], tmp_path / "delay_metrics.parquet", cfg, "delay"))
    assert json.loads(meta["g2p.sources"]) == [str(shared)]
    assert json.loads(meta["g2p.shared_sources"]) == [Path(os.path.normpath(c)).as_posix() for c in cyc]
    assert json.loads(read_meta(write_metrics(cyc, tmp_path / "cyc_metrics.parquet", cfg, "cyclical"))["g2p.shared_sources"]) == []
    # A recording of a trial holds the same legs in the same order (open loop first).
    sel = [[(t.label, [r.n_frames for r in t.runs]) for t in load_tracks([p], "delay", 1, learner=1).tracks]
           for p in (shared, full)]
    assert sel[0] == sel[1] and sel[0][0][0] == "open"
    # Only the runs it computes count as its physics.
    n = spec.reference(cfg, "delay", 0)[0].shape[0] + spec.reference(cfg, "delay", 1)[0].shape[0]
    meta = pq.read_metadata(shared).metadata
    assert int(meta[b"g2p.physics_steps"]) == len(learners) * 2 * n
    assert int(pq.read_metadata(full).metadata[b"g2p.physics_steps"]) == len(learners) * 4 * n
    # The footer names the sources relative to the shard (the data directory may move) ...
    body = json.loads(meta[SHARED_KEY.encode()])
    assert [s["file"] for s in body["sources"]] == ["../cyclical/shard_0.parquet", "../cyclical/shard_1.parquet"]
    assert [s["runs"] for s in body["sources"]] == [[[0, 0], [1, 0]], [[0, 1], [1, 1]]]
    moved = tmp_path / "elsewhere"
    (tmp_path / "runs").rename(moved)
    assert_tables_equal(read_runs(moved / "delay" / "shard_0.parquet"), read_table(full))
    # ... and a source rewritten since (here: with other frames) or gone is refused, never relabelled.
    src = moved / "cyclical" / "shard_1.parquet"
    t = read_table(src)
    t = t.set_column(t.schema.get_field_index(S.Q[0]), S.RAW_SCHEMA.field(S.Q[0]),
                     pc.add(t[S.Q[0]], pa.scalar(1e-3, pa.float32())))
    write_table(t, src, read_meta(src))
    for reader in (read_runs, lambda p: metrics_from_files([p], cfg, "delay")):
        with pytest.raises(CorruptArtifactError, match=r"shard_0.parquet: the runs it shares with .*shard_1.parquet "
                                                       r"\(experiment cyclical\) were read from another version"):
            reader(moved / "delay" / "shard_0.parquet")
    src.write_bytes(b"PAR1")  # truncated to nothing
    # named by its own path, not through the sharing shard's directory (".../delay/../cyclical/...")
    with pytest.raises(CorruptArtifactError, match=rf"^{re.escape(str(src))}: its footer cannot be read .*shard_0.parquet "
                                                   r"shares runs stored in it"):
        read_runs(moved / "delay" / "shard_0.parquet")
    src.unlink()
    with pytest.raises(CorruptArtifactError, match=r"shard_1.parquet \(experiment cyclical\) cannot be read: that "
                                                   r"file does not exist"):
        read_runs(moved / "delay" / "shard_0.parquet")
    # A shard of another experiment in the source's place (e.g. copied over it) is refused, not relabelled.
    with pytest.raises(CorruptArtifactError, match=r"delay_full.parquet: it holds runs of experiments \['delay'\], "
                                                   r"where experiment cyclical's runs were due"):
        run_evaluate(cfg, "delay", learners, trials, map_files, tmp_path / "delay2.parquet",
                     sources={"cyclical": [full, cyc[1]]})


def test_a_missing_source_is_an_error_naming_it(cfg, map_files, tmp_path, in_tmp_dir):
    with pytest.raises(ValueError, match=r"experiment delay: its closed loop runs \(delay=0\) are experiment "
                                         r"cyclical's; give cyclical's raw shards"):
        run_evaluate(cfg, "delay", [0, 1], [0, 1], map_files, tmp_path / "d.parquet")
    # A source shard that lacks some of the runs (here: only learner 0's) is refused, nothing written.
    cyc = run_evaluate(cfg, "cyclical", [0], [0, 1], map_files[:1], tmp_path / "c0.parquet")
    with pytest.raises(ValueError, match=r"experiment delay: 8 runs are shared .* 4 are not there"):
        run_evaluate(cfg, "delay", [0, 1], [0, 1], map_files, tmp_path / "d.parquet", sources={"cyclical": [cyc]})
    assert not (tmp_path / "d.parquet").exists()
