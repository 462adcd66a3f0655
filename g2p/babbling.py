"""Motor babbling: random piecewise-constant activations played open-loop into the leg."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout

from g2p.kinematics import kinematics
from g2p.plant import Leg


@dataclass
class BabblingData:
    """Babbling samples after the warm-up is dropped.

    kinematics: (N, 6) rows of the recorded angles; activations: (N, 3) applied in 0..1;
    angles: (N, 2) rad.
    """

    kinematics: np.ndarray
    activations: np.ndarray
    angles: np.ndarray


def babbling_activations(
    rng: np.random.Generator, n_steps: int, n_muscles: int, switch_probability: float,
    initial_level: float,
) -> np.ndarray:
    """(n_steps, n_muscles) levels: at each step each muscle jumps to U(0, 1) with probability p."""
    if n_steps < 1:
        raise ValueError(f"n_steps must be >= 1, got {n_steps}")
    if not 0.0 <= switch_probability <= 1.0:
        raise ValueError(f"switch_probability must be in [0, 1], got {switch_probability}")
    if not 0.0 <= initial_level <= 1.0:
        raise ValueError(f"initial_level must be an activation in [0, 1], got {initial_level}")
    jumps = rng.random((n_steps, n_muscles)) < switch_probability
    levels = rng.uniform(0.0, 1.0, (n_steps, n_muscles))
    # Forward-fill the most recent jump; before the first jump the level is the initial one.
    idx = np.where(jumps, np.arange(n_steps)[:, None], -1)
    last = np.maximum.accumulate(idx, axis=0)
    out = np.take_along_axis(levels, np.maximum(last, 0), axis=0)
    out[last < 0] = initial_level
    return out


def play_open_loop(leg: Leg, activations: np.ndarray, nthread: int = 1) -> np.ndarray:
    """Play activations (B, N, 3) from the rest state with mujoco.rollout; hinge angles (B, N, 2).

    Angle n is the state after the step that applied activation n.
    """
    m = leg.model
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    d = mujoco.MjData(m)
    s0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, s0, spec)
    datas = [mujoco.MjData(m) for _ in range(max(1, nthread))]
    state, _ = rollout.rollout(m, datas, s0[None], np.clip(activations, 0.0, 1.0))
    # FULLPHYSICS state = [time, qpos, qvel, act, ...]; hinge qpos follow time at offset 1.
    return state[..., 1 + leg.hinge_qpos]


def babble(leg: Leg, rng: np.random.Generator, *, duration: float, switch_probability: float,
           initial_level: float, drop_samples: int) -> BabblingData:
    """Babble for `duration` s on the leg and return kinematics paired with activations."""
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"babble: duration must be a finite number of s > 0, got {duration!r}")
    n_steps = int(round(duration / leg.dt))
    if n_steps <= drop_samples + 2:
        raise ValueError(
            f"babbling duration {duration} s gives {n_steps} steps; must exceed drop_samples="
            f"{drop_samples} by at least 3"
        )
    acts = babbling_activations(rng, n_steps, leg.model.nu, switch_probability, initial_level)
    q = play_open_loop(leg, acts[None])[0]
    if not np.all(np.isfinite(q)):
        raise FloatingPointError("babbling run diverged (non-finite joint angles)")
    kin = kinematics(q, leg.dt)
    return BabblingData(kin[drop_samples:], acts[drop_samples:], q[drop_samples:])
