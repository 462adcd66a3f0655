"""The chassis height of the leg standing on the floor: the reference of the posture metrics.

`standing_chassis_height(plant, variant, angles)` is the chassis z with the hinges at `angles`
and the leg's lowest point resting on the floor plane, from the model's own forward kinematics,
so it follows any change of the geometry.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Mapping, Sequence
from typing import Any

import mujoco
import numpy as np

from g2p.plant.model import Leg

_PLANE = int(mujoco.mjtGeom.mjGEOM_PLANE)


def _lowest_point(model: mujoco.MjModel, data: mujoco.MjData, g: int) -> float:
    """World z of the lowest point of geom g (capsule, cylinder, sphere or box)."""
    kind = int(model.geom_type[g])
    size, zc = model.geom_size[g], float(data.geom_xpos[g][2])
    rz = data.geom_xmat[g].reshape(3, 3)[2]  # z components of the geom's local axes
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return zc - size[0]
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return zc - abs(rz[2]) * size[1] - size[0]
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return zc - abs(rz[2]) * size[1] - size[0] * np.sqrt(max(0.0, 1.0 - rz[2] ** 2))
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return zc - float(np.abs(rz) @ size)
    raise ValueError(f"geom {model.geom(g).name!r} has type {kind}; allowed: sphere, capsule, cylinder, box")


def standing_chassis_height(plant_cfg: Mapping[str, Any], variant: str, angles: Sequence[float]) -> float:
    """Chassis z (m) with the hinges at `angles` (hip, knee; rad) and the leg's lowest point on
    the floor plane."""
    return _standing(json.dumps(dict(plant_cfg), sort_keys=True, default=str), variant,
                     tuple(float(a) for a in angles))


@functools.lru_cache(maxsize=64)
def _standing(plant_json: str, variant: str, angles: tuple[float, ...]) -> float:
    leg = Leg.load(variant, json.loads(plant_json))
    model = leg.model
    data = mujoco.MjData(model)
    if len(angles) != len(leg.hinge_qpos):
        raise ValueError(f"angles {list(angles)} must give one value per hinge (hip, knee)")
    data.qpos[leg.hinge_qpos] = np.asarray(angles, dtype=float)
    mujoco.mj_kinematics(model, data)
    floors = [g for g in range(model.ngeom) if int(model.geom_type[g]) == _PLANE]
    if not floors:
        raise ValueError(f"plant variant {variant!r} has no floor plane to stand on")
    floor_z = max(float(data.geom_xpos[g][2]) for g in floors)
    lowest = min(_lowest_point(model, data, g) for g in range(model.ngeom)
                 if int(model.geom_type[g]) != _PLANE and model.geom_bodyid[g] != 0)
    return float(data.xpos[leg.chassis_id][2]) + floor_z - lowest
