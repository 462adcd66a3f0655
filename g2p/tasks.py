"""Reference trajectories: a registry of tasks, each returning desired joint angles.

A task is a function `(rng, dt, **params) -> q` with q of shape (N, 2) in rad (hip, knee).
Register new ones with `@register("name")`; `load(name, rng=..., dt=..., **params)` builds one.
The pipeline reads `experiment.<name>.task` and `task_params` from conf/ and calls `load`.
`length(name, dt=..., rng=..., **params)` is a run's number of samples, the one place the
pipeline asks it (sizing jobs, validating delays): from the task's own `length=` function when
it registered one (no reference built), else by building the reference. `extent(name, **params)`
bounds the desired angles the same way, from the task's `extent=` function (the config's
validation refuses a task asking for angles beyond the plant's joint range).
"""

from __future__ import annotations

import json
import typing
from collections.abc import Callable

import numpy as np

TaskFn = Callable[..., np.ndarray]
LengthFn = Callable[..., int]
# (the parameter that sets it, joint 0 hip / 1 knee, lowest, highest desired angle in rad)
Extent = tuple[str, int, float, float]
ExtentFn = Callable[..., list[Extent]]
_REGISTRY: dict[str, TaskFn] = {}
_LENGTHS: dict[str, LengthFn] = {}
_EXTENTS: dict[str, ExtentFn] = {}


def register(name: str, length: LengthFn | None = None, extent: ExtentFn | None = None) -> Callable[[TaskFn], TaskFn]:
    """Decorator: make a trajectory function available to `load` and the pipeline.

    `length(dt=..., **params) -> int`, optional: the number of samples the task returns for these
    parameters, computed without building it (a test checks it against the built reference).
    `extent(**params) -> [(param, joint, low, high), ...]`, optional: bounds of the desired angles
    of every reference these parameters can give, each with the parameter that sets it (a test
    checks the built references lie within them)."""

    def wrap(fn: TaskFn) -> TaskFn:
        taken = _REGISTRY.get(name)
        if taken is not None and taken is not fn:
            raise ValueError(f"task {name!r} ({fn.__module__}.{fn.__qualname__}) is already registered, by "
                             f"{taken.__module__}.{taken.__qualname__}; allowed: a name no other task has "
                             f"(taken: {list(names())})")
        _REGISTRY[name] = fn
        if length is not None:
            _LENGTHS[name] = length
        if extent is not None:
            _EXTENTS[name] = extent
        return fn

    return wrap


def has_extent(name: str) -> bool:
    """Whether task `name` registered an `extent` function."""
    return name in _EXTENTS


def extent(name: str, **params) -> list[Extent] | None:
    """Bounds of task `name`'s desired angles for `params` (`register`'s `extent`), or None when
    the task registered none (the validation then measures the references it builds)."""
    return _EXTENTS[name](**params) if name in _EXTENTS else None


def names() -> tuple[str, ...]:
    return tuple(sorted(_REGISTRY))


def hints(name: str) -> dict[str, typing.Any]:
    """Task `name`'s resolved parameter annotations ({} where they cannot be resolved: a task
    module's forward references, say, or an unknown name)."""
    try:
        return typing.get_type_hints(_REGISTRY[name])
    except Exception:
        return {}


def builtin(name: str) -> bool:
    """True for a task this module defines; False for one a task module registered (or an unknown name)."""
    return name in _REGISTRY and _REGISTRY[name].__module__ == __name__


# References of tasks of one's own already built in this process, once `keep_built` is called:
# (task, dt, params, generator state) -> (angles, the generator's state after the build).
_BUILT: dict[tuple, tuple[np.ndarray, dict]] | None = None


def keep_built() -> None:
    """From now on this process builds each reference of a task of one's own once: the config check
    and the job sizing of one config load ask for every trial's reference several times (range,
    run length, shards), which for a slow task multiplied its cost before any job. A later call
    with the same task, dt, parameters and generator state gets a copy and leaves the generator as
    the build did. Built-in tasks are cheap and are never kept; jobs do not call this."""
    global _BUILT
    if _BUILT is None:
        _BUILT = {}


def load(name: str, *, rng: np.random.Generator, dt: float, **params) -> np.ndarray:
    """Desired angles (N, 2) of task `name`; raises on an unknown name or a non-finite result."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown task {name!r}; registered tasks: {list(names())}")
    key = None
    if _BUILT is not None and not builtin(name):
        key = (name, float(dt), json.dumps(params, sort_keys=True, default=repr), repr(rng.bit_generator.state))
        if key in _BUILT:
            q, state = _BUILT[key]
            rng.bit_generator.state = state
            return q.copy()
    q = _checked(name, _REGISTRY[name](rng=rng, dt=dt, **params))
    if key is not None:
        _BUILT[key] = (q.copy(), rng.bit_generator.state)
    return q


def _checked(name: str, out: typing.Any) -> np.ndarray:
    """A task's output as (N, 2) finite angles, or the ValueError naming what is wrong."""
    q = np.asarray(out, dtype=float)
    if q.ndim != 2 or q.shape[1] != 2:
        raise ValueError(f"task {name!r} returned shape {q.shape}; expected (N, 2)")
    bad = ~np.isfinite(q)
    if bad.any():
        from g2p.plant.model import JOINTS

        i, j = np.argwhere(bad)[0]
        raise ValueError(f"task {name!r} returned non-finite angles: {int(bad.any(1).sum())} of its {q.shape[0]} "
                         f"samples, the first {q[i, j]} at sample {i} ({JOINTS[j]})")
    return q


def length(name: str, *, dt: float, rng: np.random.Generator | None = None, **params) -> int:
    """Samples of task `name`'s reference for `params`: its registered length function, or the
    built reference's (then `rng` is the trial's generator, as for `load`)."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown task {name!r}; registered tasks: {list(names())}")
    if name in _LENGTHS:
        return int(_LENGTHS[name](dt=dt, **params))
    if rng is None:
        raise ValueError(f"task {name!r} registered no length function: its length needs the trial's rng to build it")
    return load(name, rng=rng, dt=dt, **params).shape[0]


def samples_per_side(period: float, dt: float, n_features: int) -> int:
    """L = round((T / n_features) / dt), checked to be sampleable (at least 2)."""
    L = int(round((period / n_features) / dt))
    if L < 2:
        raise ValueError(
            f"cycle period {period} s is too short to sample with n_features={n_features}: it gives {L} samples per "
            f"side at dt={dt}; need a period of at least {2 * n_features * dt:g} s, or n_features at most "
            f"{max(int(period / (2 * dt)), 1)}"
        )
    return L


def moving_average_filtfilt(x: np.ndarray, L: int) -> np.ndarray:
    """x (M, k) smoothed forward and backward along axis 0 by an L-sample moving average: the
    zero-phase filter of `scipy.signal.filtfilt(np.ones(L) / L, [1.0], x, axis=0)` (odd extension
    by 3 L samples at both ends, each pass started at the steady state of its first sample), on the
    same numpy primitives, so it gives scipy's bits (tested) without importing scipy.signal, which
    takes about a second of every job that builds a cyclical task."""
    x = np.asarray(x, dtype=float)
    edge = 3 * L
    if x.ndim != 2 or L < 2 or x.shape[0] <= edge:
        raise ValueError(f"moving_average_filtfilt: need x of shape (M, k) with M > 3 L = {edge} and L >= 2, "
                         f"got shape {x.shape}, L={L}")
    b = np.ones(L) / L
    ext = np.concatenate((2 * x[:1] - x[edge:0:-1], x, 2 * x[-1:] - x[-2 : -(edge + 2) : -1]), axis=0)
    # The initial state of a pass: the step response's steady state z, (I - S) z = b[1:] with S the
    # shift (ones above the diagonal): the FIR's (I - companion(a)^T) z = b[1:] - a[1:] b[0] for
    # a = (1, 0, ..., 0), the same values solved by the same LAPACK call.
    z = np.linalg.solve(np.eye(L - 1) - np.eye(L - 1, k=1), b[1:]).reshape(L - 1, 1)

    def one_pass(sig: np.ndarray, z0: np.ndarray) -> np.ndarray:
        out = np.apply_along_axis(lambda col: np.convolve(b, col), 0, sig)
        out[: L - 1] += z0
        return out[: out.shape[0] - L + 1]

    y = one_pass(ext, z * ext[:1])
    y = one_pass(y[::-1], z * y[-1:])[::-1]
    return y[edge:-edge]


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
    smooth = moving_average_filtfilt(tiled, L)
    m = cycle.shape[0]
    return smooth[m : 2 * m - 1]  # n*L - 1 samples: one period of the smoothed, seamless cycle


def _cyclical_length(*, dt: float, period: float, cycles: int, n_features: int, features: str | list[float],
                     **_) -> int:
    n = int(n_features) if isinstance(features, str) else len(features)
    return (n * samples_per_side(float(period), dt, n) - 1) * int(cycles)


def _cyclical_extent(*, features: str | list[float], hip_amplitude: float, knee_amplitude: float, **_) -> list[Extent]:
    # hip = f sin(theta) A_hip, knee = -(1 - f cos(theta)) / 2 A_knee, f in [0, 1] (random: up to 1)
    top = 1.0 if isinstance(features, str) else float(max(features, default=0.0))
    h, k = abs(float(hip_amplitude)) * top, abs(float(knee_amplitude))
    return [("hip_amplitude", 0, -h, h), ("knee_amplitude", 1, -k * (1.0 + top) / 2.0, -k * (1.0 - top) / 2.0)]


@register("cyclical", length=_cyclical_length, extent=_cyclical_extent)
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


def _hold_steps(hold: float, dt: float) -> int:
    n_hold = int(round(float(hold) / dt))
    if n_hold < 1:
        raise ValueError(f"hold {hold} s is shorter than one step; allowed: hold >= dt={dt} s")
    return n_hold


def _p2p_length(*, dt: float, n_targets: int, hold: float, **_) -> int:
    return int(n_targets) * _hold_steps(hold, dt)


def _p2p_extent(*, hip_range: list[float], knee_range: list[float], **_) -> list[Extent]:
    return [("hip_range", 0, float(min(hip_range)), float(max(hip_range))),
            ("knee_range", 1, float(min(knee_range)), float(max(knee_range)))]


@register("point_to_point", length=_p2p_length, extent=_p2p_extent)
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
    n_hold = _hold_steps(hold, dt)
    if n_targets < 1:
        raise ValueError(f"need n_targets >= 1, got {n_targets}")
    hip = rng.uniform(hip_range[0], hip_range[1], n_targets)
    knee = rng.uniform(knee_range[0], knee_range[1], n_targets)
    return np.repeat(np.stack([hip, knee], axis=1), n_hold, axis=0)


def _phase_steps(phases: list[dict], dt: float) -> list[int]:
    steps = [int(round(float(ph["duration"]) / dt)) for ph in phases]
    if not steps or min(steps) < 1:
        short = min((float(ph["duration"]) for ph in phases), default=None)
        raise ValueError(f"a phase of {short} s is shorter than one step; allowed: at least one phase, "
                         f"durations >= dt={dt} s")
    return steps


def _posture_length(*, dt: float, phases: list[dict], **_) -> int:
    return sum(_phase_steps(phases, dt))


def _posture_extent(*, phases: list[dict], **_) -> list[Extent]:
    return [(f"phases.{i}.angles.{j}", j, float(a), float(a)) for i, ph in enumerate(phases) for j, a in enumerate(ph["angles"])]


@register("posture", length=_posture_length, extent=_posture_extent)
def posture(*, rng: np.random.Generator, dt: float, phases: list[dict]) -> np.ndarray:
    """Piecewise-constant postures: each phase holds `angles` (hip, knee) for `duration` s."""
    del rng  # deterministic task
    steps = _phase_steps(phases, dt)
    return np.vstack([np.tile(np.asarray(ph["angles"], dtype=float), (n, 1)) for ph, n in zip(phases, steps)])
