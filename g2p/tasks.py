"""Reference trajectories: a registry of tasks, each returning desired joint angles.

A task is a function `(rng, dt, **params) -> q` with q of shape (N, 2) in rad (hip, knee).
Register new ones with `@register("name")`; `load(name, rng=..., dt=..., **params)` builds one.
The pipeline reads `experiment.<name>.task` and `task_params` from conf/ and calls `load`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.signal import filtfilt

TaskFn = Callable[..., np.ndarray]
_REGISTRY: dict[str, TaskFn] = {}


def register(name: str) -> Callable[[TaskFn], TaskFn]:
    """Decorator: make a trajectory function available to `load` and the pipeline."""

    def wrap(fn: TaskFn) -> TaskFn:
        if name in _REGISTRY and _REGISTRY[name] is not fn:
            raise ValueError(f"task {name!r} is already registered")
        _REGISTRY[name] = fn
        return fn

    return wrap


def names() -> tuple[str, ...]:
    return tuple(sorted(_REGISTRY))


def load(name: str, *, rng: np.random.Generator, dt: float, **params) -> np.ndarray:
    """Desired angles (N, 2) of task `name`; raises on an unknown name or a non-finite result."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown task {name!r}; registered tasks: {list(names())}")
    q = np.asarray(_REGISTRY[name](rng=rng, dt=dt, **params), dtype=float)
    if q.ndim != 2 or q.shape[1] != 2:
        raise ValueError(f"task {name!r} returned shape {q.shape}; expected (N, 2)")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"task {name!r} returned non-finite angles")
    return q


def samples_per_side(period: float, dt: float, n_features: int) -> int:
    """L = round((T / n_features) / dt), checked to be sampleable (at least 2)."""
    L = int(round((period / n_features) / dt))
    if L < 2:
        raise ValueError(
            f"cycle period {period} s is too short to sample: it gives {L} samples per side "
            f"at dt={dt}; need a period of at least {2 * n_features * dt:g} s"
        )
    return L


def cycle_from_features(
    features: np.ndarray, period: float, dt: float, hip_amplitude: float, knee_amplitude: float
) -> np.ndarray:
    """One smooth closed cycle (10*L - 1, 2) from spoke features f_i in [0, 1]."""
    f = np.asarray(features, dtype=float)
    n = f.size
    if f.ndim != 1 or n < 3 or np.any(~np.isfinite(f)) or np.any((f < 0) | (f > 1)):
        raise ValueError(f"features must be a 1-D array of >= 3 values in [0, 1], got {f!r}")
    L = samples_per_side(period, dt, n)
    theta = np.linspace(0.0, 2 * np.pi * n / (n + 1), n)
    hip = f * np.sin(theta) * hip_amplitude
    knee = -((1.0 - f * np.cos(theta)) / 2.0) * knee_amplitude
    vertices = np.stack([hip, knee], axis=1)
    closed = np.vstack([vertices, vertices[:1]])
    # Each side with both its end points: the closed path has n*L samples and ends where it began.
    cycle = np.vstack([np.linspace(closed[i], closed[i + 1], L) for i in range(n)])
    # Three copies end to end, the first two without their last sample (it repeats the next
    # copy's first), so no sample is skipped where cycles join.
    tiled = np.vstack([cycle[:-1], cycle[:-1], cycle])
    smooth = filtfilt(np.ones(L) / L, [1.0], tiled, axis=0)
    m = cycle.shape[0]
    return smooth[m : 2 * m - 1]  # n*L - 1 samples: one period of the smoothed, seamless cycle


@register("cyclical")
def cyclical(
    *,
    rng: np.random.Generator,
    dt: float,
    period: float,
    cycles: int,
    n_features: int,
    features: str | list[float],
    hip_amplitude: float,
    knee_amplitude: float,
) -> np.ndarray:
    """A cycle from 10 spoke features repeated `cycles` times; features "random" draws U(0, 1)."""
    if isinstance(features, str):
        if features == "random":
            f = rng.uniform(0.0, 1.0, n_features)
        elif features == "ones":
            f = np.ones(n_features)
        else:
            raise ValueError(f"features must be 'random', 'ones' or a list, got {features!r}")
    else:
        f = np.asarray(features, dtype=float)
    if cycles < 1:
        raise ValueError(f"cycles must be >= 1, got {cycles}")
    cycle = cycle_from_features(f, period, dt, hip_amplitude, knee_amplitude)
    return np.tile(cycle, (int(cycles), 1))


@register("point_to_point")
def point_to_point(
    *,
    rng: np.random.Generator,
    dt: float,
    n_targets: int,
    hold: float,
    hip_range: list[float],
    knee_range: list[float],
) -> np.ndarray:
    """`n_targets` random postures, each held `hold` seconds as a step."""
    n_hold = int(round(hold / dt))
    if n_targets < 1 or n_hold < 1:
        raise ValueError(f"need n_targets >= 1 and hold >= dt; got {n_targets}, {hold}")
    hip = rng.uniform(hip_range[0], hip_range[1], n_targets)
    knee = rng.uniform(knee_range[0], knee_range[1], n_targets)
    return np.repeat(np.stack([hip, knee], axis=1), n_hold, axis=0)


@register("posture")
def posture(*, rng: np.random.Generator, dt: float, phases: list[dict]) -> np.ndarray:
    """Piecewise-constant postures: each phase holds `angles` (hip, knee) for `duration` s."""
    del rng  # deterministic task
    parts = []
    for phase in phases:
        n = int(round(float(phase["duration"]) / dt))
        if n < 1:
            raise ValueError(f"posture phase duration must be >= dt, got {phase['duration']}")
        parts.append(np.tile(np.asarray(phase["angles"], dtype=float), (n, 1)))
    return np.vstack(parts)
