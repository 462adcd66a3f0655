"""Refinement studies: the data-accumulation rule and the wiring of maps to their own loop."""

from __future__ import annotations

import copy

import numpy as np
import pyarrow.parquet as pq
import pytest
import torch

import g2p.config
from g2p import training
from g2p.analysis.tables import metrics_from_files
from g2p.babbling import babbling_activations, play_open_loop
from g2p.experiments import refine as R
from g2p.experiments.evaluate import to_trials
from g2p.experiments.spec import CLOSED, OPEN, RunSpec, reference
from g2p.inverse_map import init_maps
from g2p.kinematics import kinematics
from g2p.metrics import run_error
from g2p.plant import Leg
from g2p.simulate import Trial, simulate
from g2p.streams import cfg_rng
from g2p.training import train


def test_refinement_data_drops_the_first_fifth_and_pairs_actual_kinematics():
    dt = 0.005
    t = np.arange(1000) * dt
    q = np.stack([np.sin(t), np.cos(2 * t) - 1], axis=1)
    a = np.linspace(0, 1, 3000).reshape(1000, 3)
    x, y = R.refinement_data(q, a, dt, 0.2)
    assert x.shape == (800, 6) and y.shape == (800, 3)
    np.testing.assert_array_equal(x, kinematics(q, dt)[200:])
    np.testing.assert_array_equal(y, a[200:])
    x0, _ = R.refinement_data(q, a, dt, 0.0)
    assert x0.shape[0] == 1000
    with pytest.raises(ValueError, match="drop_fraction"):
        R.refinement_data(q, a, dt, 1.0)
    with pytest.raises(ValueError, match="differ in length"):
        R.refinement_data(q, a[:10], dt, 0.2)


@pytest.fixture(scope="module")
def tiny():
    cfg = g2p.config.load(["preset=quick", "babbling.duration=20.0", "map.max_epochs=15",
                           "experiment.switched_maps.trials=2", "experiment.switched_maps.refinements=3",
                           "task.cyclical.cycles=2"])
    return cfg


def test_a_learners_pool_is_read_in_place_and_its_shared_babbling_block_never_written():
    """Both maps of a learner start from one babbling block; each refit's samples are appended and
    merged into the map's own block, whose columns the trainer reads without a copy, in order."""
    rng = np.random.default_rng(5)
    lr = R.Learner(0, 60.0, np.dtype(np.float32))
    x0, y0 = rng.normal(size=(300, 6)), rng.uniform(size=(300, 3))
    babble = R.samples_block(x0, y0, lr.dtype)
    before = babble.copy()
    for m in R.MAPS:
        lr.add(m, babble)
    x1, y1 = rng.normal(size=(40, 6)), rng.uniform(size=(40, 3))
    lr.add("ol_map", R.samples_block(x1, y1, lr.dtype))
    x, y = lr.dataset("ol_map")
    np.testing.assert_array_equal(x, np.vstack([x0, x1]).astype(np.float32))
    np.testing.assert_array_equal(y, np.vstack([y0, y1]).astype(np.float32))
    np.testing.assert_array_equal(babble, before)   # merging made the map its own block
    assert np.shares_memory(lr.dataset("cl_map")[0], babble)  # the other map still reads the shared block
    data = training._Data.of(init_maps(1, [np.random.default_rng(0)], 15, "float32"), [(x, y)], torch.float32)
    assert data.x[0].data_ptr() == lr.pool["ol_map"][0].ctypes.data  # the pool itself, not a copy
    with pytest.raises(TypeError, match="a pool block must be float32, got float64"):
        lr.add("ol_map", np.zeros((9, 3)))


def test_switched_maps_each_map_learns_only_from_its_own_loop(tiny, tmp_path):
    cfg = tiny
    name = "switched_maps"
    runs_path, loss_path = tmp_path / "runs.parquet", tmp_path / "loss.parquet"
    R.run_refinement(cfg, name, [0, 1], runs_path, loss_path)
    m = metrics_from_files([runs_path]).to_pandas()
    exp = cfg["experiment"][name]
    assert len(m) == 2 * exp["refinements"] * len(exp["rows"])
    assert set(zip(m.controller, m["map"])) == {tuple(r) for r in exp["rows"]}
    # Refinement 1: both maps are the same initial map, so each controller gives exactly one
    # error (a spurious difference here would make the paired tests "significant").
    r1 = m[m.refinement == 1]
    for c in (OPEN, CLOSED):
        assert (r1[r1.controller == c].groupby("trial").error.nunique() == 1).all()
    # Later, the two maps differ (each refit on its own loop's run).
    r3 = m[(m.refinement == 3) & (m.controller == OPEN)].pivot(index="trial", columns="map", values="error")
    assert (r3.ol_map != r3.cl_map).all()

    # Reproduce trial 1's ol_map and cl_map by hand, from the library pieces, and compare the
    # refinement-2 errors of all four rows with the logged ones.
    lr = R.Learner(1, float(exp["babbling_durations"][0]))
    number, dt = exp["number"], float(cfg["plant"]["timestep"])
    bab, mcfg = cfg["babbling"], cfg["map"]
    leg = Leg.load(bab["plant"], cfg["plant"])
    acts = babbling_activations(cfg_rng(cfg, "refine_babble", number, *lr.key()), int(round(lr.duration / dt)),
                                3, bab["switch_probability"], bab["initial_level"])
    q = play_open_loop(leg, acts[None])[0]
    x0, y0 = kinematics(q, dt)[bab["drop_samples"]:], acts[bab["drop_samples"]:]
    init = init_maps(1, [cfg_rng(cfg, "refine_init", number, *lr.key())], mcfg["hidden"], mcfg["dtype"])
    # Learner 1 is the second learner of the job: its shuffling generators are keyed by itself only.
    sh = {mname: cfg_rng(cfg, "refine_shuffle", number, *lr.key(j)) for j, mname in enumerate(R.MAPS)}
    base = train(init, [(x0, y0)], [sh["ol_map"]], mcfg).maps
    ref, params = reference(cfg, name, 1)
    ctrl = cfg["controller"]
    refit = {}
    for mname, loop in R.TRAINS_ON.items():
        spec = RunSpec(name, 1, loop, lr.condition, lr.duration, exp["plant"], np.asarray(ctrl["P"], float),
                       np.asarray(ctrl["I"], float), 0, ref, params)
        res = simulate(to_trials(cfg, [spec], [0]), base)
        xr, yr = R.refinement_data(res.actual[0], res.activations[0], dt, cfg["refinement"]["drop_fraction"])
        rng = copy.deepcopy(sh[mname])
        refit[mname] = train(base, [(np.vstack([x0, xr]), np.vstack([y0, yr]))], [rng], mcfg).maps
    legi = Leg.load(exp["plant"], cfg["plant"])
    for c, mname in exp["rows"]:
        tr = Trial(ref, legi, c, P=ctrl["P"], I=ctrl["I"], delay=ctrl["delay"] if c == CLOSED else 0)
        res = simulate([tr], refit[mname])
        logged = m[(m.trial == 1) & (m.refinement == 2) & (m.controller == c) & (m["map"] == mname)].error.iloc[0]
        assert run_error(res.desired[0], res.actual[0]) == pytest.approx(logged, rel=1e-5, abs=1e-6)
    loss = pq.read_table(loss_path).to_pandas()
    n_babble = x0.shape[0]
    kept = len(ref) - int(round(cfg["refinement"]["drop_fraction"] * len(ref)))
    for r in (0, 1, 2):
        got = loss[(loss.trial == 1) & (loss.refinement == r)].groupby("map").samples.first()
        assert (got == n_babble + r * kept).all()


def test_a_learner_refines_the_same_in_any_shard_also_without_warm_start(tiny, tmp_path):
    """Trial 1 refined alone gives the rows it gives as the second learner of a shard, also when
    every refit starts from new weights (refine_reinit is keyed by the learner and map, not by the
    map's place in the job: that place is another learner's in another shard)."""
    cfg = copy.deepcopy(tiny)
    cfg["refinement"]["warm_start"] = False
    name, keys = "switched_maps", ["refinement", "controller", "map"]
    got = {}
    for tag, trials in (("pair", [0, 1]), ("alone", [1])):
        R.run_refinement(cfg, name, trials, tmp_path / f"{tag}.parquet", tmp_path / f"{tag}_loss.parquet")
        m = metrics_from_files([tmp_path / f"{tag}.parquet"]).to_pandas()
        got[tag] = m[m.trial == 1].sort_values(keys).reset_index(drop=True)
    assert len(got["alone"]) == 3 * 4
    np.testing.assert_array_equal(got["pair"][keys].to_numpy(), got["alone"][keys].to_numpy())
    np.testing.assert_array_equal(got["pair"].error.to_numpy(), got["alone"].error.to_numpy())
    # and the fresh weights are not the warm-started ones: the refits did start over
    warm = tmp_path / "warm.parquet"
    R.run_refinement(tiny, name, [1], warm, tmp_path / "warm_loss.parquet")
    w = metrics_from_files([warm]).to_pandas().sort_values(keys).reset_index(drop=True)
    later = (w.refinement > 1).to_numpy()
    assert (w.error.to_numpy()[later] != got["alone"].error.to_numpy()[later]).all()
