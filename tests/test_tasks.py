"""Reference trajectories (shared/spec/experiments.md, "Reference trajectories") and kinematics."""

from __future__ import annotations

import numpy as np
import pytest

from g2p import tasks
from g2p.kinematics import KINEMATICS_COLUMNS, angles_of, kinematics, velocities_of

DT = 0.005
HIP_MAX, KNEE_MIN = np.pi / 3, -np.pi / 2


def task_params(cfg: dict, name: str) -> dict:
    return dict(cfg["task"][name])


def circular_reference_cycle(f: np.ndarray, L: int) -> np.ndarray:
    """The cyclical task written independently of g2p.tasks (shared/spec/experiments.md): each
    side of the closed polygon sampled with L points including both end points, the path made
    periodic with period 10 L - 1 (its last point is its first), and smoothed by a forward and a
    backward moving average of length L. Far from the ends that is a circular convolution with the
    triangle (L - |k|) / L^2; the spec keeps samples m .. 2m - 2 (m = 10 L) of the tiled signal,
    i.e. the period starting one sample after the polygon's first vertex."""
    n = f.size
    # linspace(0, 2 pi n / (n + 1), n): the n spokes end one (n+1)-th short of a full turn.
    theta = np.arange(n) * (2 * np.pi * n / (n + 1)) / (n - 1)
    verts = np.column_stack([f * np.sin(theta) * HIP_MAX, -((1 - f * np.cos(theta)) / 2) * (np.pi / 2)])
    nxt = np.roll(verts, -1, axis=0)
    frac = np.arange(L)[:, None] / (L - 1)
    path = np.vstack([verts[i] + (nxt[i] - verts[i]) * frac for i in range(n)])
    per = path[:-1]  # one period: 10 L - 1 samples
    smooth = np.zeros_like(per)
    for k in range(-(L - 1), L):
        smooth += (L - abs(k)) / L**2 * np.roll(per, -k, axis=0)
    return np.roll(smooth, -1, axis=0)


def test_registry_holds_the_three_tasks():
    # Other modules may register more (config key task_modules); these three are the paper's.
    assert {"cyclical", "point_to_point", "posture"} <= set(tasks.names())
    assert list(tasks.names()) == sorted(tasks.names())


@pytest.mark.parametrize("name", tasks.names())
def test_every_task_is_seeded_finite_and_in_range(cfg, name):
    params = task_params(cfg, name)
    a = tasks.load(name, rng=np.random.default_rng(11), dt=DT, **params)
    b = tasks.load(name, rng=np.random.default_rng(11), dt=DT, **params)
    np.testing.assert_array_equal(a, b)
    assert a.ndim == 2 and a.shape[1] == 2 and a.shape[0] > 100
    assert np.all(np.isfinite(a))
    assert np.all(np.abs(a[:, 0]) <= HIP_MAX + 1e-12)
    assert np.all((a[:, 1] >= KNEE_MIN - 1e-12) & (a[:, 1] <= 1e-12))


@pytest.mark.parametrize("period, L", [(0.5, 10), (2.5, 50), (10.0, 200)])
def test_cyclical_length_and_exact_periodicity(cfg, period, L):
    params = task_params(cfg, "cyclical") | {"period": period}
    assert params["cycles"] == 10
    q = tasks.load("cyclical", rng=np.random.default_rng(5), dt=DT, **params)
    m = 10 * L - 1
    assert tasks.samples_per_side(period, DT, 10) == L
    assert q.shape == (10 * m, 2)
    np.testing.assert_array_equal(q[m:], q[:-m])
    # No sample is skipped where cycles join: the step across a seam is within 5 % of the steps
    # on either side of it (a skipped sample would make it about twice as long).
    step = lambda i: np.linalg.norm(q[i + 1] - q[i])  # noqa: E731
    for seam in (m - 1, 5 * m - 1):
        beside = np.array([step(seam - 1), step(seam + 1)])
        assert beside.min() > 0
        assert 0.95 * beside.min() <= step(seam) <= 1.05 * beside.max()


@pytest.mark.parametrize("features", ["ones", "random"])
def test_cyclical_equals_an_independent_construction(cfg, features):
    params = task_params(cfg, "cyclical") | {"features": features, "cycles": 1}
    q = tasks.load("cyclical", rng=np.random.default_rng(9), dt=DT, **params)
    f = np.ones(10) if features == "ones" else np.random.default_rng(9).uniform(0, 1, 10)
    np.testing.assert_allclose(q, circular_reference_cycle(f, 50), rtol=0, atol=1e-12)


def test_moving_average_filtfilt_gives_scipys_bits(cfg):
    # The cyclical task's smoothing is scipy.signal.filtfilt's moving average, bit for bit (so the
    # tasks and every run on them are what they were when scipy computed them), on random signals
    # of many lengths, widths and scales and on the task's own tiled cycles.
    from scipy.signal import filtfilt

    rng = np.random.default_rng(3)
    for _ in range(60):
        L = int(rng.integers(2, 120))
        x = rng.normal(size=(int(rng.integers(3 * L + 1, 3 * L + 2000)), int(rng.integers(1, 4))))
        x *= rng.uniform(1e-3, 1e3)
        np.testing.assert_array_equal(tasks.moving_average_filtfilt(x, L), filtfilt(np.ones(L) / L, [1.0], x, axis=0))
    params = task_params(cfg, "cyclical")
    L = tasks.samples_per_side(params["period"], DT, 10)
    for seed in range(5):
        cycle = tasks.cycle_from_features(np.random.default_rng(seed).uniform(0, 1, 10), params["period"], DT,
                                          np.pi / 3, np.pi / 2)
        tiled = np.vstack([cycle, cycle, cycle])
        np.testing.assert_array_equal(tasks.moving_average_filtfilt(tiled, L), filtfilt(np.ones(L) / L, [1.0], tiled, axis=0))
    for shape, L in (((30, 2), 10), ((100,), 5), ((100, 2), 1)):
        with pytest.raises(ValueError, match=r"moving_average_filtfilt: need x of shape \(M, k\) with M > 3 L"):
            tasks.moving_average_filtfilt(np.zeros(shape), L)


def test_cyclical_features_from_the_generator_and_from_a_list(cfg):
    params = task_params(cfg, "cyclical") | {"cycles": 1}
    a = tasks.load("cyclical", rng=np.random.default_rng(1), dt=DT, **params)
    b = tasks.load("cyclical", rng=np.random.default_rng(2), dt=DT, **params)
    assert np.abs(a - b).max() > 0.05
    ones = params | {"features": "ones"}
    np.testing.assert_array_equal(tasks.load("cyclical", rng=np.random.default_rng(1), dt=DT, **ones),
                                  tasks.load("cyclical", rng=np.random.default_rng(2), dt=DT, **ones))
    listed = params | {"features": np.random.default_rng(1).uniform(0, 1, 10).tolist()}
    np.testing.assert_array_equal(tasks.load("cyclical", rng=np.random.default_rng(0), dt=DT, **listed), a)
    # All-zero spokes collapse the polygon to one point: hip 0, knee -pi/4.
    zeros = tasks.cycle_from_features(np.zeros(10), 2.5, DT, HIP_MAX, np.pi / 2)
    np.testing.assert_allclose(zeros, np.tile([0.0, -np.pi / 4], (499, 1)), atol=1e-15)


def test_point_to_point_holds_ten_targets(cfg):
    params = task_params(cfg, "point_to_point")
    q = tasks.load("point_to_point", rng=np.random.default_rng(4), dt=DT, **params)
    assert q.shape == (5000, 2)
    holds = q.reshape(10, 500, 2)
    np.testing.assert_array_equal(holds, np.repeat(holds[:, :1], 500, axis=1))
    targets = holds[:, 0]
    assert np.all(np.abs(np.diff(targets, axis=0)).min(axis=1) > 0)
    assert np.all(np.abs(targets[:, 0]) < HIP_MAX) and np.all((targets[:, 1] > KNEE_MIN) & (targets[:, 1] < 0))
    # Over many tasks the targets spread over the whole allowed box.
    many = np.vstack([tasks.point_to_point(rng=np.random.default_rng(s), dt=DT, **params)[::500] for s in range(30)])
    assert many[:, 0].min() < -0.8 * HIP_MAX and many[:, 0].max() > 0.8 * HIP_MAX
    assert many[:, 1].min() < 0.9 * KNEE_MIN and many[:, 1].max() > 0.1 * KNEE_MIN


def test_posture_is_flexed_then_straight(cfg):
    q = tasks.load("posture", rng=np.random.default_rng(0), dt=DT, **task_params(cfg, "posture"))
    assert q.shape == (1400, 2)
    np.testing.assert_allclose(q[:200], np.tile([np.pi / 3, -np.pi / 2], (200, 1)), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(q[200:], np.zeros((1200, 2)))


@pytest.mark.parametrize(
    "change, message",
    [
        ({"period": 0.05}, r"cycle period 0.05 s is too short.*at least 0.1 s"),
        ({"features": [0.5] * 9 + [1.5]}, r"features must be .* in \[0, 1\]"),
        ({"features": [0.5] * 9 + [float("nan")]}, r"features must be"),
        ({"features": "spiral"}, r"'random', 'ones' or a list, got 'spiral'"),
        ({"cycles": 0}, r"cycles must be >= 1, got 0"),
    ],
)
def test_cyclical_rejects_bad_parameters(cfg, change, message):
    with pytest.raises(ValueError, match=message):
        tasks.load("cyclical", rng=np.random.default_rng(0), dt=DT, **(task_params(cfg, "cyclical") | change))


def test_other_tasks_reject_bad_parameters(cfg):
    with pytest.raises(ValueError, match=r"n_targets >= 1, got 0"):
        tasks.load("point_to_point", rng=np.random.default_rng(0), dt=DT,
                   **(task_params(cfg, "point_to_point") | {"n_targets": 0}))
    with pytest.raises(ValueError, match=r"hold 0.0001 s is shorter than one step"):
        tasks.load("point_to_point", rng=np.random.default_rng(0), dt=DT,
                   **(task_params(cfg, "point_to_point") | {"hold": 0.0001}))
    with pytest.raises(ValueError, match=r"a phase of 0.001 s is shorter than one step"):
        tasks.load("posture", rng=np.random.default_rng(0), dt=DT,
                   phases=[{"duration": 0.001, "angles": [0.0, 0.0]}])


def test_load_rejects_unknown_names_and_bad_outputs(monkeypatch):
    with pytest.raises(ValueError, match=r"unknown task 'walk'; registered tasks: \[.*'cyclical', 'point_to_point', 'posture'"):
        tasks.load("walk", rng=np.random.default_rng(0), dt=DT)
    monkeypatch.setitem(tasks._REGISTRY, "nan_task", lambda rng, dt: np.array([[0.0, 0.0], [np.nan, 0.0]]))
    with pytest.raises(ValueError, match=r"task 'nan_task' returned non-finite angles: 1 of its 2 samples, the first nan "
                                         r"at sample 1 \(hip\)$"):
        tasks.load("nan_task", rng=np.random.default_rng(0), dt=DT)
    monkeypatch.setitem(tasks._REGISTRY, "flat_task", lambda rng, dt: np.zeros(10))
    with pytest.raises(ValueError, match=r"task 'flat_task' returned shape \(10,\); expected \(N, 2\)"):
        tasks.load("flat_task", rng=np.random.default_rng(0), dt=DT)
    with pytest.raises(ValueError, match=r"task 'cyclical' \(\S*<lambda>\) is already registered, by "
                                         r"g2p\.tasks\.cyclical; allowed: a name no other task has"):
        tasks.register("cyclical")(lambda rng, dt: np.zeros((2, 2)))


def test_kinematics_rows_by_hand():
    """Central differences are exact for a quadratic inside; the ends are one-sided."""
    t = np.arange(8) * DT
    q = np.column_stack([3.0 * t**2, -2.0 * t + 0.5])
    rows = kinematics(q, DT)
    assert rows.shape == (8, 6) and len(KINEMATICS_COLUMNS) == 6
    np.testing.assert_array_equal(angles_of(rows), q)
    np.testing.assert_allclose(rows[1:-1, 1], 6.0 * t[1:-1], rtol=1e-12)
    assert rows[0, 1] == pytest.approx(3.0 * DT**2 / DT, rel=1e-12)  # forward difference at the start
    np.testing.assert_allclose(rows[2:-2, 2], 6.0, rtol=1e-9)
    np.testing.assert_allclose(velocities_of(rows)[:, 1], -2.0, rtol=1e-12)
    np.testing.assert_allclose(rows[:, 5], 0.0, atol=1e-9)


@pytest.mark.parametrize("q, message", [(np.zeros((5, 3)), r"shape \(N, 2\), got \(5, 3\)"),
                                        (np.zeros(5), r"shape \(N, 2\), got \(5,\)"),
                                        (np.zeros((1, 2)), r"at least 2 samples.*got 1")])
def test_kinematics_rejects_bad_shapes(q, message):
    with pytest.raises(ValueError, match=message):
        kinematics(q, DT)


def test_length_uses_a_registered_length_function_and_builds_otherwise():
    built = []

    def make(*, rng, dt, duration):
        built.append(duration)
        return np.zeros((int(round(duration / dt)), 2))

    tasks.register("toy_length_given", length=lambda *, dt, duration: int(round(duration / dt)))(make)
    tasks.register("toy_length_built")(make)
    assert tasks.length("toy_length_given", dt=DT, duration=0.5) == 100 and built == []
    with pytest.raises(ValueError, match=r"registered no length function: its length needs the trial's rng"):
        tasks.length("toy_length_built", dt=DT, duration=0.5)
    assert tasks.length("toy_length_built", dt=DT, rng=np.random.default_rng(0), duration=0.5) == 100
    assert built == [0.5]
    with pytest.raises(ValueError, match=r"unknown task 'nope'"):
        tasks.length("nope", dt=DT)
