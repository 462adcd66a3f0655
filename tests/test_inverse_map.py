"""The inverse map: scikit-learn MLPRegressor semantics, batching, warm starts, persistence."""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest
import torch

from g2p import training
from g2p.artifacts.parquet import CorruptArtifactError
from g2p.inverse_map import MapBank, init_maps
from g2p.kernel import KERNELS
from g2p.training import columns_dataset, train

H = 15


@pytest.fixture(params=KERNELS)
def kernel(request) -> str:
    """Each training kernel: the exactness tests hold for both (g2p.kernel)."""
    return request.param


def map_cfg(cfg: dict, **change) -> dict:
    """The real `map` group; exactness tests pick float64, which reproduces scikit-learn to rounding."""
    return dict(cfg["map"]) | change


def synthetic(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A learnable problem of the map's shape: 6 inputs, 3 targets in (0, 1) with noise."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 6))
    y = 0.8 / (1 + np.exp(-x @ rng.normal(size=(6, 3)))) + 0.1 + 0.01 * rng.normal(size=(n, 3))
    return x, y


def gens(*keys) -> list[np.random.Generator]:
    return [np.random.default_rng(k) for k in keys]


def forward(W1, b1, W2, b2, x):
    h = 1.0 / (1.0 + np.exp(-(x @ W1 + b1)))
    return h, h @ W2 + b2


def sklearn_batch(W1, b1, W2, b2, x, y, alpha):
    """Loss and gradients of one minibatch as scikit-learn's MLPRegressor computes them: the loss
    is mean squared error / 2 plus 0.5 alpha ||W||^2 / n, but the output delta is
    (prediction - target) without the 1 / n_outputs of that mean."""
    n = x.shape[0]
    h, p = forward(W1, b1, W2, b2, x)
    r = p - y
    loss = (r**2).mean() / 2 + 0.5 * alpha * ((W1**2).sum() + (W2**2).sum()) / n
    d1 = (r @ W2.T) * h * (1 - h)
    grads = ((x.T @ d1 + alpha * W1) / n, d1.sum(0) / n, (h.T @ r + alpha * W2) / n, r.sum(0) / n)
    return loss, grads


def test_init_is_glorot_uniform_per_map():
    bank = init_maps(3, gens(1, 2, 3), H)
    for k, seed in enumerate((1, 2, 3)):
        rng = np.random.default_rng(seed)
        b_in, b_out = np.sqrt(2 / (6 + H)), np.sqrt(2 / (H + 3))  # factor 2: logistic units
        np.testing.assert_array_equal(bank.W1[k], rng.uniform(-b_in, b_in, (6, H)))
        np.testing.assert_array_equal(bank.b1[k], rng.uniform(-b_in, b_in, H))
        np.testing.assert_array_equal(bank.W2[k], rng.uniform(-b_out, b_out, (H, 3)))
        np.testing.assert_array_equal(bank.b2[k], rng.uniform(-b_out, b_out, 3))
    assert bank.k == 3 and bank.hidden == H and not bank.trained.any()
    assert np.all(np.isinf(bank.best_loss)) and not bank.no_improvement.any() and not bank.n_iter.any()
    np.testing.assert_array_equal(bank.x_mean, 0.0)
    np.testing.assert_array_equal(bank.x_scale, 1.0)
    with pytest.raises(ValueError, match="need one generator per map: 3 maps, 2 generators"):
        init_maps(3, gens(1, 2), H)


def test_one_adam_step_by_hand(cfg, kernel):
    mc = map_cfg(cfg, kernel=kernel, dtype="float64", max_epochs=1)
    x, y = synthetic(120, 0)  # fewer than batch_size: one minibatch of all samples
    start = init_maps(1, gens(4), H)
    res = train(start, [(x, y)], gens(5), mc)
    params = [a[0] for a in (start.W1, start.b1, start.W2, start.b2)]
    loss, grads = sklearn_batch(*params, x, y, mc["alpha"])
    lr, b1, b2, eps = mc["learning_rate"], mc["beta1"], mc["beta2"], mc["epsilon"]
    lr_t = lr * np.sqrt(1 - b2) / (1 - b1)  # Adam's bias correction at t = 1
    expected = [p - lr_t * ((1 - b1) * g) / (np.sqrt((1 - b2) * g * g) + eps) for p, g in zip(params, grads)]
    got = (res.maps.W1[0], res.maps.b1[0], res.maps.W2[0], res.maps.b2[0])
    for e, g in zip(expected, got):
        np.testing.assert_allclose(g, e, rtol=0, atol=1e-13)
    assert res.loss_curves[0] == pytest.approx([loss], rel=1e-12)
    assert res.epochs[0] == 1 and res.maps.n_iter[0] == 1 and res.maps.best_loss[0] == pytest.approx(loss, rel=1e-12)
    # The input bank is left as it was.
    np.testing.assert_array_equal(start.W1, init_maps(1, gens(4), H).W1)
    assert start.n_iter[0] == 0


def test_epoch_loss_and_early_stop_with_frozen_weights(cfg, kernel):
    """With learning rate 0 nothing moves, so each epoch's loss is the same number we can write
    down: scikit-learn adds the L2 term once per minibatch, so over n samples in nb batches
    it is sum(r^2) / (6 n) + 0.5 alpha ||W||^2 nb / n. A flat curve then stops after
    n_iter_no_change + 1 epochs without improvement, i.e. n_iter_no_change + 2 epochs."""
    mc = map_cfg(cfg, kernel=kernel, dtype="float64", learning_rate=0.0, max_epochs=50)
    x, y = synthetic(450, 1)  # batches of 200, 200, 50
    start = init_maps(1, gens(2), H)
    res = train(start, [(x, y)], gens(3), mc)
    for a in ("W1", "b1", "W2", "b2"):
        np.testing.assert_array_equal(getattr(res.maps, a), getattr(start, a))
    W1, b1, W2, b2 = (a[0] for a in (start.W1, start.b1, start.W2, start.b2))
    _, p = forward(W1, b1, W2, b2, x)
    expected = ((p - y) ** 2).sum() / (6 * 450) + 0.5 * mc["alpha"] * ((W1**2).sum() + (W2**2).sum()) * 3 / 450
    np.testing.assert_allclose(res.loss_curves[0], expected, rtol=1e-12)
    assert res.epochs[0] == mc["n_iter_no_change"] + 2
    assert res.maps.no_improvement[0] == mc["n_iter_no_change"] + 1


@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_batched_training_equals_one_map_at_a_time(cfg, dtype, kernel):
    """Three maps with their own data sizes (one below the batch size), seeds and stopping
    epochs, trained together, equal three separate fits with the same generators bit for bit,
    and so does any subset of them trained together: a map never depends on its batch."""
    mc = map_cfg(cfg, kernel=kernel, dtype=dtype, max_epochs=40, tol=2e-3, n_iter_no_change=3)
    data = [synthetic(150, 10), synthetic(650, 11), synthetic(1000, 12)]
    together = train(init_maps(3, gens(20, 21, 22), H), data, gens(30, 31, 32), mc)
    assert len(set(together.epochs.tolist())) > 1, "the maps should stop at different epochs"
    pair = train(init_maps(3, gens(20, 21, 22), H).select([2, 0]), [data[2], data[0]], gens(32, 30), mc)
    for k in range(3):
        alone = train(init_maps(1, gens(20 + k), H), [data[k]], gens(30 + k), mc)
        assert alone.epochs[0] == together.epochs[k]
        for a in ("W1", "b1", "W2", "b2", "n_iter", "no_improvement", "best_loss"):
            np.testing.assert_array_equal(getattr(together.maps, a)[k], getattr(alone.maps, a)[0], err_msg=a)
        np.testing.assert_array_equal(together.loss_curves[k], alone.loss_curves[0])
    for a in ("W1", "b1", "W2", "b2"):
        np.testing.assert_array_equal(getattr(pair.maps, a), getattr(together.maps, a)[[2, 0]], err_msg=a)


@pytest.mark.parametrize("dtype, atol", [("float64", 1e-12), ("float32", 1e-5)])
def test_training_matches_a_plain_per_map_reference(cfg, dtype, atol, kernel):
    """Against a direct transcription of scikit-learn's loop (one map, numpy float64: shuffle,
    minibatches of min(batch_size, n) with the last one short, gradients, Adam), over epochs."""
    mc = map_cfg(cfg, kernel=kernel, dtype=dtype, max_epochs=4, tol=-np.inf)
    x, y = synthetic(450, 13)  # batches of 200, 200, 50
    start = init_maps(1, gens(14), H)
    res = train(start, [(x, y)], gens(15), mc)
    params = [a[0].astype(float).copy() for a in (start.W1, start.b1, start.W2, start.b2)]
    m = [np.zeros_like(p) for p in params]
    v = [np.zeros_like(p) for p in params]
    lr, b1, b2, eps, bs = mc["learning_rate"], mc["beta1"], mc["beta2"], mc["epsilon"], mc["batch_size"]
    rng, t, curve = gens(15)[0], 0, []
    for _ in range(mc["max_epochs"]):
        order, total = rng.permutation(len(x)), 0.0
        for s in range(0, len(x), bs):
            i = order[s : s + bs]
            loss, grads = sklearn_batch(*params, x[i], y[i], mc["alpha"])
            total += loss * len(i)
            t += 1
            lr_t = lr * np.sqrt(1 - b2**t) / (1 - b1**t)
            for p, g, mk, vk in zip(params, grads, m, v):
                mk[...] = b1 * mk + (1 - b1) * g
                vk[...] = b2 * vk + (1 - b2) * g * g
                p -= lr_t * mk / (np.sqrt(vk) + eps)
        curve.append(total / len(x))
    for got, want in zip((res.maps.W1[0], res.maps.b1[0], res.maps.W2[0], res.maps.b2[0]), params):
        np.testing.assert_allclose(got, want, rtol=0, atol=atol)
    np.testing.assert_allclose(res.loss_curves[0], curve, rtol=10 * atol)
    assert res.iterations == 3 * mc["max_epochs"]


def replay_stopping(curve, best, count, tol, patience):
    """scikit-learn's rule, epoch by epoch: count epochs not better than best - tol, stop
    when the count exceeds the patience. Returns (epochs run, best, count)."""
    for i, loss in enumerate(curve):
        count = count + 1 if loss > best - tol else 0
        best = min(best, loss)
        if count > patience:
            return i + 1, best, count
    return len(curve), best, count


def test_warm_start_continues_weights_and_stopping_state(cfg, kernel):
    mc = map_cfg(cfg, kernel=kernel, dtype="float64", max_epochs=15)
    x, y = synthetic(800, 2)
    first = train(init_maps(1, gens(40), H), [(x, y)], gens(41), mc)
    second = train(first.maps, [(x, y)], gens(42), mc)
    fresh = train(init_maps(1, gens(40), H), [(x, y)], gens(42), mc)
    last = first.loss_curves[0][-1]
    # Continuing from the trained weights: the next epoch starts near where the first fit ended
    # (a fresh Adam takes steps of about lr each), far below a fresh start's first epoch.
    assert abs(second.loss_curves[0][0] - last) < 0.1 * last
    assert fresh.loss_curves[0][0] > 2 * last
    assert second.maps.n_iter[0] == first.maps.n_iter[0] + second.epochs[0]
    epochs, best, count = replay_stopping(second.loss_curves[0], first.maps.best_loss[0],
                                          first.maps.no_improvement[0], mc["tol"], mc["n_iter_no_change"])
    assert (second.epochs[0], second.maps.best_loss[0], second.maps.no_improvement[0]) == (epochs, best, count)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_a_pool_in_column_layout_is_trained_in_place_as_rows_are(cfg, dtype, kernel):
    """A dataset handed over as column views of one block (a refine learner's pool) gives the
    same fit bit for bit as the same samples as (n, 6), (n, 3) arrays, and the trainer reads the
    block itself (no copy of the pool); a standardised map's inputs are scaled in a copy, never in the pool."""
    mc = map_cfg(cfg, kernel=kernel, dtype=dtype, max_epochs=6)
    rows = [synthetic(450, 70), synthetic(230, 71)]
    blocks = [np.ascontiguousarray(np.hstack(d).T.astype(dtype)) for d in rows]
    cols = [columns_dataset(b) for b in blocks]
    as_rows = [(x.astype(dtype), y.astype(dtype)) for x, y in rows]
    a = train(init_maps(2, gens(72, 73), H), as_rows, gens(74, 75), mc)
    b = train(init_maps(2, gens(72, 73), H), cols, gens(74, 75), mc)
    for attr in ("W1", "b1", "W2", "b2", "best_loss", "x_min", "x_max"):
        np.testing.assert_array_equal(getattr(b.maps, attr), getattr(a.maps, attr), err_msg=attr)
    for ca, cb in zip(a.loss_curves, b.loss_curves):
        np.testing.assert_array_equal(cb, ca)
    data = training._Data.of(init_maps(2, gens(72, 73), H), cols, getattr(torch, dtype))
    for blk, x, y in zip(blocks, data.x, data.y):
        assert x.data_ptr() == blk.ctypes.data and y.data_ptr() == blk[6:].ctypes.data
    std = train(init_maps(2, gens(72, 73), H), cols, gens(74, 75), mc | {"standardize": True})
    std_rows = train(init_maps(2, gens(72, 73), H), as_rows, gens(74, 75), mc | {"standardize": True})
    for attr in ("W1", "b1", "W2", "b2", "x_mean", "x_scale", "best_loss"):
        np.testing.assert_array_equal(getattr(std.maps, attr), getattr(std_rows.maps, attr), err_msg=attr)
    # arrays torch cannot view (reversed, read-only) are copied, with the same values
    rev = [(x[::-1], y[::-1]) for x, y in as_rows]
    frozen = [(x.copy(), y.copy()) for x, y in as_rows]
    for x, y in frozen:
        x.flags.writeable = y.flags.writeable = False
    for other in (rev, frozen):
        data = training._Data.of(init_maps(2, gens(72, 73), H), other, getattr(torch, dtype))
        for (x, y), tx, ty in zip(other, data.x, data.y):
            np.testing.assert_array_equal(tx.numpy().T, x)
            np.testing.assert_array_equal(ty.numpy().T, y)
    keep = [b.copy() for b in blocks]
    data = training._Data.of(std.maps, cols, getattr(torch, dtype))
    assert all(x.data_ptr() != blk.ctypes.data for blk, x in zip(blocks, data.x))
    np.testing.assert_allclose(data.x[0].numpy().T, (rows[0][0] - std.maps.x_mean[0]) / std.maps.x_scale[0],
                               rtol=1e-6 if dtype == "float32" else 1e-15, atol=1e-6 if dtype == "float32" else 0)
    for blk, k in zip(blocks, keep):
        np.testing.assert_array_equal(blk, k)
    with pytest.raises(ValueError, match=r"column block must be \(9, n\), got \(6, 4\)"):
        columns_dataset(np.zeros((6, 4)))


def test_warm_start_of_a_stopped_map_runs_one_epoch(cfg, kernel):
    """As scikit-learn with warm_start=True: a map that stopped keeps its no-improvement count,
    so a refit that does not improve by tol stops after a single epoch."""
    mc = map_cfg(cfg, kernel=kernel, dtype="float64", max_epochs=100, tol=10.0)  # nothing counts as improving
    x, y = synthetic(300, 3)
    first = train(init_maps(1, gens(50), H), [(x, y)], gens(51), mc)
    assert first.epochs[0] == mc["n_iter_no_change"] + 2
    second = train(first.maps, [(x, y)], gens(52), mc)
    assert second.epochs[0] == 1
    assert second.maps.no_improvement[0] == first.maps.no_improvement[0] + 1
    assert second.maps.n_iter[0] == first.maps.n_iter[0] + 1


def test_warm_start_keeps_weights_and_standardisation(cfg, kernel):
    """A trained map is never re-initialised: with learning rate 0 a refit returns its weights
    bit for bit, and its input standardisation stays the one fixed at the first fit."""
    mc = map_cfg(cfg, kernel=kernel, dtype="float64", max_epochs=5, standardize=True)
    xa, ya = synthetic(400, 4)
    first = train(init_maps(1, gens(60), H), [(xa, ya)], gens(61), mc)
    np.testing.assert_allclose(first.maps.x_mean[0], xa.mean(0), rtol=1e-12)
    np.testing.assert_allclose(first.maps.x_scale[0], xa.std(0), rtol=1e-12)
    xb, yb = synthetic(400, 5)
    xb = 3.0 * xb + 1.0  # other data, other statistics
    again = train(first.maps, [(xb, yb)], gens(62), mc | {"learning_rate": 0.0})
    for a in ("W1", "b1", "W2", "b2", "x_mean", "x_scale"):
        np.testing.assert_array_equal(getattr(again.maps, a), getattr(first.maps, a))
    moved = train(first.maps, [(xb, yb)], gens(62), mc)
    np.testing.assert_array_equal(moved.maps.x_mean, first.maps.x_mean)
    assert np.abs(moved.maps.W1 - first.maps.W1).max() > 0


def test_training_fits_babbling(trained_maps, babbling_data):
    """A map trained on babbling predicts its activations better than their mean does."""
    x, y = babbling_data.kinematics, babbling_data.activations
    pred = trained_maps.predict(np.stack([x, x]))
    for k in range(2):
        assert ((pred[k] - y) ** 2).mean() < 0.8 * ((y - y.mean(0)) ** 2).mean()


def test_predict_batched_equals_per_map_and_by_hand(cfg):
    mc = map_cfg(cfg, dtype="float64", max_epochs=3, standardize=True)
    data = [synthetic(300, 6), synthetic(300, 7)]
    bank = train(init_maps(2, gens(70, 71), H), data, gens(72, 73), mc).maps
    x = np.random.default_rng(8).normal(size=(2, 40, 6))
    stacked = bank.predict(x)
    assert stacked.shape == (2, 40, 3)
    which = np.array([0, 1] * 40)
    rows = np.stack([x[0], x[1]], axis=1).reshape(80, 6)
    np.testing.assert_allclose(bank.predict(rows, which), stacked.transpose(1, 0, 2).reshape(80, 3), rtol=1e-13)
    for k in range(2):
        xs = (x[k] - bank.x_mean[k]) / bank.x_scale[k]
        _, p = forward(bank.W1[k], bank.b1[k], bank.W2[k], bank.b2[k], xs)
        np.testing.assert_allclose(stacked[k], p, rtol=1e-12)
        one = bank.select([k])
        np.testing.assert_array_equal(one.predict(x[k : k + 1])[0], stacked[k])
    np.testing.assert_array_equal(MapBank.concat([bank.select([1]), bank.select([0])]).W1, bank.W1[::-1])


@pytest.mark.parametrize("dtype, standardize, hidden", [("float32", True, H), ("float64", True, H), ("float64", False, H),
                                                       ("float64", False, 1)])
def test_one_forward_pass_in_float64_for_open_and_closed_loop(cfg, dtype, standardize, hidden):
    """predict (stacked and per row), predict_one (an open-loop run: one map's weights for every
    row) and rows_forward (the closed loop's per-step pass: each row its map's weights) are the
    same float64 computation, bit for bit, whatever the maps' dtype, standardised or not, and for
    a one-unit hidden layer too (where einsum takes its reduction kernel)."""
    mc = map_cfg(cfg, dtype=dtype, max_epochs=2, standardize=standardize)
    bank = train(init_maps(2, gens(80, 81), hidden, dtype=dtype), [synthetic(200, 1), synthetic(200, 2)],
                 gens(82, 83), mc).maps
    assert bank.W1.dtype == np.dtype(dtype)
    assert bank.unscaled([0, 1]) is not standardize
    x = np.random.default_rng(9).normal(size=(2, 3000, 6))
    stacked = bank.predict(x)
    assert stacked.dtype == np.float64
    step = bank.rows_forward(np.array([0, 1]))
    bits = lambda a: np.ascontiguousarray(a).view(np.int64)  # noqa: E731  (-0.0 and +0.0 differ here)
    for k in range(2):
        np.testing.assert_array_equal(bits(bank.predict_one(k, x[k])), bits(stacked[k]))
    log = np.full((2, 3000, 3), np.nan)  # the closed loop writes each step into its log's row
    for n in range(3000):
        np.testing.assert_array_equal(bits(step(x[:, n])), bits(stacked[:, n]))
        assert np.shares_memory(step(x[:, n], out=log[:, n]), log)
    np.testing.assert_array_equal(bits(log), bits(stacked))
    # and it is the float64 network by hand, on the stored weights
    xs = (x[1] - bank.x_mean[1].astype(float)) / bank.x_scale[1].astype(float)
    _, p = forward(bank.W1[1].astype(float), bank.b1[1].astype(float), bank.W2[1].astype(float),
                   bank.b2[1].astype(float), xs)
    np.testing.assert_allclose(stacked[1], p, rtol=1e-12, atol=1e-15)  # a BLAS matmul sums in its own order


@pytest.mark.parametrize("args, message", [
    ((np.zeros((3, 10, 6)),), r"x must have shape \(2, N, 6\), got \(3, 10, 6\)"),
    ((np.zeros((2, 10, 5)),), r"x must have shape \(2, N, 6\), got \(2, 10, 5\)"),
    ((np.zeros((4, 6)), np.zeros(3, int)), r"x must be \(B, 6\) with which \(B,\); got \(4, 6\), \(3,\)"),
    ((np.zeros((4, 7)), np.zeros(4, int)), r"x must be \(B, 6\) with which \(B,\); got \(4, 7\), \(4,\)"),
])
def test_predict_rejects_bad_shapes(args, message):
    with pytest.raises(ValueError, match=message):
        init_maps(2, gens(0, 1), H).predict(*args)


def test_save_load_round_trip(cfg, tmp_path):
    mc = map_cfg(cfg, max_epochs=3, standardize=True)
    bank = train(init_maps(2, gens(80, 81), H), [synthetic(250, 8), synthetic(260, 9)], gens(82, 83), mc).maps
    bank = MapBank.concat([bank, init_maps(1, gens(84), H)])  # an untrained map: best_loss inf
    bank.meta = {"config_hash": "abc123", "seed": 2019, "babbling_seconds": [60.0, 30.0], "note": "é"}
    path = bank.save(tmp_path / "deep" / "maps.safetensors")
    assert path.exists() and not path.with_suffix(".safetensors.tmp").exists()
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask  # as readable as the study's other artifacts
    back = MapBank.load(path)
    for a in ("W1", "b1", "W2", "b2", "x_mean", "x_scale", "best_loss", "no_improvement", "n_iter"):
        assert getattr(back, a).dtype == getattr(bank, a).dtype, a
        np.testing.assert_array_equal(getattr(back, a), getattr(bank, a))
    assert back.meta == bank.meta
    assert np.isinf(back.best_loss[2]) and back.trained.tolist() == [True, True, False]
    x = np.random.default_rng(0).normal(size=(3, 5, 6))
    np.testing.assert_array_equal(back.predict(x), bank.predict(x))


def test_load_rejects_a_file_without_the_arrays(tmp_path):
    from safetensors.numpy import save_file

    save_file({"W1": np.zeros((1, 6, H))}, str(tmp_path / "bad.safetensors"))
    # a damaged artifact (a flipped byte in an array's name does this), with the rebuild hint
    with pytest.raises(CorruptArtifactError, match=r"bad.safetensors: it is not a g2p map bank: it lacks the arrays "
                                                   r"\['b1', 'W2'.*\(has \['W1'\]\)\. The file is damaged"):
        MapBank.load(tmp_path / "bad.safetensors")


@pytest.mark.parametrize("datasets, rng_count, message", [
    ([(np.zeros((10, 5)), np.zeros((10, 3)))], 1, r"dataset 0: inputs must be \(N, 6\), got \(10, 5\)"),
    ([(np.zeros((10, 6)), np.zeros((9, 3)))], 1, r"dataset 0: targets must be \(10, 3\), got \(9, 3\)"),
    ([(np.zeros((10, 6)), np.zeros((10, 2)))], 1, r"dataset 0: targets must be \(10, 3\), got \(10, 2\)"),
    ([(np.full((10, 6), np.nan), np.zeros((10, 3)))], 1, r"dataset 0 holds non-finite values"),
    ([(np.zeros((0, 6)), np.zeros((0, 3)))], 1, r"dataset 0 is empty"),
    ([(np.zeros((10, 6)), np.zeros((10, 3)))] * 2, 1, r"1 maps need 1 datasets and 1 generators; got 2, 1"),
    ([(np.zeros((10, 6)), np.zeros((10, 3)))], 2, r"1 maps need 1 datasets and 1 generators; got 1, 2"),
])
def test_train_rejects_bad_input(cfg, datasets, rng_count, message):
    with pytest.raises(ValueError, match=message):
        train(init_maps(1, gens(0), H), datasets, gens(*range(rng_count)), map_cfg(cfg, max_epochs=1))


def test_a_train_map_job_fits_its_learners_together_as_each_alone(cfg, tmp_path):
    """The train_map stage fits pipeline.maps_per_job learners' maps in one batched training; each
    map file (arrays, loss curve, epochs) is bit for bit the one its learner's job would write alone."""
    from g2p.experiments.maps import run_babble, run_train_maps
    from g2p.inverse_map import MapBank

    cfg["map"] = map_cfg(cfg, max_epochs=6)
    keys = [3, 4, 5]
    babbling = [run_babble(cfg, 4.0 + k, k, "published", tmp_path / f"b{k}.parquet") for k in keys]  # sizes differ
    together = run_train_maps(cfg, babbling, keys, [tmp_path / f"together{k}.safetensors" for k in keys])
    for k, path in zip(keys, together):
        alone = MapBank.load(run_train_maps(cfg, [babbling[keys.index(k)]], [k], [tmp_path / f"alone{k}.safetensors"])[0])
        mine = MapBank.load(path)
        for a in ("W1", "b1", "W2", "b2", "x_min", "x_max", "best_loss", "no_improvement", "n_iter"):
            np.testing.assert_array_equal(getattr(mine, a), getattr(alone, a), err_msg=a)
        assert mine.meta == alone.meta and mine.meta["seed_key"] == k and len(mine.meta["loss_curve"]) == mine.n_iter[0]
        assert path.read_bytes() == (tmp_path / f"alone{k}.safetensors").read_bytes()  # every array, the metadata
    assert not np.array_equal(MapBank.load(together[0]).W1, MapBank.load(together[1]).W1)  # each its own streams
    with pytest.raises(ValueError, match=r"train_maps: 3 babbling files, 2 seed keys and 3 outputs"):
        run_train_maps(cfg, babbling, keys[:2], together)
