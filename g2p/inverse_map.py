"""The G2P inverse map: kinematics row (6) -> activations (3), an MLP with one logistic layer.

`MapBank` holds K maps as stacked numpy arrays (the control loop's numpy forward pass reads
it); `train` fits all K at once as one batched torch computation, each map with its own data,
shuffling generator and early-stopping state. Training follows scikit-learn's MLPRegressor
(`solver="adam"`) step for step: Glorot-uniform init, squared-error loss with L2, Adam with
bias correction, per-epoch shuffling, stopping after `n_iter_no_change` epochs without a
`tol` improvement. A warm start keeps the weights and the early-stopping state (best loss and
no-improvement count, as `warm_start=True` does in scikit-learn) and starts a fresh Adam.

Saved as safetensors (arrays) with JSON metadata; no pickle.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch
from safetensors.numpy import load_file, save_file
from scipy.special import expit

from g2p.artifacts.parquet import temp_path

N_IN = 6
N_OUT = 3
_ARRAYS = ("W1", "b1", "W2", "b2", "x_mean", "x_scale", "best_loss", "no_improvement", "n_iter")


@dataclass
class MapBank:
    """K inverse maps. Shapes: W1 (K, 6, H), b1 (K, H), W2 (K, H, 3), b2 (K, 3),
    x_mean/x_scale (K, 6) input standardisation (0/1 when off); early-stopping state per map:
    best_loss (K,), no_improvement (K,), n_iter (K,) epochs run so far."""

    W1: np.ndarray
    b1: np.ndarray
    W2: np.ndarray
    b2: np.ndarray
    x_mean: np.ndarray
    x_scale: np.ndarray
    best_loss: np.ndarray
    no_improvement: np.ndarray
    n_iter: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def k(self) -> int:
        return self.W1.shape[0]

    @property
    def hidden(self) -> int:
        return self.W1.shape[2]

    @property
    def trained(self) -> np.ndarray:
        return self.n_iter > 0

    def select(self, idx: Sequence[int] | np.ndarray) -> MapBank:
        """A bank of the maps at `idx` (copies)."""
        idx = np.asarray(idx, dtype=int)
        return replace(self, **{a: getattr(self, a)[idx].copy() for a in _ARRAYS}, meta=dict(self.meta))

    @staticmethod
    def concat(banks: Sequence[MapBank]) -> MapBank:
        arrays = {a: np.concatenate([getattr(b, a) for b in banks]) for a in _ARRAYS}
        return MapBank(**arrays, meta=dict(banks[0].meta))

    def predict(self, x: np.ndarray, which: np.ndarray | None = None) -> np.ndarray:
        """Activations (unclipped) from kinematics rows.

        x: (K, N, 6) with one map per leading index, or (B, 6) with `which` (B,) naming the map
        of each row. Returns (K, N, 3) or (B, 3).
        """
        x = np.asarray(x, dtype=self.W1.dtype)
        if which is None:
            if x.ndim != 3 or x.shape[0] != self.k or x.shape[2] != N_IN:
                raise ValueError(f"x must have shape ({self.k}, N, {N_IN}), got {x.shape}")
            xs = (x - self.x_mean[:, None]) / self.x_scale[:, None]
            h = _sigmoid(xs @ self.W1 + self.b1[:, None])
            return h @ self.W2 + self.b2[:, None]
        which = np.asarray(which)
        if x.ndim != 2 or x.shape[1] != N_IN or which.shape != (x.shape[0],):
            raise ValueError(f"x must be (B, {N_IN}) with which (B,); got {x.shape}, {which.shape}")
        xs = (x - self.x_mean[which]) / self.x_scale[which]
        h = _sigmoid(np.einsum("bi,bih->bh", xs, self.W1[which]) + self.b1[which])
        return np.einsum("bh,bho->bo", h, self.W2[which]) + self.b2[which]

    def rows_forward(self, which: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        """A forward pass for batches of one row per map in `which` (B,): x (B, 6) -> (B, 3).

        The weights are gathered once, so the control loop pays only two batched matmuls per step.
        """
        which = np.asarray(which, dtype=int)
        W1, b1 = self.W1[which].astype(np.float64), self.b1[which].astype(np.float64)
        W2, b2 = self.W2[which].astype(np.float64), self.b2[which].astype(np.float64)
        mu, sc = self.x_mean[which].astype(np.float64), self.x_scale[which].astype(np.float64)

        identity = bool(np.all(mu == 0.0) and np.all(sc == 1.0))  # the published, unstandardised case

        def forward(x: np.ndarray, live: np.ndarray | None = None) -> np.ndarray:
            # einsum over per-row weights: numpy's batched matmul is slow for many 6x15 matrices.
            if live is None:
                xs = x if identity else (x - mu) / sc
                h = expit(np.einsum("bi,bih->bh", xs, W1) + b1)
                return np.einsum("bh,bho->bo", h, W2) + b2
            xs = x if identity else (x - mu[live]) / sc[live]
            h = expit(np.einsum("bi,bih->bh", xs, W1[live]) + b1[live])
            return np.einsum("bh,bho->bo", h, W2[live]) + b2[live]

        return forward

    def save(self, path: str | Path) -> Path:
        """Write safetensors with the config and training state as JSON metadata."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = temp_path(path)
        save_file({a: np.ascontiguousarray(getattr(self, a)) for a in _ARRAYS}, str(tmp),
                  metadata={"g2p": json.dumps(self.meta, sort_keys=True)})
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> MapBank:
        from safetensors import safe_open

        arrays = load_file(str(path))
        with safe_open(str(path), framework="numpy") as f:
            meta = json.loads((f.metadata() or {}).get("g2p", "{}"))
        missing = [a for a in _ARRAYS if a not in arrays]
        if missing:
            raise ValueError(f"{path} is not a g2p map bank: missing arrays {missing}")
        return cls(**{a: arrays[a] for a in _ARRAYS}, meta=meta)


def _sigmoid(z: np.ndarray) -> np.ndarray:
    # Split form avoids overflow warnings for large |z|.
    out = np.empty_like(z)
    pos = z >= 0
    out[pos] = 1.0 / (1.0 + np.exp(-z[pos]))
    ez = np.exp(z[~pos])
    out[~pos] = ez / (1.0 + ez)
    return out


def init_maps(k: int, rngs: Sequence[np.random.Generator], hidden: int, dtype: str = "float64") -> MapBank:
    """K untrained maps, Glorot-uniform as scikit-learn initialises logistic layers."""
    if len(rngs) != k:
        raise ValueError(f"need one generator per map: {k} maps, {len(rngs)} generators")
    dt = np.dtype(dtype)
    parts: dict[str, list] = {"W1": [], "b1": [], "W2": [], "b2": []}
    for rng in rngs:
        for (w, b), (fi, fo) in zip((("W1", "b1"), ("W2", "b2")), ((N_IN, hidden), (hidden, N_OUT))):
            bound = np.sqrt(2.0 / (fi + fo))  # factor 2 for logistic units
            parts[w].append(rng.uniform(-bound, bound, (fi, fo)))
            parts[b].append(rng.uniform(-bound, bound, fo))
    arr = {a: np.stack(v).astype(dt) for a, v in parts.items()}
    return MapBank(
        **arr,
        x_mean=np.zeros((k, N_IN), dt),
        x_scale=np.ones((k, N_IN), dt),
        best_loss=np.full(k, np.inf),
        no_improvement=np.zeros(k, np.int64),
        n_iter=np.zeros(k, np.int64),
    )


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


class _StepConsts(NamedTuple):
    cuts: tuple
    hidden: int
    is_weight: torch.Tensor  # (D,) 1 on weights (penalised), 0 on biases
    alpha: float
    lr: float
    beta1: float
    beta2: float
    eps: float


def _adam_step(P, m_state, v_state, t, xy, mask, stp, inv, c: _StepConsts):
    """One batched minibatch step for K maps packed as rows of P (K, D), updated in place.

    xy (K, b, 9) inputs|targets, mask (K, b) valid samples, stp (K,) 1 where the map steps,
    inv (K,) 1 / batch size; P, m_state, v_state (K, D) and t (K,) are updated in place.
    Returns this batch's contributions to the epoch loss sums (squared error, L2 term * batch
    size), both (K,).
    """
    k, H, cuts = P.shape[0], c.hidden, c.cuts
    # Contiguous copies: strided views push torch.bmm onto a slow per-matrix path.
    W1 = P[:, cuts[0]:cuts[1]].reshape(k, N_IN, H)
    B1 = P[:, cuts[1]:cuts[2]]
    W2 = P[:, cuts[2]:cuts[3]].reshape(k, H, N_OUT)
    B2 = P[:, cuts[3]:cuts[4]]
    xb, yb = xy[..., :N_IN].contiguous(), xy[..., N_IN:]
    h = torch.sigmoid(torch.baddbmm(B1.unsqueeze(1), xb, W1))
    r = torch.baddbmm(B2.unsqueeze(1), h, W2).sub_(yb).mul_(mask.unsqueeze(2))
    sq = (r * r).sum((1, 2)).mul_(stp)
    l2 = ((P * P) @ c.is_weight).mul_(0.5 * c.alpha).mul_(stp)
    # Gradients as scikit-learn's backprop: delta = (prediction - target) / batch size.
    sc = inv.view(k, 1, 1)
    g_w2 = torch.bmm(h.transpose(1, 2), r).add_(W2, alpha=c.alpha).mul_(sc)
    g_b2 = r.sum(1).mul_(inv.unsqueeze(1))
    d1 = torch.bmm(r, W2.transpose(1, 2)).mul_(h).mul_(1 - h)
    g_w1 = torch.bmm(xb.transpose(1, 2), d1).add_(W1, alpha=c.alpha).mul_(sc)
    g_b1 = d1.sum(1).mul_(inv.unsqueeze(1))
    G = torch.cat([g_w1.reshape(k, -1), g_b1, g_w2.reshape(k, -1), g_b2], dim=1)
    # Adam with bias correction (scikit-learn's form), only for maps that step in this slot.
    t.add_(stp)
    s = stp.unsqueeze(1)
    m_state.add_((G - m_state).mul_(s * (1 - c.beta1)))
    v_state.add_((G * G).sub_(v_state).mul_(s * (1 - c.beta2)))
    lr_t = (1 - c.beta2 ** t).sqrt_().mul_(c.lr).div_((1 - c.beta1 ** t).clamp_(min=1e-30)).mul_(stp)
    P.sub_((m_state / v_state.sqrt().add_(c.eps)).mul_(lr_t.unsqueeze(1)))
    return sq, l2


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
    Returns the updated bank (a copy) and per-map loss curves.
    """
    k = maps.k
    if len(datasets) != k or len(rngs) != k:
        raise ValueError(f"{k} maps need {k} datasets and {k} generators; got {len(datasets)}, {len(rngs)}")
    _check_data(datasets)
    dtype = getattr(torch, str(cfg["dtype"]))
    bs_cfg, alpha, tol = int(cfg["batch_size"]), float(cfg["alpha"]), float(cfg["tol"])
    lr, b1c, b2c, eps = (float(cfg[a]) for a in ("learning_rate", "beta1", "beta2", "epsilon"))
    max_epochs, patience = int(cfg["max_epochs"]), int(cfg["n_iter_no_change"])
    out = maps.select(np.arange(k))
    if cfg.get("standardize", False):
        for i, (x, _) in enumerate(datasets):
            if not out.trained[i]:  # fixed at the first fit so warm starts see the same inputs
                out.x_mean[i] = x.mean(0)
                out.x_scale[i] = np.where(x.std(0) > 0, x.std(0), 1.0)

    n = np.array([x.shape[0] for x, _ in datasets])
    offsets = np.concatenate([[0], np.cumsum(n)[:-1]])
    # Inputs and targets side by side, so one gather fetches a whole minibatch.
    XY = torch.as_tensor(np.concatenate(
        [np.hstack([(x - out.x_mean[i]) / out.x_scale[i], y]) for i, (x, y) in enumerate(datasets)]), dtype=dtype)
    bs = np.minimum(bs_cfg, n)  # scikit-learn: batch_size = min(200, n_samples)
    nb = -(-n // bs)
    H = out.hidden
    # All weights of a map in one row (W1 | b1 | W2 | b2) so Adam is a few ops on one tensor.
    sizes = (N_IN * H, H, H * N_OUT, N_OUT)
    cuts = np.cumsum((0,) + sizes)
    P = torch.as_tensor(np.hstack([out.W1.reshape(k, -1), out.b1, out.W2.reshape(k, -1), out.b2]), dtype=dtype).clone()
    is_weight = torch.zeros(P.shape[1], dtype=dtype)
    is_weight[cuts[0]:cuts[1]] = 1.0
    is_weight[cuts[2]:cuts[3]] = 1.0
    consts = _StepConsts(tuple(int(c) for c in cuts), H, is_weight, alpha, lr, b1c, b2c, eps)
    m_state = torch.zeros_like(P)
    v_state = torch.zeros_like(P)
    t = torch.zeros(k, dtype=dtype)  # Adam steps per map (a fresh optimiser each fit, as scikit-learn)
    best = out.best_loss.astype(float).copy()
    noimp = out.no_improvement.copy()
    n_iter = out.n_iter.copy()
    active = np.ones(k, bool)
    curves: list[list[float]] = [[] for _ in range(k)]
    epochs = np.zeros(k, np.int64)
    iterations = 0
    bmax = int(bs.max())
    for epoch in range(max_epochs):
        act = np.flatnonzero(active)
        if act.size == 0:
            break
        ka = act.size
        # Only maps still training take part: a stopped map costs nothing from here on.
        if ka < k:
            act_t = torch.as_tensor(act)
            Pa, ma, va, ta = P[act_t], m_state[act_t], v_state[act_t], t[act_t]
        else:
            Pa, ma, va, ta = P, m_state, v_state, t
        na = n[act]
        nb_max = int(nb[act].max())
        # Map k's batches are consecutive runs of bs_k samples of its permutation; since
        # bs_k = min(batch_size, n_k), every map's batch j lies in slot j of width bmax.
        # Slots past a map's data are padding: they point at row 0 and are masked out.
        order = np.empty((ka, nb_max * bmax), np.int64)
        for a, i in enumerate(act):
            order[a, : n[i]] = rngs[i].permutation(n[i]) + offsets[i]
            order[a, n[i]:] = 0
        order_t = torch.from_numpy(order)
        size_np = np.clip(na[None, :] - np.arange(nb_max)[:, None] * bmax, 0, bmax)  # (nb, Ka) valid per slot
        step_t = torch.as_tensor(size_np > 0, dtype=dtype)
        inv_t = torch.as_tensor(1.0 / np.maximum(size_np, 1), dtype=dtype)
        partial = (size_np < bmax).any(axis=1)
        full_mask = torch.ones(ka, bmax, dtype=dtype)
        slot = torch.arange(bmax)
        acc_sq = torch.zeros(ka, dtype=dtype)  # sum over batches of squared error
        acc_l2 = torch.zeros(ka, dtype=dtype)  # sum over batches of L2 term * batch size
        for j in range(nb_max):
            idx = order_t[:, j * bmax : (j + 1) * bmax].reshape(-1)
            xy = torch.index_select(XY, 0, idx).view(ka, bmax, N_IN + N_OUT)
            mask = (slot[None, :] < torch.from_numpy(size_np[j])[:, None]).to(dtype) if partial[j] else full_mask
            sq, l2 = _adam_step(Pa, ma, va, ta, xy, mask, step_t[j], inv_t[j], consts)
            acc_sq += sq
            acc_l2 += l2
            iterations += 1
        if ka < k:
            P[act_t], m_state[act_t], v_state[act_t], t[act_t] = Pa, ma, va, ta
        # scikit-learn's epoch loss: sum over batches of (batch loss * batch size) / n_samples,
        # with batch loss = mean squared error / 2 + 0.5 * alpha * ||W||^2 / batch size.
        epoch_loss = (acc_sq.numpy().astype(float) / (2 * N_OUT) + acc_l2.numpy().astype(float)) / na
        for a, i in enumerate(act):
            L = float(epoch_loss[a])
            curves[i].append(L)
            epochs[i] += 1
            n_iter[i] += 1
            noimp[i] = noimp[i] + 1 if L > best[i] - tol else 0
            best[i] = min(best[i], L)
            if noimp[i] > patience or not np.isfinite(L):
                active[i] = False
        if progress is not None:
            progress(epoch + 1, max_epochs)
    dt_np = out.W1.dtype
    Pn = P.numpy().astype(dt_np)
    out.W1 = Pn[:, cuts[0]:cuts[1]].reshape(k, N_IN, H).copy()
    out.b1 = Pn[:, cuts[1]:cuts[2]].copy()
    out.W2 = Pn[:, cuts[2]:cuts[3]].reshape(k, H, N_OUT).copy()
    out.b2 = Pn[:, cuts[3]:cuts[4]].copy()
    out.best_loss, out.no_improvement, out.n_iter = best, noimp, n_iter
    bad = [i for i, c in enumerate(curves) if c and not np.isfinite(c[-1])]
    if bad:
        raise FloatingPointError(f"map training diverged (non-finite loss) for maps {bad}")
    return TrainResult(out, [np.asarray(c) for c in curves], epochs, iterations)
