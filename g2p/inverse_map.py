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
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import torch
from safetensors.numpy import load_file, save_file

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

    def select(self, idx: Sequence[int] | np.ndarray) -> "MapBank":
        """A bank of the maps at `idx` (copies)."""
        idx = np.asarray(idx, dtype=int)
        return replace(self, **{a: getattr(self, a)[idx].copy() for a in _ARRAYS}, meta=dict(self.meta))

    @staticmethod
    def concat(banks: Sequence["MapBank"]) -> "MapBank":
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

    def save(self, path: str | Path) -> Path:
        """Write safetensors with the config and training state as JSON metadata."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".tmp")
        save_file({a: np.ascontiguousarray(getattr(self, a)) for a in _ARRAYS}, str(tmp),
                  metadata={"g2p": json.dumps(self.meta, sort_keys=True)})
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "MapBank":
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
    X = torch.as_tensor(np.concatenate([(x - out.x_mean[i]) / out.x_scale[i] for i, (x, _) in enumerate(datasets)]), dtype=dtype)
    Y = torch.as_tensor(np.concatenate([y for _, y in datasets]), dtype=dtype)
    bs = np.minimum(bs_cfg, n)  # scikit-learn: batch_size = min(200, n_samples)
    nb = -(-n // bs)
    H = out.hidden
    W1 = torch.as_tensor(out.W1, dtype=dtype).clone()
    B1 = torch.as_tensor(out.b1, dtype=dtype).clone()
    W2 = torch.as_tensor(out.W2, dtype=dtype).clone()
    B2 = torch.as_tensor(out.b2, dtype=dtype).clone()
    params = [W1, B1, W2, B2]
    m_state = [torch.zeros_like(p) for p in params]
    v_state = [torch.zeros_like(p) for p in params]
    t = torch.zeros(k, dtype=dtype)  # Adam steps per map (fresh optimiser each fit)
    best = out.best_loss.astype(float).copy()
    noimp = out.no_improvement.copy()
    n_iter = out.n_iter.copy()
    active = np.ones(k, bool)
    curves: list[list[float]] = [[] for _ in range(k)]
    epochs = np.zeros(k, np.int64)
    iterations = 0
    bmax = int(bs.max())
    for epoch in range(max_epochs):
        if not active.any():
            break
        nb_max = int(nb[active].max())
        # Padded per-map sample order: positions >= n_k are padding (masked out).
        order = np.zeros((k, nb_max * bmax), np.int64)
        valid = np.zeros((k, nb_max * bmax), bool)
        # Map k's batches are consecutive runs of bs_k samples of its permutation; since
        # bs_k = min(batch_size, n_k), every map's batch j lies in slot j of width bmax.
        for i in np.flatnonzero(active):
            order[i, : n[i]] = rngs[i].permutation(n[i]) + offsets[i]
            valid[i, : n[i]] = True
        order_t = torch.as_tensor(order)
        valid_t = torch.as_tensor(valid, dtype=dtype)
        acc_loss = torch.zeros(k, dtype=dtype)
        for j in range(nb_max):
            sl = slice(j * bmax, (j + 1) * bmax)
            mask = valid_t[:, sl]  # (K, b)
            size = mask.sum(1)  # (K,)
            step = torch.as_tensor(active & (j < nb), dtype=torch.bool) & (size > 0)
            sz = torch.clamp(size, min=1.0)
            idx = order_t[:, sl]
            xb, yb = X[idx], Y[idx]  # (K, b, 6), (K, b, 3)
            h = torch.sigmoid(torch.baddbmm(B1[:, None, :], xb, W1))
            p = torch.baddbmm(B2[:, None, :], h, W2)
            r = (p - yb) * mask[..., None]
            l2 = (W1 * W1).sum((1, 2)) + (W2 * W2).sum((1, 2))
            loss = (r * r).sum((1, 2)) / (sz * N_OUT) / 2 + 0.5 * alpha * l2 / sz
            acc_loss += torch.where(step, loss * size, torch.zeros_like(loss))
            inv = (1.0 / sz)[:, None, None]
            g_w2 = (torch.bmm(h.transpose(1, 2), r) + alpha * W2) * inv
            g_b2 = r.sum(1) * inv[:, 0]
            d1 = torch.bmm(r, W2.transpose(1, 2)) * h * (1 - h)
            g_w1 = (torch.bmm(xb.transpose(1, 2), d1) + alpha * W1) * inv
            g_b1 = d1.sum(1) * inv[:, 0]
            t = t + step.to(dtype)
            lr_t = lr * torch.sqrt(1 - b2c ** t) / (1 - b1c ** t).clamp(min=1e-300)
            for pi, (prm, g) in enumerate(zip(params, (g_w1, g_b1, g_w2, g_b2))):
                sh = (k,) + (1,) * (g.dim() - 1)
                st = step.view(sh)
                m_new = b1c * m_state[pi] + (1 - b1c) * g
                v_new = b2c * v_state[pi] + (1 - b2c) * g * g
                m_state[pi] = torch.where(st, m_new, m_state[pi])
                v_state[pi] = torch.where(st, v_new, v_state[pi])
                upd = lr_t.view(sh) * m_state[pi] / (torch.sqrt(v_state[pi]) + eps)
                prm -= torch.where(st, upd, torch.zeros_like(upd))
            iterations += 1
        epoch_loss = (acc_loss.numpy() / n)
        for i in np.flatnonzero(active):
            L = float(epoch_loss[i])
            curves[i].append(L)
            epochs[i] += 1
            n_iter[i] += 1
            noimp[i] = noimp[i] + 1 if L > best[i] - tol else 0
            best[i] = min(best[i], L)
            if noimp[i] > patience or not np.isfinite(L):
                active[i] = False
        if progress is not None:
            progress(epoch + 1, max_epochs)
    out.W1, out.b1, out.W2, out.b2 = (p.numpy().astype(out.W1.dtype) for p in params)
    out.best_loss, out.no_improvement, out.n_iter = best, noimp, n_iter
    bad = [i for i, c in enumerate(curves) if c and not np.isfinite(c[-1])]
    if bad:
        raise FloatingPointError(f"map training diverged (non-finite loss) for maps {bad}")
    return TrainResult(out, [np.asarray(c) for c in curves], epochs, iterations)
