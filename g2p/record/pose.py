"""Pose the leg from logged angles through MuJoCo's kinematics, for drawing.

A recording never re-simulates: each drawn frame sets the hinge and slide positions from the
raw log and calls `mj_fwdPosition`, which fills body poses, site positions and the tendon wrap
points. This module turns a compiled variant into drawable shapes (geoms in their body's
frame) and a batch of logged states into world-frame body poses and tendon paths.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from g2p.plant.model import JOINTS, SLIDE_X, SLIDE_Z, Leg, tendon_wrap_points
from g2p.record.settings import RecordError

# The raw log's chassis columns are world x and z of the chassis body; these are the slide
# joints that move it along those axes, with the world axis index each one reads.
_SLIDES = ((SLIDE_X, 0), (SLIDE_Z, 2))
FOOT_SITE = "foot"


@dataclass(frozen=True)
class GeomShape:
    """One geom in its body's frame: MuJoCo type name, size, pose, colour (RGBA 0..1)."""

    name: str
    body: str
    kind: str  # "box", "capsule", "cylinder", "sphere", "plane"
    size: np.ndarray  # MuJoCo geom_size (3,)
    pos: np.ndarray  # (3,) in the body frame, m
    quat_wxyz: np.ndarray  # (4,) in the body frame
    rgba: np.ndarray  # (4,)


_KINDS = {
    mujoco.mjtGeom.mjGEOM_BOX: "box",
    mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule",
    mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinder",
    mujoco.mjtGeom.mjGEOM_SPHERE: "sphere",
    mujoco.mjtGeom.mjGEOM_PLANE: "plane",
}


def geom_shapes(model: mujoco.MjModel) -> list[GeomShape]:
    """Every geom of the model as a drawable shape (raises on a type with no drawing)."""
    out = []
    for g in range(model.ngeom):
        kind = _KINDS.get(mujoco.mjtGeom(model.geom_type[g]))
        name = model.geom(g).name
        if kind is None:
            raise ValueError(f"geom {name!r} has type {mujoco.mjtGeom(model.geom_type[g]).name}, which recordings "
                             f"cannot draw; drawable types: {sorted(_KINDS.values())}")
        out.append(GeomShape(name, model.body(model.geom_bodyid[g]).name, kind, model.geom_size[g].copy(),
                             model.geom_pos[g].copy(), model.geom_quat[g].copy(), model.geom_rgba[g].copy()))
    return out


def moving_bodies(model: mujoco.MjModel) -> list[str]:
    """Bodies posed by a hinge (the hinge's body and everything below it), in model order."""
    hinge_bodies = {int(model.joint(j).bodyid[0]) for j in JOINTS}
    out = []
    for b in range(1, model.nbody):
        a = b
        while a > 0 and a not in hinge_bodies:
            a = int(model.body_parentid[a])
        if a > 0:
            out.append(model.body(b).name)
    return out


def drawn_bodies(model: mujoco.MjModel) -> list[str]:
    """Bodies other than the world that carry geoms (the ones a recording poses)."""
    with_geoms = {int(b) for b in model.geom_bodyid}
    return [model.body(b).name for b in range(1, model.nbody) if b in with_geoms]


@dataclass
class Poses:
    """World-frame state of a batch of frames (F frames).

    body_pos: name -> (F, 3) m; body_quat: name -> (F, 4) wxyz;
    tendons: per tendon a list of F arrays (k, 3) of wrap points (k can change as wrapping
    engages); foot: (F, 3) world position of the foot site; chassis: (F, 3).
    """

    body_pos: dict[str, np.ndarray]
    body_quat: dict[str, np.ndarray]
    tendons: list[list[np.ndarray]]
    foot: np.ndarray
    chassis: np.ndarray


def slide_offsets(leg: Leg) -> list[tuple[int, int, float]]:
    """(qpos address, world axis, chassis body position on that axis) of each slide of the variant."""
    model = leg.model
    out = []
    for name, axis in _SLIDES:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid >= 0:
            out.append((int(model.jnt_qposadr[jid]), axis, float(model.body_pos[leg.chassis_id][axis])))
    return out


def pose_frames(leg: Leg, q: np.ndarray, chassis_xz: np.ndarray, bodies: list[str],
                tolerance: float) -> Poses:
    """Pose `leg` at each logged frame.

    q: (F, 2) hip and knee angles, rad (MuJoCo qpos, so the knee's `ref` is already in them).
    chassis_xz: (F, 2) logged world x and z of the chassis, m; a slide's qpos is the logged
    position minus the chassis body's position on that axis in the variant. Axes without a
    slide must already equal the variant's chassis position: a mismatch of more than
    `tolerance` m means the log was made with another plant and raises RecordError.
    """
    model = leg.model
    data = mujoco.MjData(model)
    q = np.asarray(q, float)
    chassis_xz = np.asarray(chassis_xz, float)
    if q.ndim != 2 or q.shape[1] != len(JOINTS) or chassis_xz.shape != (q.shape[0], 2):
        raise ValueError(f"pose_frames needs q (F, 2) and chassis_xz (F, 2); got {q.shape} and {chassis_xz.shape}")
    slides = slide_offsets(leg)
    ids = [model.body(b).id for b in bodies]
    foot = model.site(FOOT_SITE).id
    n = q.shape[0]
    pos = np.empty((len(ids), n, 3))
    quat = np.empty((len(ids), n, 4))
    feet = np.empty((n, 3))
    ch = np.empty((n, 3))
    tendons: list[list[np.ndarray]] = [[] for _ in range(model.ntendon)]
    for f in range(n):
        data.qpos[:] = model.qpos0
        data.qpos[leg.hinge_qpos] = q[f]
        for adr, axis, base in slides:
            data.qpos[adr] = chassis_xz[f, 0 if axis == 0 else 1] - base
        mujoco.mj_fwdPosition(model, data)
        pos[:, f] = data.xpos[ids]
        quat[:, f] = data.xquat[ids]
        feet[f] = data.site_xpos[foot]
        ch[f] = data.xpos[leg.chassis_id]
        for t, path in enumerate(tendon_wrap_points(model, data)):
            tendons[t].append(path)
    gap = np.abs(ch[:, [0, 2]] - chassis_xz)
    if n and np.nanmax(gap) > tolerance:
        f = int(np.nanargmax(gap.max(axis=1)))
        raise RecordError(f"the logged chassis (x, z) = ({chassis_xz[f, 0]:.6g}, {chassis_xz[f, 1]:.6g}) m at frame {f} "
                          f"cannot be reached by plant variant {leg.variant!r} (posed at ({ch[f, 0]:.6g}, {ch[f, 2]:.6g})); "
                          f"the log was made with another plant")
    return Poses({b: pos[i] for i, b in enumerate(bodies)}, {b: quat[i] for i, b in enumerate(bodies)},
                 tendons, feet, ch)
