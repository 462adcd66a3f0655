"""Bootstrap intervals: one level (scipy.stats.bootstrap) and crossed two-way (learners × tasks).

One-level intervals resample units (tasks, or learners of a nested design) with
`scipy.stats.bootstrap(method="percentile")`; paired samples are resampled with one set of
indices. Moving from the former hand-written resampler to scipy changed the draws, so these
intervals moved slightly (by Monte-Carlo noise) against the earlier reports.

`crossed_bootstrap` is the one hand-written bootstrap: a study in which every learner (map) ran
the same tasks is a crossed learners × tasks design. Each resample draws learners and tasks
independently with replacement, and one task draw is shared by every resampled learner (the
"pigeonhole" bootstrap of Owen 2007). Resampling tasks within each learner would treat the
shared task effect as independent and give too narrow an interval.

Statistics are vectorised: `stat(*arrays, axis=-1)` reduces the last (cell) axis and must
ignore NaN cells (a diverged or missing run); `nanmean` below does.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

METHOD = "percentile"
# A bootstrap over fewer units has no spread to speak of.
MIN_BOOT = 2

Interval = tuple[float, float]
Stat = Callable[..., np.ndarray | float]


def nanmean(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """Mean of the finite entries along `axis`; NaN where there are none (no warning)."""
    x = np.asarray(x, dtype=float)
    ok = np.isfinite(x)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(ok, x, 0.0).sum(axis=axis) / ok.sum(axis=axis)


def mean_diff(a: np.ndarray, b: np.ndarray, axis: int = -1) -> np.ndarray:
    """Mean of the paired differences a - b (NaN cells left out)."""
    return nanmean(np.asarray(a, float) - np.asarray(b, float), axis)


def diff_of_means(a: np.ndarray, b: np.ndarray, axis: int = -1) -> np.ndarray:
    """mean(a) - mean(b), each over its own finite cells."""
    return nanmean(a, axis) - nanmean(b, axis)


def nansd(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """Sample sd (ddof=1) of the finite entries along `axis`; NaN below two (no warning)."""
    x = np.asarray(x, dtype=float)
    ok = np.isfinite(x)
    n = ok.sum(axis=axis, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        dev = np.where(ok, x - np.where(ok, x, 0.0).sum(axis=axis, keepdims=True) / n, 0.0)
        return np.sqrt((dev * dev).sum(axis=axis) / (np.squeeze(n, axis) - 1.0)) * np.where(
            np.squeeze(n, axis) > 1, 1.0, np.nan)


def diff_of_sds(a: np.ndarray, b: np.ndarray, axis: int = -1) -> np.ndarray:
    """sd(a) - sd(b), each the sample sd of its own finite cells."""
    return nansd(a, axis) - nansd(b, axis)


def ratio_of_means(a: np.ndarray, b: np.ndarray, axis: int = -1) -> np.ndarray:
    """mean(a) / mean(b); NaN where mean(b) is 0."""
    mb = nanmean(b, axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(mb != 0, nanmean(a, axis) / np.where(mb != 0, mb, 1.0), np.nan)


def _percentiles(values: np.ndarray, level: float) -> Interval | None:
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return None
    tail = (1.0 - level) / 2.0
    lo, hi = np.quantile(values, [tail, 1.0 - tail])
    return float(lo), float(hi)


def batch_size(per_resample: int, n_boot: int, max_values: int | None) -> int | None:
    """Resamples per batch so that at most `max_values` resampled values are held at once; None
    (all in one call) when they fit, or without a bound."""
    if max_values is None or int(n_boot) * per_resample <= max_values:
        return None
    return max(1, int(max_values) // per_resample)


def one_level(samples: Sequence[np.ndarray], stat: Stat, n_boot: int, level: float, rng: np.random.Generator,
              paired: bool = True, max_values: int | None = None) -> Interval | None:
    """Percentile interval of `stat(*samples)` from scipy.stats.bootstrap over the samples' units.

    Paired samples (equal lengths, entry i of each the same unit) share one set of indices;
    unpaired samples are resampled independently. None when a sample has fewer than MIN_BOOT
    units or the interval is not finite. At most `max_values` resampled values are held at
    once (scipy's `batch`; None: every resample in one call, as below that size).
    """
    samples = tuple(np.asarray(s, dtype=float) for s in samples)
    if any(s.ndim != 1 for s in samples):
        raise ValueError(f"one_level needs 1-D samples, got shapes {[s.shape for s in samples]}")
    if any(s.size < MIN_BOOT for s in samples):
        return None
    if paired and len({s.size for s in samples}) != 1:
        raise ValueError(f"paired samples must have equal lengths, got {[s.size for s in samples]}")
    from scipy import stats as sps  # lazily: the workflow's parse imports this module

    batch = batch_size(sum(s.size for s in samples), n_boot, max_values)
    res = sps.bootstrap(samples, stat, n_resamples=int(n_boot), confidence_level=float(level), method=METHOD,
                        paired=paired and len(samples) > 1, vectorized=True, axis=-1, rng=rng, batch=batch)
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    return (lo, hi) if np.isfinite(lo) and np.isfinite(hi) else None


def one_level_rows(n: int, stat_rows: Callable[[np.ndarray], np.ndarray], n_boot: int, level: float,
                   rng: np.random.Generator) -> Interval | None:
    """Percentile interval of a statistic of whole units (rows), e.g. a curve over refinements.

    `stat_rows(idx)` gets resampled row indices of shape (batch, n) and returns (batch,) values;
    scipy.stats.bootstrap draws the indices.
    """
    if n < MIN_BOOT:
        return None
    from scipy import stats as sps

    res = sps.bootstrap((np.arange(n),), lambda i, axis=-1: stat_rows(np.atleast_2d(i)), n_resamples=int(n_boot),
                        confidence_level=float(level), method=METHOD, vectorized=True, axis=-1, rng=rng)
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    return (lo, hi) if np.isfinite(lo) and np.isfinite(hi) else None


def crossed_bootstrap(values: np.ndarray | Sequence[np.ndarray], stat: Stat, n_boot: int, level: float,
                      rng: np.random.Generator) -> Interval | None:
    """Percentile interval of `stat` over a crossed learners × tasks design.

    `values` is one array (learners, tasks) or several of that shape (e.g. OL and CL errors,
    resampled together); NaN marks a missing or diverged cell. Each resample draws learners
    and tasks independently with replacement; all resampled learners share the one task draw.
    `stat(*arrays, axis=-1)` gets arrays of shape (n_boot, learners * tasks). None with fewer
    than MIN_BOOT learners or tasks.
    """
    arrays = [np.asarray(values, dtype=float)] if isinstance(values, np.ndarray) else \
        [np.asarray(v, dtype=float) for v in values]
    shapes = {a.shape for a in arrays}
    if len(shapes) != 1 or arrays[0].ndim != 2:
        raise ValueError(f"crossed_bootstrap needs 2-D (learners, tasks) arrays of one shape, got {sorted(shapes)}")
    n_l, n_t = arrays[0].shape
    if n_l < MIN_BOOT or n_t < MIN_BOOT:
        return None
    li = rng.integers(0, n_l, size=(int(n_boot), n_l, 1))
    ti = rng.integers(0, n_t, size=(int(n_boot), 1, n_t))
    drawn = [a[li, ti].reshape(int(n_boot), n_l * n_t) for a in arrays]
    return _percentiles(stat(*drawn, axis=-1), level)


def crossed_point(values: np.ndarray | Sequence[np.ndarray], stat: Stat) -> float:
    """`stat` of the whole (learners, tasks) arrays, the estimate `crossed_bootstrap` brackets."""
    arrays = [np.asarray(values, dtype=float)] if isinstance(values, np.ndarray) else \
        [np.asarray(v, dtype=float) for v in values]
    return float(stat(*(a.reshape(1, -1) for a in arrays), axis=-1)[0])
