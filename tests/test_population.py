"""A population of learners: every evaluation task under each of M independently babbled maps."""

from __future__ import annotations

import numpy as np
import pyarrow.compute as pc
import pytest

from g2p.analysis.tables import metrics_from_files
from g2p.artifacts import schema as S
from g2p.artifacts.parquet import CorruptArtifactError, read_table
from g2p.experiments import spec
from g2p.experiments.evaluate import run_evaluate
from g2p.inverse_map import MapBank


def test_a_learner_runs_the_same_whatever_else_runs(cfg, learner_maps, tmp_path, in_tmp_dir):
    """M = 1 gives exactly the first learner's rows of an M = 2 run (bit for bit), and the two
    learners run the same tasks."""
    paths = learner_maps
    one = run_evaluate(cfg, "cyclical", [0], [0, 1], paths[:1], tmp_path / "one.parquet")
    two = run_evaluate(cfg, "cyclical", [0, 1], [0, 1], paths, tmp_path / "two.parquet")
    a, b = read_table(one), read_table(two)
    b0 = b.filter(pc.equal(b[S.LEARNER], 0))
    assert set(b[S.LEARNER].to_pylist()) == {0, 1} and set(a[S.LEARNER].to_pylist()) == {0}
    for c in S.RUN_KEYS + S.FRAME_KEYS + S.SIGNALS:
        np.testing.assert_array_equal(a[c].to_numpy(zero_copy_only=False), b0[c].to_numpy(zero_copy_only=False))
    m = metrics_from_files([two]).to_pandas()
    # Crossed design: each trial's desired trajectory is the same under both learners...
    b1 = b.filter(pc.equal(b[S.LEARNER], 1))
    np.testing.assert_array_equal(b0[S.Q_DES[0]].to_numpy(), b1[S.Q_DES[0]].to_numpy())
    # ...and the learners' maps differ, so their errors do.
    ol = m[m.controller == "open"].pivot(index="trial", columns="learner", values="error")
    assert (ol[0] != ol[1]).all()


def test_a_map_of_another_learner_is_refused(cfg, learner_maps, tmp_path, in_tmp_dir):
    """Learner 0's and 1's map files swapped: the run would be labelled learner 0 with learner 1's map."""
    paths = learner_maps
    with pytest.raises(CorruptArtifactError, match=r"map1.safetensors: it holds the map of seed_key 1, seed 2019, "
                                                   r"link_inertia published, babbling_duration 60.0, where learner 0 "
                                                   r"needs seed_key 0 \(a map of another learner"):
        run_evaluate(cfg, "cyclical", [0, 1], [0], paths[::-1], tmp_path / "x.parquet")
    assert not (tmp_path / "x.parquet").exists()


@pytest.mark.parametrize("key, value, needed", [("link_inertia", "exact", "link_inertia published"),
                                                ("babbling_duration", 30.0, "babbling_duration 60.0"),
                                                ("seed", 7, "seed 2019"), ("link_inertia", None, "link_inertia published")])
def test_a_map_of_another_plant_or_babbling_is_refused(cfg, learner_maps, tmp_path, in_tmp_dir, key, value, needed):
    """A map learnt from the babbling of the other link inertia (data/maps/exact/ copied over
    data/maps/published/), of another duration or study, or one that records none of it, is refused
    by the evaluate job before any run, naming what it holds and what was needed."""
    bank = MapBank.load(learner_maps[0])
    bank.meta = {**bank.meta, key: value}
    path = bank.save(tmp_path / "other.safetensors")
    with pytest.raises(CorruptArtifactError, match=rf"other.safetensors: it holds the map of .*{key} {value}.*, where "
                                                   rf"learner 0 needs {needed} \(a map of another learner, study or plant\)"):
        run_evaluate(cfg, "cyclical", [0], [0], [str(path)], tmp_path / "x.parquet")
    assert not (tmp_path / "x.parquet").exists()


def test_train_map_refuses_another_learners_babbling_and_records_what_it_learnt_from(cfg, tmp_path, in_tmp_dir):
    from g2p.experiments.maps import run_babble, run_train_maps

    cfg["map"]["max_epochs"] = 2
    b = run_babble(cfg, 10.0, 3, "exact", tmp_path / "b3.parquet")
    with pytest.raises(CorruptArtifactError, match=r"b3.parquet: it holds the babbling of seed key 3, study seed 2019, "
                                                   r"where this map needs seed key 4"):
        run_train_maps(cfg, [b], [4], [tmp_path / "m.safetensors"])
    (m,) = run_train_maps(cfg, [b], [3], [tmp_path / "m.safetensors"])
    meta = MapBank.load(m).meta
    assert {k: meta[k] for k in ("seed_key", "seed", "link_inertia", "babbling_duration")} == {
        "seed_key": 3, "seed": 2019, "link_inertia": "exact", "babbling_duration": 10.0}


def test_shards_cover_learners_by_trials_once(cfg):
    cfg["main_map"]["learners"] = 3
    cfg["pipeline"]["shard_learners"] = 2
    cfg["pipeline"]["shard_size"] = 2
    n = int(cfg["experiment"]["cyclical"]["trials"])
    cells = [(m, t) for sh in spec.shards(cfg, "cyclical") for m in sh.learners for t in sh.trials]
    assert sorted(cells) == [(m, t) for m in range(3) for t in range(n)]
    for m in range(3):
        for t in range(n):
            i = spec.shard_of(cfg, "cyclical", t, m)
            sh = spec.shards(cfg, "cyclical")[i]
            assert m in sh.learners and t in sh.trials
    # A refinement experiment's trial is its own learner.
    for sh in spec.shards(cfg, "switched_maps"):
        assert sh.learners == sh.trials


def test_an_evaluate_job_asks_for_memory_by_the_steps_it_simulates(cfg):
    """mem_mb = base + MB per million steps x the job's own runs' steps (shared runs not counted),
    so a bigger max_shard_steps (bigger jobs) asks for more."""
    cfg["main_map"]["learners"] = 2
    cfg["resources"]["evaluate"] = {"mem_mb": 700, "mem_mb_per_million_steps": 300, "runtime": 60}
    for name in ("cyclical", "delay"):
        for i, sh in enumerate(spec.shards(cfg, name)):
            runs = spec.computed(cfg, name, spec.experiment_runs(cfg, name, sh.trials, sh.learners))
            steps = sum(r.length for r in runs)
            assert steps > 0 and spec.shard_steps(cfg, name, i) == steps
            assert spec.evaluate_mem_mb(cfg, name, i) == int(np.ceil(700 + 300 * steps / 1e6))
    cfg["pipeline"]["shard_size"] = 1  # one trial per job: each asks for less than the whole experiment
    small = spec.evaluate_mem_mb(cfg, "cyclical", 0)
    cfg["pipeline"]["shard_size"], cfg["pipeline"]["shard_learners"] = 1000, 2
    assert len(spec.shards(cfg, "cyclical")) == 1 and spec.evaluate_mem_mb(cfg, "cyclical", 0) > small


def test_main_maps_are_keyed_by_seed_key_and_inertia(cfg):
    cfg["main_map"]["seed_key"] = 7
    assert spec.main_map_path(cfg, 2, "exact").endswith("exact/map_60s_seed9.safetensors")
    assert spec.link_inertia(cfg, "cyclical") == "published"
    assert spec.link_inertia(cfg, "cyclical_exact_inertia") == "exact"
