"""Training K inverse maps as one batched computation, each map with its own data, shuffling generator
and early-stopping state. `map.kernel` picks how an epoch is computed: `torch` (the default) runs
the batched torch steps below; `fused` is one call of the C kernel `g2p.kernel` per epoch (every
map's minibatches gathered, stepped and Adam-updated in one pass, the same arithmetic on every CPU,
no per-operation cost, so a refit of 1-3 maps costs per map what one of 100 does). The two agree to
float rounding (tests/test_kernel.py).

Training follows scikit-learn's MLPRegressor (`solver="adam"`) step for step: squared-error loss
with L2, Adam with bias correction, per-epoch shuffling, stopping after `n_iter_no_change` epochs
without a `tol` improvement (initialisation: `g2p.inverse_map.init_maps`). A warm start keeps the
weights and the early-stopping state (best loss and no-improvement count, as `warm_start=True`
does in scikit-learn) and starts a fresh Adam. A minibatch step of all K maps is one fixed
sequence of batched kernels on preallocated buffers (samples as columns, each bias as the weight
of a constant-1 input); a map whose epoch has fewer minibatches than the longest sits out the
trailing steps (maps are ordered by their sample counts, so the maps that step are a prefix). With
one torch thread a map's result is bit for bit the same whichever maps train beside it. Data
handed over in column layout (`columns_dataset`: a refine learner's pool) is read in place, so a
refit holds no second copy of the pools it learns from.

The torch steps compute bit for bit what they computed before their speed-ups (maps, loss curves and
epochs, fresh and warm-started, float32 and float64). Measured alternatives (2 cores): storing
layer 2 transposed makes its weight gradient the fast 3 x 16 product (43 vs 340 us at K = 30) and
the whole fit another 1.2x faster, but it changes the rounding, and over a study's trainings and
refits that moved two verdicts (claims 7 and 11, whose margins are within that noise); not used.
`torch.compile` of the step is no faster than this eager sequence (K = 50: 1.98 vs 1.73-1.96 ms per
step, after 22 s of compilation); samples laid out slot-major ((K, slot, row, b)) gather slower,
6 % slower overall; gathering whole samples from a row-major (n, 9) pool instead of row by row
from the columns is 1.8-2.2 x slower (n = 60k-400k samples).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from g2p import kernel
from g2p.inverse_map import N_IN, N_OUT, MapBank


@dataclass
class TrainResult:
    maps: MapBank
    loss_curves: list[np.ndarray]  # per map, the epoch losses of this fit
    epochs: np.ndarray  # (K,) epochs run in this fit
    iterations: int  # batched minibatch steps executed


def _check_data(datasets: Sequence[tuple[np.ndarray, np.ndarray]]) -> None:
    for i, (x, y) in enumerate(datasets):
        if x.ndim != 2 or x.shape[1] != N_IN:
            raise ValueError(f"dataset {i}: inputs must be (N, {N_IN}), got {x.shape}")
        if y.ndim != 2 or y.shape[1] != N_OUT or y.shape[0] != x.shape[0]:
            raise ValueError(f"dataset {i}: targets must be ({x.shape[0]}, {N_OUT}), got {y.shape}")
        if x.shape[0] < 1:
            raise ValueError(f"dataset {i} is empty")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise ValueError(f"dataset {i} holds non-finite values")


def _kernel(name: Any) -> str:
    if name not in kernel.KERNELS:
        raise ValueError(f"map.kernel: {name!r}; allowed: {list(kernel.KERNELS)}")
    return str(name)


@dataclass(frozen=True)
class _Hyper:
    """The `map` config group as the trainer reads it."""

    batch_size: int
    alpha: float
    tol: float
    lr: float
    beta1: float
    beta2: float
    eps: float
    max_epochs: int
    patience: int
    dtype: torch.dtype
    kernel: str  # "fused" (g2p.kernel) or "torch" (the batched torch steps below)

    @classmethod
    def of(cls, cfg: Mapping[str, Any]) -> _Hyper:
        return cls(int(cfg["batch_size"]), float(cfg["alpha"]), float(cfg["tol"]), float(cfg["learning_rate"]),
                   float(cfg["beta1"]), float(cfg["beta2"]), float(cfg["epsilon"]), int(cfg["max_epochs"]),
                   int(cfg["n_iter_no_change"]), getattr(torch, str(cfg["dtype"])), _kernel(cfg["kernel"]))


# A sample is a column: its N_IN inputs, a 1 (the bias input), its N_OUT targets. A map's weights
# are a row W1 | b1 | W2 | b2, i.e. layer 1 as (N_IN + 1, H) with the bias last, layer 2 (H + 1, N_OUT).
ROWS = N_IN + 1 + N_OUT


def _n_weights(H: int) -> int:
    return (N_IN + 1) * H + (H + 1) * N_OUT


class _Batch:
    """The `k` maps that step in a minibatch slot: views of their weights, Adam moments and loss
    sums (rows of the epoch's tensors) and the work tensors of a step, made once per epoch and
    batch size, so a step is a fixed sequence of batched kernels with no allocation."""

    def __init__(self, P, m, v, acc_sq, acc_l2, b: int, H: int, dtype: torch.dtype):
        ka = P.shape[0]
        self.P, self.m, self.v, self.acc_sq, self.acc_l2 = P, m, v, acc_sq, acc_l2
        self.W1t = P[:, : (N_IN + 1) * H].view(ka, N_IN + 1, H).transpose(1, 2)  # (ka, H, N_IN + 1)
        W2 = P[:, (N_IN + 1) * H :].view(ka, H + 1, N_OUT)
        self.W2t = W2.transpose(1, 2)  # (ka, N_OUT, H + 1)
        self.W2h = W2[:, :H]  # (ka, H, N_OUT): the weights the delta goes back through
        self.z, self.d = torch.empty(ka, H, b, dtype=dtype), torch.empty(ka, H, b, dtype=dtype)
        self.hb = torch.ones(ka, H + 1, b, dtype=dtype)  # hidden units | 1 (the bias input of layer 2)
        self.h = self.hb[:, :H]
        self.dt = self.d.transpose(1, 2)
        self.r, self.r2 = torch.empty(ka, N_OUT, b, dtype=dtype), torch.empty(ka, N_OUT, b, dtype=dtype)
        self.g1 = torch.empty(ka, N_IN + 1, H, dtype=dtype)
        self.g2 = torch.empty(ka, H + 1, N_OUT, dtype=dtype)
        self.g1f, self.g2f = self.g1.view(ka, -1), self.g2.view(ka, -1)
        self.g, self.wa = torch.empty(ka, _n_weights(H), dtype=dtype), torch.empty(ka, _n_weights(H), dtype=dtype)


def _step(B: _Batch, x, y, mask, c, decay, eps: float) -> None:
    """One Adam step of every map of `B` on its own minibatch; its weights, moments and sums are
    updated in place.

    x (ka, N_IN + 1, b), y (ka, N_OUT, b): the minibatch, samples as columns; mask (ka, 1, b) marks
    real samples (None: all are); c (4, ka, 1) per map: 1 / batch size, Adam's (1 - beta1) and
    (1 - beta2), -lr_t (every map of `B` steps in this slot).
    """
    torch.sigmoid(torch.bmm(B.W1t, x, out=B.z), out=B.h)
    r = torch.bmm(B.W2t, B.hb, out=B.r).sub_(y)
    if mask is not None:
        r.mul_(mask)
    B.acc_sq.add_(torch.mul(r, r, out=B.r2).sum((1, 2)))
    # Backprop as scikit-learn: output delta = prediction - target, through the logistic layer;
    # the bias rows of the gradients come out of the same matmuls as the weights (their input is 1).
    d = torch.bmm(B.W2h, r, out=B.d).mul_(B.h)
    d.addcmul_(d, B.h, value=-1.0)  # delta * h * (1 - h)
    torch.bmm(x, B.dt, out=B.g1)
    torch.bmm(B.hb, r.transpose(1, 2), out=B.g2)
    g = torch.cat((B.g1f, B.g2f), 1, out=B.g)
    wa = torch.mul(B.P, decay, out=B.wa)  # alpha * weights, 0 on biases
    B.acc_l2.add_(torch.linalg.vecdot(B.P, wa).unsqueeze(1))
    g.add_(wa).mul_(c[0])
    # Adam with bias correction (scikit-learn's form).
    B.m.lerp_(g, c[1])
    B.v.lerp_(g.mul_(g), c[2])
    B.P.addcmul_(torch.div(B.m, torch.sqrt(B.v, out=g).add_(eps), out=g), c[3])


@dataclass
class _Data:
    """Every map's samples as columns: inputs (N_IN, n) and targets (N_OUT, n) per map.

    A dataset handed over in column layout (x and y transposed views whose rows are contiguous,
    e.g. `columns_dataset`'s, in the trainer's dtype) with unscaled inputs is used as it is: a
    refit reads the caller's pool, not a copy of it. Any other is copied once per fit."""

    x: list[torch.Tensor]
    y: list[torch.Tensor]
    n: np.ndarray  # (K,) samples per map
    epoch_buffer: torch.Tensor | None = None  # (K, ROWS, slots x b): `shuffled`'s output, reused

    @classmethod
    def of(cls, maps: MapBank, datasets: Sequence[tuple[np.ndarray, np.ndarray]], dtype: torch.dtype) -> _Data:
        xs, ys = [], []
        for i, (x, y) in enumerate(datasets):
            xs.append(_columns(x if maps.unscaled([i]) else (x - maps.x_mean[i]) / maps.x_scale[i], dtype))
            ys.append(_columns(y, dtype))
        return cls(xs, ys, np.array([x.shape[0] for x, _ in datasets]))

    def shuffled(self, act: np.ndarray, rngs: Sequence[np.random.Generator], nb: int, b: int) -> torch.Tensor:
        """This epoch's samples of the maps `act`, each permuted by its generator, as (ka, ROWS, nb, b):
        map i's minibatch j is slot j, its columns past n_i repeat its first sample (masked out)."""
        if self.epoch_buffer is None:  # one buffer for every epoch: fresh pages each epoch cost more than the gather
            self.epoch_buffer = torch.empty(self.n.size, ROWS, int(-(-self.n.max() // b)) * b, dtype=self.x[0].dtype)
            self.epoch_buffer[:, N_IN] = 1.0
        out = self.epoch_buffer[: act.size, :, : nb * b]
        order = np.zeros(nb * b, np.int64)  # torch's index type: no conversion
        idx = torch.from_numpy(order)
        for a, i in enumerate(act):
            order[: self.n[i]] = rngs[i].permutation(self.n[i])
            order[self.n[i] :] = 0
            # One map's row at a time: its few hundred kB stay in cache while the gather reads them.
            rows = [*self.x[i], *self.y[i]]
            for row, dest in zip(rows, [*range(N_IN), *range(N_IN + 1, ROWS)]):
                torch.index_select(row, 0, idx, out=out[a, dest])
        return out.view(act.size, ROWS, nb, b)


def _columns(a: np.ndarray, dtype: torch.dtype) -> torch.Tensor:
    """`a` (n, d) as a (d, n) tensor of `dtype`: a view when `a.T`'s rows are contiguous, writable
    and in that dtype already, else a copy (the same values either way)."""
    at = np.asarray(a).T
    if at.flags.writeable and at.strides[1] == at.itemsize and at.strides[0] >= 0:
        t = torch.from_numpy(at)
        if t.dtype == dtype:
            return t
    return torch.from_numpy(np.ascontiguousarray(at)).to(dtype)


def columns_dataset(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A dataset (x (n, N_IN), y (n, N_OUT)) as views of one block `xy` (N_IN + N_OUT, n) of samples
    as columns: the layout `train` reads without copying."""
    if xy.ndim != 2 or xy.shape[0] != N_IN + N_OUT:
        raise ValueError(f"a column block must be ({N_IN + N_OUT}, n), got {xy.shape}")
    return xy[:N_IN].T, xy[N_IN:].T


def _slot_coefficients(n: np.ndarray, t0: np.ndarray, nb: int, hp: _Hyper) -> tuple[np.ndarray, torch.Tensor]:
    """Per slot and map: samples in it (nb, ka), and `_step`'s coefficients (nb, 4, ka, 1).

    scikit-learn's minibatches of min(batch_size, n) samples all lie in slots of batch_size;
    a map with fewer batches than the slowest does not step in the trailing slots (size 0 there:
    `_epoch` leaves it out of those steps, so its coefficients there are never read)."""
    size = np.clip(n[None, :] - hp.batch_size * np.arange(nb)[:, None], 0, hp.batch_size)
    steps = size > 0
    t = t0 + np.cumsum(steps, 0)  # each map's Adam step count after each slot
    lr_t = hp.lr * np.sqrt(1 - hp.beta2**t) / (1 - hp.beta1**t)
    ones = np.ones_like(lr_t)
    coef = np.stack([1 / np.maximum(size, 1), ones * (1 - hp.beta1), ones * (1 - hp.beta2), -lr_t], 1)
    return size, torch.as_tensor(coef[..., None], dtype=hp.dtype)


@dataclass
class _Adam:
    """The weights of K maps as rows (K, D) and Adam's moments and step counts (K,)."""

    P: torch.Tensor
    m: torch.Tensor
    v: torch.Tensor
    t: np.ndarray
    hidden: int
    decay: torch.Tensor  # (D,) alpha on weights, 0 on biases (scikit-learn penalises only weights)

    @classmethod
    def of(cls, maps: MapBank, hp: _Hyper) -> _Adam:
        """Rows W1 | b1 | W2 | b2: each layer's bias is its last input row. A fresh optimiser each fit."""
        k, H = maps.k, maps.hidden
        P = torch.as_tensor(np.hstack([maps.W1.reshape(k, -1), maps.b1, maps.W2.reshape(k, -1), maps.b2]),
                            dtype=hp.dtype).clone()
        decay = torch.full((P.shape[1],), hp.alpha, dtype=hp.dtype)
        decay[N_IN * H : (N_IN + 1) * H] = 0.0
        decay[-N_OUT:] = 0.0
        return cls(P, torch.zeros_like(P), torch.zeros_like(P), np.zeros(k, np.int64), H, decay)

    def unpack(self, maps: MapBank) -> None:
        k, H = maps.k, maps.hidden
        Pn = self.P.numpy().astype(maps.W1.dtype)
        cut = (N_IN + 1) * H
        maps.W1 = Pn[:, : N_IN * H].reshape(k, N_IN, H).copy()
        maps.b1 = Pn[:, N_IN * H : cut].copy()
        maps.W2 = Pn[:, cut : cut + H * N_OUT].reshape(k, H, N_OUT).copy()
        maps.b2 = Pn[:, cut + H * N_OUT :].copy()


def _epoch_loss(acc_sq: np.ndarray, acc_l2: np.ndarray, n: np.ndarray) -> np.ndarray:
    """scikit-learn's epoch loss: sum over batches of (batch loss * batch size) / n, with batch
    loss = mean squared error / 2 + 0.5 * alpha * ||W||^2 / batch size."""
    return (acc_sq.astype(float) / (2 * N_OUT) + 0.5 * acc_l2.astype(float)) / n


def _epoch_fused(opt: _Adam, act: np.ndarray, data: _Data, rngs, hp: _Hyper) -> tuple[np.ndarray, int]:
    """`_epoch` in one call of the fused kernel: each map's minibatches are gathered from its pool
    by the same shuffle, and its steps computed as `_step` does (up to float rounding)."""
    n, b = data.n[act], hp.batch_size
    nb = int(-(-n.max() // b))
    _, coef = _slot_coefficients(n, opt.t[act], nb, hp)
    opt.t[act] += -(-n // b)
    perms = [rngs[i].permutation(data.n[i]) for i in act]
    rows = [[*data.x[i], *data.y[i]] for i in act]
    acc_sq, acc_l2 = kernel.epoch(rows, perms, act, n, opt.P, opt.m, opt.v, opt.decay, coef.numpy()[..., 0],
                                  b, opt.hidden, hp.eps)
    return _epoch_loss(acc_sq, acc_l2, n), nb


def _epoch(opt: _Adam, act: np.ndarray, data: _Data, rngs, hp: _Hyper) -> tuple[np.ndarray, int]:
    """One epoch of the maps `act` (their rows of `opt` updated in place). Returns their epoch
    losses as scikit-learn computes them and the number of batched steps run."""
    if hp.kernel == "fused":
        return _epoch_fused(opt, act, data, rngs, hp)
    # Most samples first: the maps that step in slot j are then the first k_j (a map with fewer
    # minibatches than the slowest sits out its trailing slots and costs nothing there).
    order = np.argsort(-data.n[act], kind="stable")
    act_s = act[order]
    ka, b, n = act.size, hp.batch_size, data.n[act_s]
    nb = int(-(-n.max() // b))
    size, coef = _slot_coefficients(n, opt.t[act_s], nb, hp)
    opt.t[act_s] += -(-n // b)
    xy = data.shuffled(act_s, rngs, nb, b)
    # Only maps still training take part: a stopped map costs nothing from here on.
    P, m, v = opt.P, opt.m, opt.v
    whole = ka == P.shape[0] and np.array_equal(act_s, np.arange(ka))
    Pa, ma, va = (P, m, v) if whole else (P[act_s], m[act_s], v[act_s])
    acc_sq, acc_l2 = torch.zeros(ka, dtype=hp.dtype), torch.zeros(ka, 1, dtype=hp.dtype)
    stepping = (size > 0).sum(1)  # k_j
    batches = {k: _Batch(Pa[:k], ma[:k], va[:k], acc_sq[:k], acc_l2[:k], b, opt.hidden, hp.dtype)
               for k in np.unique(stepping).tolist()}
    cols = torch.arange(b)
    for j in range(nb):
        k = int(stepping[j])
        s = xy[:k, :, j]  # (k, ROWS, b)
        mask = None if size[j, :k].min() == b else (cols < torch.from_numpy(size[j, :k])[:, None, None]).to(hp.dtype)
        _step(batches[k], s[:, : N_IN + 1], s[:, N_IN + 1 :], mask, coef[j, :, :k], opt.decay, hp.eps)
    if not whole:
        P[act_s], m[act_s], v[act_s] = Pa, ma, va
    loss_s = _epoch_loss(acc_sq.numpy(), acc_l2[:, 0].numpy(), n)
    loss = np.empty_like(loss_s)
    loss[order] = loss_s
    return loss, nb


@dataclass
class _Stopping:
    """scikit-learn's early stopping per map: best loss, epochs without a `tol` improvement."""

    best: np.ndarray
    no_improvement: np.ndarray
    n_iter: np.ndarray
    active: np.ndarray
    curves: list[list[float]]

    @classmethod
    def of(cls, maps: MapBank) -> _Stopping:
        return cls(maps.best_loss.astype(float).copy(), maps.no_improvement.copy(), maps.n_iter.copy(),
                   np.ones(maps.k, bool), [[] for _ in range(maps.k)])

    def record(self, act: np.ndarray, losses: np.ndarray, tol: float, patience: int) -> None:
        for i, L in zip(act, losses.tolist()):
            self.curves[i].append(L)
            self.n_iter[i] += 1
            self.no_improvement[i] = self.no_improvement[i] + 1 if L > self.best[i] - tol else 0
            self.best[i] = min(self.best[i], L)
            if self.no_improvement[i] > patience or not np.isfinite(L):
                self.active[i] = False


def train(
    maps: MapBank,
    datasets: Sequence[tuple[np.ndarray, np.ndarray]],
    rngs: Sequence[np.random.Generator],
    cfg: Mapping[str, Any],
    progress: Callable[[int, int], None] | None = None,
) -> TrainResult:
    """Fit every map of `maps` on its own (X, Y) as one batched computation.

    Untrained maps (n_iter == 0) start from their initial weights; trained ones warm-start.
    `rngs[k]` shuffles map k's data each epoch. `cfg` is the `map` config group.
    Returns the updated bank (a copy) and per-map loss curves. With one torch thread, map k's
    result does not depend on which other maps train beside it (bit for bit).
    """
    k = maps.k
    if len(datasets) != k or len(rngs) != k:
        raise ValueError(f"{k} maps need {k} datasets and {k} generators; got {len(datasets)}, {len(rngs)}")
    _check_data(datasets)
    hp = _Hyper.of(cfg)
    out = maps.select(np.arange(k))
    if cfg.get("standardize", False):
        for i, (x, _) in enumerate(datasets):
            if not out.trained[i]:  # fixed at the first fit so warm starts see the same inputs
                xr = np.ascontiguousarray(x)  # numpy sums a column view in another order: the same statistics either way
                out.x_mean[i] = xr.mean(0)
                out.x_scale[i] = np.where(xr.std(0) > 0, xr.std(0), 1.0)
    for i, (x, _) in enumerate(datasets):  # what this fit shows the map
        out.x_min[i], out.x_max[i] = x.min(0), x.max(0)
    data = _Data.of(out, datasets, hp.dtype)
    opt = _Adam.of(out, hp)
    stop = _Stopping.of(out)
    iterations = 0
    for epoch in range(hp.max_epochs):
        act = np.flatnonzero(stop.active)
        if act.size == 0:
            break
        losses, steps = _epoch(opt, act, data, rngs, hp)
        stop.record(act, losses, hp.tol, hp.patience)
        iterations += steps
        if progress is not None:
            progress(epoch + 1, hp.max_epochs)
    opt.unpack(out)
    out.best_loss, out.no_improvement, out.n_iter = stop.best, stop.no_improvement, stop.n_iter
    bad = [i for i, c in enumerate(stop.curves) if c and not np.isfinite(c[-1])]
    if bad:
        raise FloatingPointError(f"map training diverged (non-finite loss) for maps {bad}")
    epochs = np.array([len(c) for c in stop.curves], np.int64)
    return TrainResult(out, [np.asarray(c) for c in stop.curves], epochs, iterations)
