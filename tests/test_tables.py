"""Per-run metrics from raw frame logs."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pytest

from g2p.analysis.tables import metrics_from_frames
from g2p.artifacts import schema as S


def _frames(runs: list[tuple[np.ndarray, np.ndarray, str]]) -> pa.Table:
    """Raw frames of runs (desired, actual, divergence reason: "" for a valid run)."""
    cols: dict[str, list] = {c: [] for c in S.RAW_SCHEMA.names}
    for trial, (qd, q, why) in enumerate(runs):
        n = len(qd)
        for k, v in ((S.EXPERIMENT, "x"), (S.TRIAL, trial), (S.LEARNER, 0), (S.CONTROLLER, "closed"),
                     (S.CONDITION, ""), (S.CONDITION_VALUE, np.nan), (S.MAP, "main"), (S.REFINEMENT, 0),
                     (S.PLANT, "in_air"), (S.DIVERGED, bool(why)), (S.DIVERGENCE_REASON, why)):
            cols[k] += [v] * n
        cols[S.FRAME_INDEX] += list(range(n))
        cols[S.TIMESTAMP] += list((np.arange(n) + 1) * 0.005)
        for j, c in enumerate(S.Q_DES):
            cols[c] += list(qd[:, j])
        for j, c in enumerate(S.Q):
            cols[c] += list(q[:, j])
        for c in S.ACT + S.QD_CMD:
            cols[c] += [0.5] * n
        cols[S.CHASSIS[0]] += list(np.linspace(0, 1, n))
        cols[S.CHASSIS[1]] += [0.1] * n
    return pa.Table.from_pydict(cols, schema=S.RAW_SCHEMA)


def test_metrics_are_rmse_per_joint_and_identical_runs_get_identical_values():
    rng = np.random.default_rng(0)
    qd = rng.normal(size=(997, 2)).astype(np.float32)
    q = (qd + rng.normal(scale=0.1, size=qd.shape)).astype(np.float32)
    other = rng.normal(size=(501, 2)).astype(np.float32)
    t = _frames([(other, other * 0.5, ""), (qd, q, ""), (other, other, ""), (qd, q, "")])
    m = metrics_from_frames(t).to_pandas()
    expected = np.sqrt(((qd.astype(float) - q.astype(float)) ** 2).mean(0))
    assert m.rmse_hip[1] == pytest.approx(expected[0], rel=1e-12)
    assert m.rmse_knee[1] == pytest.approx(expected[1], rel=1e-12)
    assert m.error[1] == pytest.approx(expected.mean(), rel=1e-12)
    assert m.error[2] == 0.0
    # the same run at another position in the file: bitwise the same metrics
    assert m.error[1] == m.error[3] and m.rmse_hip[1] == m.rmse_hip[3]
    assert m.forward_travel[0] == pytest.approx(1.0)


def test_diverged_runs_keep_nan_metrics():
    qd = np.zeros((10, 2), np.float32)
    t = _frames([(qd, qd + 1, "MuJoCo warning"), (qd, qd + 1, "")])
    m = metrics_from_frames(t).to_pandas()
    assert np.isnan(m.error[0]) and m.diverged[0] and m.divergence_reason[0] == "MuJoCo warning"
    assert m.error[1] == pytest.approx(1.0) and not m.diverged[1]
