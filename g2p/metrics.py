"""Tracking error of a run: RMSE per joint between desired and actual angles, and their mean."""

from __future__ import annotations

import numpy as np


def rmse_per_joint(desired: np.ndarray, actual: np.ndarray) -> np.ndarray:
    """(N, 2), (N, 2) -> (2,) RMSE in rad. NaN in `actual` (a diverged run) propagates as NaN."""
    desired, actual = np.asarray(desired, float), np.asarray(actual, float)
    if desired.shape != actual.shape or desired.ndim != 2:
        raise ValueError(f"desired and actual must be equal (N, J) arrays; got {desired.shape}, {actual.shape}")
    return np.sqrt(np.mean((desired - actual) ** 2, axis=0))


def run_error(desired: np.ndarray, actual: np.ndarray) -> float:
    """The paper's error of a run: mean over joints of the per-joint RMSE, in rad."""
    return float(np.mean(rmse_per_joint(desired, actual)))
