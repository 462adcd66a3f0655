"""Load the leg and derive its variants (in_air, gantry, heavy) from the one base MJCF.

The base model `leg.xml` sits beside this module. A variant is a small set of edits
(chassis height and mass, optional slide joints) read from the `plant` config group and
applied with `mujoco.MjSpec` before compiling, so the three plants can never drift apart.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

XML_PATH = Path(__file__).with_name("leg.xml")
JOINTS = ("hip", "knee")
TENDONS = ("T0", "T1", "T2")
MUSCLES = ("A0", "A1", "A2")
CHASSIS = "chassis"
SLIDE_X = "chassis_x"
SLIDE_Z = "chassis_z"
LINKS = ("thigh", "shank")
LINK_INERTIA = ("published", "exact")


def variant_names(plant_cfg: Mapping[str, Any]) -> tuple[str, ...]:
    """Names of the plant variants defined in the config."""
    return tuple(plant_cfg["variants"].keys())


def _check_variant(variant: str, plant_cfg: Mapping[str, Any]) -> Mapping[str, Any]:
    variants = plant_cfg["variants"]
    if variant not in variants:
        raise ValueError(f"unknown plant variant {variant!r}; allowed: {sorted(variants)}")
    return variants[variant]


def _add_slide(body: mujoco.MjsBody, name: str, axis: tuple[float, float, float], cfg) -> None:
    joint = body.add_joint()
    joint.name = name
    joint.type = mujoco.mjtJoint.mjJNT_SLIDE
    joint.axis = axis
    joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    joint.frictionloss = float(cfg["frictionloss"])
    joint.damping = [float(cfg.get("damping", 0.0)), 0.0, 0.0]
    joint.springdamper = [float(v) for v in cfg.get("springdamper", (0.0, 0.0))]


def build_spec(variant: str, plant_cfg: Mapping[str, Any]) -> mujoco.MjSpec:
    """The base MJCF edited into `variant` (uncompiled, for further edits)."""
    vcfg = _check_variant(variant, plant_cfg)
    spec = mujoco.MjSpec.from_file(str(XML_PATH))
    spec.option.timestep = float(plant_cfg["timestep"])
    spec.option.tolerance = float(plant_cfg["solver_tolerance"])
    chassis = spec.body(CHASSIS)
    chassis.pos = [0.0, 0.0, float(vcfg["chassis_z"])]
    spec.geom("chassis_box").mass = float(vcfg["chassis_mass"])
    # Slides are added first so the hinges keep their qpos addresses after them.
    if vcfg.get("slide_x") is not None:
        _add_slide(chassis, SLIDE_X, (1.0, 0.0, 0.0), vcfg["slide_x"])
    if vcfg.get("slide_z") is not None:
        _add_slide(chassis, SLIDE_Z, (0.0, 0.0, 1.0), vcfg["slide_z"])
    _set_hinges_and_muscles(spec, plant_cfg)
    _set_link_inertia(spec, plant_cfg)
    return spec


def _set_hinges_and_muscles(spec: mujoco.MjSpec, plant_cfg: Mapping[str, Any]) -> None:
    """`plant.hinges` (both hinges' viscous damping and dry friction) and `plant.muscle_force`
    (every muscle's peak force: its gain and bias both scale with it, as MJCF's `force` sets
    them) over the values written in leg.xml; a key left out keeps the XML's value."""
    hinges = plant_cfg.get("hinges") or {}
    for name in JOINTS:
        joint = spec.joint(name)
        if "damping" in hinges:
            damping = np.array(joint.damping, float).reshape(-1)
            damping[0] = float(hinges["damping"])
            joint.damping = damping if damping.size > 1 else float(damping[0])
        if "frictionloss" in hinges:
            joint.frictionloss = float(hinges["frictionloss"])
    if plant_cfg.get("muscle_force") is not None:
        for act in spec.actuators:
            if act.gaintype != mujoco.mjtGain.mjGAIN_MUSCLE:  # [2] is the force of a muscle only
                continue
            for prm in ("gainprm", "biasprm"):
                values = np.array(getattr(act, prm), float)
                values[2] = float(plant_cfg["muscle_force"])
                setattr(act, prm, values)


def _set_link_inertia(spec: mujoco.MjSpec, plant_cfg: Mapping[str, Any]) -> None:
    """`exact`: MuJoCo's geometry-derived link inertia. `published`: the explicit inertials that
    MuJoCo before 2.1.2 computed for these links, which the paper's simulation ran with
    (`plant.published_inertia`, shared/spec/plant.md)."""
    option = plant_cfg.get("link_inertia", "exact")
    if option not in LINK_INERTIA:
        raise ValueError(f"plant.link_inertia {option!r} unknown; allowed: {list(LINK_INERTIA)}")
    if option == "exact":
        return
    for link in LINKS:
        v = plant_cfg["published_inertia"][link]
        body = spec.body(link)
        body.explicitinertial = True
        body.mass = float(v["mass"])
        body.ipos = [float(x) for x in v["ipos"]]
        body.iquat = [float(x) for x in v["iquat"]]
        body.inertia = [float(x) for x in v["inertia"]]


@functools.lru_cache(maxsize=32)
def _compiled(variant: str, plant_json: str) -> mujoco.MjModel:
    return build_spec(variant, json.loads(plant_json)).compile()


def build_model(variant: str, plant_cfg: Mapping[str, Any]) -> mujoco.MjModel:
    """Compile `variant`. Models are cached per (variant, config); treat them as read-only."""
    return _compiled(variant, json.dumps(_plain(plant_cfg), sort_keys=True))


def _plain(cfg: Any) -> Any:
    """OmegaConf or nested mappings to plain JSON-able Python."""
    try:
        from omegaconf import OmegaConf

        if OmegaConf.is_config(cfg):
            return OmegaConf.to_container(cfg, resolve=True)
    except ImportError:  # pragma: no cover - hydra is a dependency
        pass
    if isinstance(cfg, Mapping):
        return {k: _plain(v) for k, v in cfg.items()}
    if isinstance(cfg, (list, tuple)):
        return [_plain(v) for v in cfg]
    return cfg


@dataclass(frozen=True)
class Leg:
    """Named addresses into one compiled variant, so readers never hard-code indices."""

    model: mujoco.MjModel
    variant: str

    @functools.cached_property
    def hinge_qpos(self) -> np.ndarray:
        return np.array([self.model.joint(j).qposadr[0] for j in JOINTS])

    @functools.cached_property
    def hinge_dof(self) -> np.ndarray:
        return np.array([self.model.joint(j).dofadr[0] for j in JOINTS])

    @functools.cached_property
    def chassis_id(self) -> int:
        return self.model.body(CHASSIS).id

    @functools.cached_property
    def chassis_slides(self) -> tuple[int | None, int | None]:
        """qpos addresses of the chassis x and z slides (None where the variant has none)."""
        names = [self.model.joint(i).name for i in range(self.model.njnt)]
        return tuple(self.model.joint(j).qposadr[0] if j in names else None for j in (SLIDE_X, SLIDE_Z))

    def chassis_from_qpos(self, qpos: np.ndarray) -> np.ndarray:
        """World chassis positions (N, 3) from qpos rows (N, nq).

        The chassis has only translational slides, so its position is its rest position plus the
        slide coordinates; this equals data.xpos of the chassis body after forward kinematics.
        """
        qpos = np.atleast_2d(qpos)
        out = np.tile(self.model.body_pos[self.chassis_id], (qpos.shape[0], 1))
        for axis, adr in zip((0, 2), self.chassis_slides):
            if adr is not None:
                out[:, axis] += qpos[:, adr]
        # A fixed chassis would otherwise report its rest position for NaN (diverged) rows.
        out[~np.all(np.isfinite(qpos), axis=1)] = np.nan
        return out

    @property
    def dt(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def joint_limits(self) -> np.ndarray:
        """(hip, knee) x (low, high) joint ranges in rad; (-inf, inf) for a hinge without limits."""
        m = self.model
        return np.array([m.joint(j).range if m.jnt_limited[m.joint(j).id] else (-np.inf, np.inf) for j in JOINTS])

    def valid_range(self, margin: float) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) per joint a valid run's hinge angles stay within: the joint range widened
        by `margin` rad (plant.joint_range_margin), as the simulation flags and the metrics check."""
        rng = self.joint_limits
        return rng[:, 0] - margin, rng[:, 1] + margin

    @classmethod
    def load(cls, variant: str, plant_cfg: Mapping[str, Any]) -> Leg:
        return cls(build_model(variant, plant_cfg), variant)


def joint_angles(leg: Leg, data: mujoco.MjData) -> np.ndarray:
    """(hip, knee) hinge angles in rad, shape (2,)."""
    return data.qpos[leg.hinge_qpos].copy()


def chassis_position(leg: Leg, data: mujoco.MjData) -> np.ndarray:
    """World position of the chassis body in m, shape (3,); x is the gantry's forward travel."""
    return data.xpos[leg.chassis_id].copy()


def tendon_lengths(data: mujoco.MjData) -> np.ndarray:
    """Lengths of T0, T1, T2 in m, shape (3,)."""
    return data.ten_length[: len(TENDONS)].copy()


def tendon_wrap_points(model: mujoco.MjModel, data: mujoco.MjData) -> list[np.ndarray]:
    """Each tendon's path as world points (k_i, 3), in order, for drawing.

    Points are MuJoCo's wrap points after mj_forward (sites and tangent points on the
    wrapping cylinders); a wrap_obj of -2 marks a pulley, which these tendons have none of.
    """
    paths = []
    for t in range(model.ntendon):
        adr, num = data.ten_wrapadr[t], data.ten_wrapnum[t]
        objs = data.wrap_obj.reshape(-1)[adr : adr + num]
        pts = data.wrap_xpos.reshape(-1, 3)[adr : adr + num]
        paths.append(pts[objs != -2].copy())
    return paths
