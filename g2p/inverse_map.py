"""The G2P inverse map: kinematics row (6) -> activations (3), an MLP with one logistic layer.

`MapBank` holds K maps as stacked numpy arrays and their one forward pass (float64, numpy: the
control loop, open loop and recordings read it); `init_maps` initialises them as scikit-learn
does. Training them is `g2p.training` (torch), so a job that only runs maps never imports torch.

Saved as safetensors (arrays) with JSON metadata; no pickle.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from safetensors.numpy import load_file, save_file
from scipy.special import expit

from g2p.artifacts.parquet import corrupt, readable_as_others, temp_path

N_IN = 6
N_OUT = 3
META_KEY = "g2p"  # the one safetensors metadata entry: JSON {"meta": ..., DIGEST_KEY: ...}
DIGEST_KEY = "g2p.sha256"  # the array digests' key in it
_ARRAYS = ("W1", "b1", "W2", "b2", "x_mean", "x_scale", "x_min", "x_max", "best_loss", "no_improvement", "n_iter")


@dataclass
class MapBank:
    """K inverse maps. Shapes: W1 (K, 6, H), b1 (K, H), W2 (K, H, 3), b2 (K, 3),
    x_mean/x_scale (K, 6) input standardisation (0/1 when off); x_min/x_max (K, 6) the range of
    the inputs of the map's last fit (NaN before any: what the map has seen, so a run can tell
    when it asks the map to extrapolate); early-stopping state per map: best_loss (K,),
    no_improvement (K,), n_iter (K,) epochs run so far."""

    W1: np.ndarray
    b1: np.ndarray
    W2: np.ndarray
    b2: np.ndarray
    x_mean: np.ndarray
    x_scale: np.ndarray
    x_min: np.ndarray
    x_max: np.ndarray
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

    def assign(self, idx: Sequence[int] | np.ndarray, other: MapBank) -> None:
        """Put `other`'s maps (in order) at `idx` of this bank, in place."""
        idx = np.asarray(idx, dtype=int)
        for a in _ARRAYS:
            getattr(self, a)[idx] = getattr(other, a)

    @staticmethod
    def concat(banks: Sequence[MapBank]) -> MapBank:
        arrays = {a: np.concatenate([getattr(b, a) for b in banks]) for a in _ARRAYS}
        return MapBank(**arrays, meta=dict(banks[0].meta))

    def predict(self, x: np.ndarray, which: np.ndarray | None = None) -> np.ndarray:
        """Activations (unclipped) from kinematics rows, computed in float64 (`_forward`).

        x: (K, N, 6) with one map per leading index, or (B, 6) with `which` (B,) naming the map
        of each row. Returns (K, N, 3) or (B, 3), row for row what the closed loop computes.
        """
        x = self._finite_rows(x, "predict")
        if which is None:
            if x.ndim != 3 or x.shape[0] != self.k or x.shape[2] != N_IN:
                raise ValueError(f"x must have shape ({self.k}, N, {N_IN}), got {x.shape}")
            K, N = x.shape[:2]
            return self.rows_forward(np.repeat(np.arange(K), N))(x.reshape(K * N, N_IN)).reshape(K, N, N_OUT)
        which = np.asarray(which)
        if x.ndim != 2 or x.shape[1] != N_IN or which.shape != (x.shape[0],):
            raise ValueError(f"x must be (B, {N_IN}) with which (B,); got {x.shape}, {which.shape}")
        self._check_which(which, "predict")
        return self.rows_forward(which)(x)

    def predict_one(self, i: int, x: np.ndarray) -> np.ndarray:
        """Activations (N, 3), unclipped, of map `i` for kinematics rows x (N, 6): a whole open-loop run."""
        x = self._finite_rows(x, "predict_one")
        if x.ndim != 2 or x.shape[1] != N_IN:
            raise ValueError(f"x must have shape (N, {N_IN}), got {x.shape}")
        self._check_which(np.array([i]), "predict_one")
        idx = np.array([int(i)])
        mu, sc, W1, b1, W2, b2 = (a[0] for a in self._float64(idx))  # one map's weights, not one copy per row
        return _forward(x, None if self.unscaled(idx) else mu, sc, W1, b1, W2, b2)

    def rows_forward(self, which: np.ndarray) -> Callable[..., np.ndarray]:
        """A forward pass for batches of one row per map in `which` (B,): x (B, 6) -> (B, 3),
        written into `out` (B, 3) when given (the control loop's log row) instead of a new array.

        The weights are gathered once, so the control loop pays only two batched matmuls per step.
        """
        which = np.asarray(which, dtype=int)
        self._check_which(which, "rows_forward")
        mu, sc, W1, b1, W2, b2 = self._float64(which)
        identity = self.unscaled(which)  # the published, unstandardised case
        hidden = np.empty(b1.shape)  # reused by every call

        def forward(x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
            return _forward(x, None if identity else mu, sc, W1, b1, W2, b2, hidden, out)

        return forward

    def unscaled(self, idx: Sequence[int] | np.ndarray) -> bool:
        """Whether the maps at `idx` feed their inputs unscaled (x_mean 0, x_scale 1: the published case)."""
        return bool(np.all(self.x_mean[idx] == 0.0) and np.all(self.x_scale[idx] == 1.0))

    def _float64(self, idx: np.ndarray) -> tuple[np.ndarray, ...]:
        """x_mean, x_scale, W1, b1, W2, b2 of the maps at `idx`, as float64 (the one precision of
        the forward pass, whatever precision the maps were trained and stored in)."""
        return tuple(getattr(self, a)[idx].astype(np.float64) for a in ("x_mean", "x_scale", "W1", "b1", "W2", "b2"))

    def _finite_rows(self, x: np.ndarray, caller: str) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        if not np.all(np.isfinite(x)):
            bad = tuple(int(i) for i in np.argwhere(~np.isfinite(x))[0])
            raise ValueError(f"MapBank.{caller}: x holds a non-finite value at index {bad}; rows must be finite kinematics")
        return x

    def _check_which(self, which: np.ndarray, caller: str) -> None:
        if which.size and (not np.issubdtype(which.dtype, np.integer) or which.min() < 0 or which.max() >= self.k):
            raise ValueError(f"MapBank.{caller}: which must hold map indices in [0, {self.k - 1}], "
                             f"got values in [{which.min()}, {which.max()}]")

    def validate(self, source: str = "map bank") -> MapBank:
        """Raise ValueError naming `source` and the array unless every array has its shape
        (W1 (K, 6, H), W2 (K, H, 3), ...), the weights and input scaling are finite and
        x_scale > 0. Returns self."""
        K = self.W1.shape[0] if self.W1.ndim == 3 else -1
        H = self.W1.shape[2] if self.W1.ndim == 3 else -1
        shapes = {"W1": (K, N_IN, H), "b1": (K, H), "W2": (K, H, N_OUT), "b2": (K, N_OUT), "x_mean": (K, N_IN),
                  "x_scale": (K, N_IN), "x_min": (K, N_IN), "x_max": (K, N_IN), "best_loss": (K,), "no_improvement": (K,), "n_iter": (K,)}
        for a, shape in shapes.items():
            arr = getattr(self, a)
            if not isinstance(arr, np.ndarray) or arr.shape != shape:
                got = arr.shape if isinstance(arr, np.ndarray) else type(arr).__name__
                raise ValueError(f"{source}: array {a} has shape {got}; with W1 (K, {N_IN}, H) = {self.W1.shape} "
                                 f"it must be {shape}")
            kind = "iu" if a in ("no_improvement", "n_iter") else "f"
            if arr.dtype.kind not in kind:
                raise ValueError(f"{source}: array {a} has dtype {arr.dtype}; it must be {'integer' if kind == 'iu' else 'floating'}")
        for a in ("W1", "b1", "W2", "b2", "x_mean", "x_scale"):
            bad = np.argwhere(~np.isfinite(getattr(self, a)))
            if bad.size:
                raise ValueError(f"{source}: array {a} holds a non-finite value at index {tuple(int(i) for i in bad[0])}")
        bad = np.argwhere(self.x_scale <= 0)
        if bad.size:
            m, i = (int(v) for v in bad[0])
            raise ValueError(f"{source}: array x_scale must be > 0 everywhere; map {m}, input {i} is {self.x_scale[m, i]}")
        lo, hi = self.x_min, self.x_max
        if np.any(np.isnan(lo) != np.isnan(hi)) or np.any(lo > hi) or np.any(np.isinf(lo) | np.isinf(hi)):
            raise ValueError(f"{source}: array x_min and x_max must be finite with x_min <= x_max, or NaN together "
                             "(a map not fitted yet)")
        if np.any(self.best_loss != self.best_loss) or np.any(self.no_improvement < 0) or np.any(self.n_iter < 0):
            raise ValueError(f"{source}: best_loss must not be NaN and no_improvement, n_iter must be >= 0")
        return self

    def save(self, path: str | Path) -> Path:
        """Write safetensors with the config and training state as JSON metadata, and a SHA-256
        of every array and of that metadata (checked by `load`). Both go in one metadata entry
        (`META_KEY`): safetensors writes its metadata map in no fixed order, so one entry is what
        makes the same bank the same bytes."""
        path = Path(path)
        self.validate(f"map bank to be saved as {path}")
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = temp_path(path)
        arrays = {a: np.ascontiguousarray(getattr(self, a)) for a in _ARRAYS}
        meta = json.dumps(self.meta, sort_keys=True)
        entry = {"meta": self.meta, DIGEST_KEY: _digests(arrays, meta)}
        save_file(arrays, str(tmp), metadata={META_KEY: json.dumps(entry, sort_keys=True)})
        readable_as_others(tmp)
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> MapBank:
        """Read a bank written by `save`, checking every array's digest, shape and values; a damaged
        file raises `CorruptArtifactError` naming it and the array."""
        from safetensors import safe_open

        if not Path(path).is_file():
            raise FileNotFoundError(f"{path}: no such map file")
        try:
            arrays = load_file(str(path))
            with safe_open(str(path), framework="numpy") as f:
                header = f.metadata() or {}
            entry = json.loads(header.get(META_KEY, "{}"))
            if DIGEST_KEY in header or not (isinstance(entry, dict) and set(entry) == {"meta", DIGEST_KEY}):
                # written before the one entry: the metadata and the digests as two entries
                meta_json, stored = header.get(META_KEY, "{}"), json.loads(header.get(DIGEST_KEY, "null"))
                meta = json.loads(meta_json)
            else:
                meta, stored = entry["meta"], entry[DIGEST_KEY]
                meta_json = json.dumps(meta, sort_keys=True)
        except Exception as exc:  # safetensors raises its own error types for a damaged header
            raise corrupt(path, f"it cannot be read as safetensors ({type(exc).__name__}: {exc})") from exc
        missing = [a for a in _ARRAYS if a not in arrays]
        if missing:
            raise corrupt(path, f"it is not a g2p map bank: it lacks the arrays {missing} (has {sorted(arrays)})")
        if not isinstance(stored, dict):
            raise corrupt(path, f"it has no {DIGEST_KEY} array digests")
        for name, digest in _digests(arrays, meta_json).items():
            if stored.get(name) != digest:
                raise corrupt(path, f"array {name} differs from its stored SHA-256" if name in arrays
                              else "its g2p metadata differs from its stored SHA-256")
        bank = cls(**{a: arrays[a] for a in _ARRAYS}, meta=meta)
        try:
            return bank.validate(str(path))
        except ValueError as exc:
            raise corrupt(path, str(exc).removeprefix(f"{path}: ")) from exc


def _digests(arrays: Mapping[str, np.ndarray], meta_json: str) -> dict[str, str]:
    """SHA-256 of each array (dtype, shape and bytes) and of the metadata JSON (key "g2p")."""
    out = {}
    for a in _ARRAYS:
        if a in arrays:
            arr = np.ascontiguousarray(arrays[a])
            h = hashlib.sha256(f"{arr.dtype.str}{arr.shape}".encode())
            h.update(arr.tobytes())
            out[a] = h.hexdigest()
    out["g2p"] = hashlib.sha256(meta_json.encode()).hexdigest()
    return out


def _forward(x: np.ndarray, mu: np.ndarray | None, sc: np.ndarray, W1: np.ndarray, b1: np.ndarray, W2: np.ndarray,
             b2: np.ndarray, hidden: np.ndarray | None = None, out: np.ndarray | None = None) -> np.ndarray:
    """The maps' forward pass, the only one (open loop, closed loop, recordings), in float64: one
    map per row (x (B, 6), W1 (B, 6, H), ...) or one map for every row (W1 (6, H), ...),
    standardised (skipped when `mu` is None), logistic hidden layer, linear output; the hidden
    layer and output go to the buffers `hidden` (B, H) and `out` (B, 3) when given. The two
    weight layouts give the same bits (`_dot`)."""
    xs = x if mu is None else (x - mu) / sc
    h = _dot(xs, W1, hidden)
    h += b1
    expit(h, out=h)
    o = _dot(h, W2, out)
    o += b2
    return o


def _dot(x: np.ndarray, W: np.ndarray, out: np.ndarray | None) -> np.ndarray:
    """x (B, I) times each row's weights W (B, I, J), or one matrix W (I, J) for every row.

    einsum over per-row weights (numpy's batched matmul is slow for many 6x15 matrices). One
    matrix (an open-loop run) goes through the same einsum on a broadcast view of it, not a copy
    per row, so both layouts take numpy's one kernel and round alike, bit for bit (a BLAS matmul
    would not: it sums in its own order, and a sum written out in numpy would differ where einsum
    fuses a multiply-add or sums in SIMD lanes);
    `test_one_forward_pass_in_float64_for_open_and_closed_loop` holds them equal."""
    if W.ndim == 2:
        W = np.broadcast_to(W, (x.shape[0], *W.shape))
    return np.einsum("bi,bih->bh", x, W, out=out)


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
        x_min=np.full((k, N_IN), np.nan),
        x_max=np.full((k, N_IN), np.nan),
        best_loss=np.full(k, np.inf),
        no_improvement=np.zeros(k, np.int64),
        n_iter=np.zeros(k, np.int64),
    )
