"""Joint kinematics from angle series: the rows the inverse map reads."""

from __future__ import annotations

import numpy as np

# Column order of a kinematics row, shared by babbling data, references and the map.
KINEMATICS_COLUMNS = ("q_hip", "qd_hip", "qdd_hip", "q_knee", "qd_knee", "qdd_knee")


def kinematics(q: np.ndarray, dt: float) -> np.ndarray:
    """Angles (N, 2) in rad -> rows (N, 6): (q, q', q'') per joint, hip then knee.

    Derivatives are numpy.gradient (central differences, one-sided at the ends) divided by dt.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != 2:
        raise ValueError(f"joint angles must have shape (N, 2), got {q.shape}")
    if q.shape[0] < 2:
        raise ValueError(f"need at least 2 samples to differentiate, got {q.shape[0]}")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"kinematics: dt must be a finite step > 0 in s, got {dt!r}")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"kinematics: q has non-finite angles at rows {np.flatnonzero(~np.isfinite(q).all(1))[:5].tolist()}")
    qd = np.gradient(q, axis=0) / dt
    qdd = np.gradient(qd, axis=0) / dt
    return np.stack([q[:, 0], qd[:, 0], qdd[:, 0], q[:, 1], qd[:, 1], qdd[:, 1]], axis=1)


def angles_of(rows: np.ndarray) -> np.ndarray:
    """The (hip, knee) angle columns of kinematics rows (..., 6) -> (..., 2)."""
    return rows[..., [0, 3]]


def velocities_of(rows: np.ndarray) -> np.ndarray:
    """The (hip, knee) velocity columns of kinematics rows (..., 6) -> (..., 2)."""
    return rows[..., [1, 4]]
