"""Runs two experiments share are simulated once: the later experiment copies the earlier one's
frames, and its logs and metrics read exactly as if it had simulated them itself."""

from __future__ import annotations

import copy
import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from g2p.analysis.tables import metrics_from_files
from g2p.artifacts import schema as S
from g2p.artifacts.parquet import CorruptArtifactError, read_table
from g2p.experiments import evaluate, spec
from g2p.experiments.evaluate import run_evaluate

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


def test_copied_runs_read_as_the_experiments_own(cfg, map_files, tmp_path, in_tmp_dir, monkeypatch):
    learners, trials = [0, 1], [0, 1]
    # The source in two shards (one per learner), as the pipeline shards it.
    cyc = [run_evaluate(cfg, "cyclical", [m], trials, map_files[m:m + 1], tmp_path / f"cyclical{m}.parquet")
           for m in learners]
    reads = []

    def counted(path, *args, **kwargs):
        reads.append(str(path))
        return read_table(path, *args, **kwargs)

    monkeypatch.setattr(evaluate, "read_table", counted)
    shared = run_evaluate(cfg, "delay", learners, trials, map_files, tmp_path / "delay.parquet",
                          sources={"cyclical": cyc})
    # Two of delay's conditions come from cyclical; each source shard is decoded once for both.
    assert len(spec.borrowed_conditions(cfg, "delay")) == 2
    assert sorted(reads) == sorted(str(c) for c in cyc)
    # The same experiment with every run simulated by itself: cyclical numbered after it.
    alone = copy.deepcopy(cfg)
    alone["experiment"]["cyclical"]["number"] = 99
    full = run_evaluate(alone, "delay", learners, trials, map_files, tmp_path / "delay_full.parquet")
    # Frame for frame in the same order and row groups: the shard reads as if it had simulated every run.
    assert_tables_equal(read_table(shared), read_table(full))
    layout = lambda p: [pq.ParquetFile(p).metadata.row_group(g).num_rows for g in range(pq.ParquetFile(p).metadata.num_row_groups)]  # noqa: E731
    assert layout(shared) == layout(full)
    # Its metrics too (row for row, as the experiment's own keys).
    a = metrics_from_files([shared], cfg, "delay").sort_by([(k, "ascending") for k in KEYS[:-1]])
    b = metrics_from_files([full], alone, "delay").sort_by([(k, "ascending") for k in KEYS[:-1]])
    assert_tables_equal(a, b)
    assert set(a[S.EXPERIMENT].to_pylist()) == {"delay"}
    assert sorted(set(a[S.CONDITION].to_pylist())) == ["", "delay=0", "delay=10", "delay=20"]
    # Only the runs it computes count as its physics: 2 of its 4 runs per trial and learner.
    n = spec.reference(cfg, "delay", 0)[0].shape[0] + spec.reference(cfg, "delay", 1)[0].shape[0]
    meta = pq.read_metadata(shared).metadata
    assert int(meta[b"g2p.physics_steps"]) == len(learners) * 2 * n
    assert int(pq.read_metadata(full).metadata[b"g2p.physics_steps"]) == len(learners) * 4 * n
    assert json.loads(meta[b"g2p.copied_from"]) == {"cyclical": [str(c) for c in cyc]}
    # A shard of another experiment in the source's place (e.g. copied over it) is refused, not relabelled.
    with pytest.raises(CorruptArtifactError, match=r"delay.parquet: it holds runs of experiments \['delay'\], where "
                                                   r"experiment cyclical's runs were due"):
        run_evaluate(cfg, "delay", learners, trials, map_files, tmp_path / "delay2.parquet",
                     sources={"cyclical": [shared, cyc[1]]})


def test_a_missing_source_is_an_error_naming_it(cfg, map_files, tmp_path, in_tmp_dir):
    with pytest.raises(ValueError, match=r"experiment delay: its closed loop runs \(delay=0\) are experiment "
                                         r"cyclical's; give cyclical's raw shards"):
        run_evaluate(cfg, "delay", [0, 1], [0, 1], map_files, tmp_path / "d.parquet")
    # A source shard that lacks some of the runs (here: only learner 0's) is refused, nothing written.
    cyc = run_evaluate(cfg, "cyclical", [0], [0, 1], map_files[:1], tmp_path / "c0.parquet")
    with pytest.raises(ValueError, match=r"experiment delay: 8 runs are copied .* 4 are not there"):
        run_evaluate(cfg, "delay", [0, 1], [0, 1], map_files, tmp_path / "d.parquet", sources={"cyclical": [cyc]})
    assert not (tmp_path / "d.parquet").exists()
