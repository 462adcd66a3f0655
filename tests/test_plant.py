"""The compiled leg against shared/spec/plant.md: geometry, masses, routing, variants, determinism."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from g2p.plant import (
    JOINTS,
    MUSCLES,
    TENDONS,
    Leg,
    chassis_position,
    joint_angles,
    tendon_lengths,
    tendon_wrap_points,
)
from g2p.plant.model import build_model, build_spec

VARIANTS = ("in_air", "gantry", "heavy")
THIGH = 0.5
SHANK = 0.34 * np.sqrt(2.0)  # capsule from (0, 0, 0) to (0.34, 0, -0.34)
CYLINDER_RADIUS = 0.1
LINK_RADIUS = 0.045
FLOOR_Z = -0.5

# Each tendon's path from the spec, as (body, local position) of its sites and, for a
# wrapping cylinder, (body of the cylinder, local position of the side site).
ROUTES = {
    "T0": [("site", "chassis", (0.40, 0, 1.8)), ("wrap", "thigh", (-0.15, 0, 0)), ("site", "thigh", (0, 0, -0.25)),
           ("wrap", "shank", (0.15, 0, 0)), ("site", "shank", (0.05, 0, -0.1))],
    "T1": [("site", "chassis", (-0.40, 0, 1.5)), ("wrap", "thigh", (0.15, 0, 0)), ("site", "thigh", (0.05, 0, -0.1))],
    "T2": [("site", "chassis", (0.40, 0, 1.5)), ("wrap", "thigh", (-0.15, 0, 0)), ("site", "thigh", (-0.1, 0, -0.25)),
           ("wrap", "shank", (-0.15, 0, 0)), ("site", "shank", (-0.05, 0, -0.1))],
}


def set_hinges(leg: Leg, data: mujoco.MjData, q) -> None:
    data.qpos[leg.hinge_qpos] = q
    mujoco.mj_forward(leg.model, data)


def moment_arms(leg: Leg, data: mujoco.MjData, q, h: float = 1e-6) -> np.ndarray:
    """(3 tendons, 2 joints) moment arms -dL/dq by central differences of the tendon lengths."""
    out = np.zeros((3, 2))
    for j in range(2):
        step = np.zeros(2)
        step[j] = h
        set_hinges(leg, data, q + step)
        plus = tendon_lengths(data)
        set_hinges(leg, data, q - step)
        out[:, j] = -(plus - tendon_lengths(data)) / (2 * h)
    return out


def model_arrays(m: mujoco.MjModel) -> dict[str, np.ndarray]:
    """Every array field of a compiled model and its options, for field-by-field comparison."""
    out = {}
    for obj, prefix in ((m, ""), (m.opt, "opt.")):
        for name in dir(obj):
            if name.startswith("_"):
                continue
            value = getattr(obj, name)
            if isinstance(value, (np.ndarray, int, float)) and not isinstance(value, bool):
                out[prefix + name] = np.asarray(value)
    return out


@pytest.mark.parametrize("variant", VARIANTS)
def test_every_element_has_a_unique_name(legs, variant):
    m = legs[variant].model
    kinds = {
        "body": (m.nbody, lambda i: m.body(i).name), "joint": (m.njnt, lambda i: m.joint(i).name),
        "geom": (m.ngeom, lambda i: m.geom(i).name), "site": (m.nsite, lambda i: m.site(i).name),
        "tendon": (m.ntendon, lambda i: m.tendon(i).name), "actuator": (m.nu, lambda i: m.actuator(i).name),
        "light": (m.nlight, lambda i: m.light(i).name),
    }
    for kind, (count, name_of) in kinds.items():
        first = 1 if kind == "body" else 0  # body 0 is MuJoCo's world
        names = [name_of(i) for i in range(first, count)]
        assert all(names), f"unnamed {kind} in {variant}: {names}"
        assert len(set(names)) == len(names), f"duplicate {kind} names in {variant}: {names}"
    assert [m.tendon(i).name for i in range(m.ntendon)] == list(TENDONS)
    assert [m.actuator(i).name for i in range(m.nu)] == list(MUSCLES)


def test_options_floor_and_chassis_box(legs, quick_cfg):
    m = legs["in_air"].model
    assert m.opt.timestep == quick_cfg["plant"]["timestep"] == 0.005
    assert m.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert m.opt.tolerance == 1e-10
    floor = m.geom("floor")
    assert floor.type[0] == mujoco.mjtGeom.mjGEOM_PLANE and floor.bodyid[0] == 0
    np.testing.assert_array_equal(floor.pos, [0, 0, FLOOR_Z])
    box = m.geom("chassis_box")
    assert box.type[0] == mujoco.mjtGeom.mjGEOM_BOX and m.body(box.bodyid[0]).name == "chassis"
    np.testing.assert_allclose(box.pos, [0, 0, 1.7])
    np.testing.assert_allclose(box.size, [0.50, 0.30, 0.25])


@pytest.mark.parametrize("variant", VARIANTS)
def test_hinges_match_the_spec(legs, variant):
    m = legs[variant].model
    expected = {"hip": ((-np.pi / 3, np.pi / 3), 0.0), "knee": ((-np.pi / 2, 0.0), -np.pi / 4)}
    for name, (rng, ref) in expected.items():
        j = m.joint(name)
        assert j.type[0] == mujoco.mjtJoint.mjJNT_HINGE
        np.testing.assert_array_equal(j.axis, [0, 1, 0])
        assert j.limited[0] == 1
        np.testing.assert_allclose(j.range, rng, rtol=0, atol=1e-12)
        # MuJoCo stores the reference angle as the joint's qpos0.
        np.testing.assert_allclose(m.qpos0[j.qposadr[0]], ref, atol=1e-12)
        assert m.dof_damping[j.dofadr[0]] == 1.0
        assert m.dof_frictionloss[j.dofadr[0]] == 3.0
        assert m.jnt_stiffness[j.id] == 0.0


@pytest.mark.parametrize("variant", ["in_air", "gantry"])
def test_foot_follows_planar_two_link_kinematics(legs, quick_cfg, variant):
    """A +y rotation by a turns the downward unit vector into (-sin a, -cos a) in x-z; the
    shank is straight down at knee = 0, so the foot is hip + thigh(h) + shank(h + k)."""
    leg = legs[variant]
    d = mujoco.MjData(leg.model)
    hip_z = quick_cfg["plant"]["variants"][variant]["chassis_z"] + 0.5
    rng = np.random.default_rng(7)
    qs = np.vstack([[0.0, 0.0], [0.0, -np.pi / 2],
                    np.column_stack([rng.uniform(-np.pi / 3, np.pi / 3, 20), rng.uniform(-np.pi / 2, 0, 20)])])
    for h, k in qs:
        set_hinges(leg, d, [h, k])
        expected = np.array([-THIGH * np.sin(h) - SHANK * np.sin(h + k), 0.0,
                             hip_z - THIGH * np.cos(h) - SHANK * np.cos(h + k)])
        np.testing.assert_allclose(d.site("foot").xpos, expected, atol=1e-12)
    set_hinges(leg, d, [0.0, 0.0])
    np.testing.assert_allclose(d.site("foot").xpos, [0.0, 0.0, hip_z - THIGH - SHANK], atol=1e-12)
    np.testing.assert_allclose(joint_angles(leg, d), [0.0, 0.0])


def test_masses(legs, quick_cfg):
    for variant, vcfg in quick_cfg["plant"]["variants"].items():
        assert legs[variant].model.body("chassis").mass[0] == pytest.approx(vcfg["chassis_mass"], abs=1e-12)
    assert quick_cfg["plant"]["variants"]["in_air"]["chassis_mass"] == 0.1
    assert quick_cfg["plant"]["variants"]["heavy"]["chassis_mass"] == 10.0
    # The spec gives no link masses; with the capsules made massless the thigh and shank weigh
    # exactly their wrapping cylinders.
    spec = build_spec("in_air", {**quick_cfg["plant"], "link_inertia": "exact"})
    for link in ("thigh_link", "shank_link"):
        spec.geom(link).mass = 0.0
        spec.geom(link).density = 0.0
    m = spec.compile()
    assert m.body("thigh").mass[0] == pytest.approx(0.3, abs=1e-12)
    assert m.body("shank").mass[0] == pytest.approx(0.3, abs=1e-12)
    for cyl in ("hip_cylinder", "knee_cylinder"):
        g = m.geom(cyl)
        assert g.type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER
        np.testing.assert_allclose(g.size[:2], [CYLINDER_RADIUS, 0.05])
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    for cyl in ("hip_cylinder", "knee_cylinder"):
        # A cylinder's axis is its local z; it must be the hinge axis, world y.
        axis = d.geom(cyl).xmat.reshape(3, 3)[:, 2]
        assert abs(axis @ [0, 1, 0]) == pytest.approx(1.0, abs=1e-12)


def test_links_span_the_spec_lengths(legs):
    m = legs["in_air"].model
    for name, length in (("thigh_link", THIGH), ("shank_link", SHANK)):
        g = m.geom(name)
        assert g.type[0] == mujoco.mjtGeom.mjGEOM_CAPSULE
        np.testing.assert_allclose(g.size[:2], [LINK_RADIUS, length / 2], atol=1e-12)


def test_tendon_routing_follows_the_spec(legs):
    m = legs["in_air"].model
    for t, route in ROUTES.items():
        tid = m.tendon(t).id
        adr, num = m.tendon_adr[tid], m.tendon_num[tid]
        assert num == len(route), t
        for w, (kind, body, pos) in zip(range(adr, adr + num), route):
            if kind == "site":
                assert m.wrap_type[w] == mujoco.mjtWrap.mjWRAP_SITE
                site = m.site(m.wrap_objid[w])
            else:
                assert m.wrap_type[w] == mujoco.mjtWrap.mjWRAP_CYLINDER
                assert m.body(m.geom(m.wrap_objid[w]).bodyid[0]).name == body
                site = m.site(int(m.wrap_prm[w]))  # the side site picks the side it wraps on
            assert m.body(site.bodyid[0]).name == body, (t, kind, pos)
            np.testing.assert_allclose(site.pos, pos, atol=1e-12, err_msg=f"{t} {kind} {pos}")
        assert m.tendon_stiffness[tid] == 0.0


def test_muscles_match_the_spec(legs):
    m = legs["in_air"].model
    for muscle, tendon in zip(MUSCLES, TENDONS):
        a = m.actuator(muscle)
        assert a.trntype[0] == mujoco.mjtTrn.mjTRN_TENDON and m.tendon(a.trnid[0]).name == tendon
        assert a.gaintype[0] == mujoco.mjtGain.mjGAIN_MUSCLE
        assert a.biastype[0] == mujoco.mjtBias.mjBIAS_MUSCLE
        assert a.dyntype[0] == mujoco.mjtDyn.mjDYN_MUSCLE
        assert a.ctrllimited[0] == 1
        np.testing.assert_array_equal(a.ctrlrange, [0.0, 1.0])
        assert a.gainprm[2] == 6000.0  # MuJoCo's muscle "force": the peak active force


def test_moment_arm_signs_follow_the_wrapping_sides(legs):
    """A tendon that leaves a cylinder upwards on its -x side is shortened by a +y rotation
    (that side rises), so its moment arm -dL/dq is positive; on the +x side it is negative.
    A wrapped tendon is never closer to the axis than the cylinder's radius."""
    leg = legs["in_air"]
    m, d = leg.model, mujoco.MjData(leg.model)
    expected_sign = np.zeros((3, 2))
    for t, route in ROUTES.items():
        for kind, body, pos in route:
            if kind == "wrap":
                expected_sign[TENDONS.index(t), JOINTS.index({"thigh": "hip", "shank": "knee"}[body])] = -np.sign(pos[0])
    # The sign pattern the spec implies: T0 and T2 oppose each other at the knee, T1 opposes
    # both at the hip and does not cross the knee.
    np.testing.assert_array_equal(expected_sign, [[1, -1], [-1, 0], [1, 1]])
    dense = np.zeros((m.ntendon, m.nv))
    for h in np.linspace(-np.pi / 3, np.pi / 3, 7):
        for k in np.linspace(-np.pi / 2, 0.0, 5):
            q = np.array([h, k])
            arms = moment_arms(leg, d, q)
            set_hinges(leg, d, q)
            mujoco.mju_sparse2dense(dense, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
            np.testing.assert_allclose(arms, -dense[:, leg.hinge_dof], atol=1e-6)
            assert arms[1, 1] == 0.0  # T1 ends on the thigh: the knee cannot change its length
            crossed = expected_sign != 0
            np.testing.assert_array_equal(np.sign(arms[crossed]), expected_sign[crossed], err_msg=f"q={q}")
            assert np.all(np.abs(arms[crossed]) >= CYLINDER_RADIUS - 1e-6), (q, arms)


def test_pulling_each_muscle_turns_the_joints_its_way(legs):
    """Open-loop check of routing and actuation together: one muscle at half activation for
    0.25 s moves each joint it crosses in the direction of its moment arm, relative to the
    passive leg."""
    leg = legs["in_air"]
    d = mujoco.MjData(leg.model)
    n = 50

    def run(ctrl):
        mujoco.mj_resetData(leg.model, d)
        for _ in range(n):
            d.ctrl[:] = ctrl
            mujoco.mj_step(leg.model, d)
        return joint_angles(leg, d)

    passive = run(np.zeros(3))
    signs = {0: (1, -1), 1: (-1, None), 2: (1, 1)}
    for muscle, (hip_sign, knee_sign) in signs.items():
        ctrl = np.zeros(3)
        ctrl[muscle] = 0.5
        moved = run(ctrl) - passive
        assert np.sign(moved[0]) == hip_sign, (muscle, moved)
        assert abs(moved[0]) > 0.1
        if knee_sign is not None:
            assert np.sign(moved[1]) == knee_sign, (muscle, moved)
            assert abs(moved[1]) > 0.1


def test_tendon_wrap_points_trace_each_path(legs):
    leg = legs["in_air"]
    m, d = leg.model, mujoco.MjData(leg.model)
    set_hinges(leg, d, [0.3, -0.6])
    paths = tendon_wrap_points(m, d)
    for t, route in ROUTES.items():
        pts = paths[TENDONS.index(t)]
        n_wraps = sum(kind == "wrap" for kind, _, _ in route)
        # Sites are one point each; a wrapped cylinder contributes its two tangent points.
        assert pts.shape == (len(route) + n_wraps, 3), t
        first = m.site(m.wrap_objid[m.tendon_adr[m.tendon(t).id]]).name
        last = m.site(m.wrap_objid[m.tendon_adr[m.tendon(t).id] + len(route) - 1]).name
        np.testing.assert_allclose(pts[0], d.site(first).xpos, atol=1e-12)
        np.testing.assert_allclose(pts[-1], d.site(last).xpos, atol=1e-12)
        i = 1
        for kind, body, _ in route[1:-1]:
            if kind == "wrap":
                centre = d.body(body).xpos
                for p in pts[i : i + 2]:
                    assert np.hypot(p[0] - centre[0], p[2] - centre[2]) == pytest.approx(CYLINDER_RADIUS, abs=1e-9)
                i += 2
            else:
                i += 1
        # Straight segments skip the arcs on the cylinders, so they never exceed the length.
        polyline = np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()
        assert 0.9 * d.ten_length[m.tendon(t).id] < polyline <= d.ten_length[m.tendon(t).id] + 1e-12


def test_variants_differ_only_as_specified(legs, quick_cfg):
    """Undo exactly the edits the spec lists; the result must equal the in-air model in every
    compiled array (inertias, tendon and actuator constants, names, options)."""
    plant = quick_cfg["plant"]
    base = model_arrays(legs["in_air"].model)
    air = plant["variants"]["in_air"]
    for variant in ("gantry", "heavy"):
        spec = build_spec(variant, plant)
        for slide in ("chassis_x", "chassis_z"):
            joint = spec.joint(slide)
            if joint is not None:
                spec.delete(joint)
        spec.body("chassis").pos = [0.0, 0.0, air["chassis_z"]]
        spec.geom("chassis_box").mass = air["chassis_mass"]
        undone = model_arrays(spec.compile())
        assert undone.keys() == base.keys()
        different = [k for k in base if base[k].shape != undone[k].shape
                     or not np.array_equal(base[k], undone[k], equal_nan=True)]
        assert different == [], f"{variant} differs from in_air beyond the spec: {different}"
        # And the edited model really is different before undoing.
        assert legs[variant].model.nq > legs["in_air"].model.nq


def test_variant_edits_have_the_specified_values(legs, quick_cfg):
    variants = quick_cfg["plant"]["variants"]
    z_of = {v: legs[v].model.body("chassis").pos[2] for v in VARIANTS}
    assert z_of == pytest.approx({"in_air": 0.10, "gantry": -0.20, "heavy": 0.10})
    assert legs["in_air"].model.nq == 2
    assert [legs["gantry"].model.joint(i).name for i in range(4)] == ["chassis_x", "chassis_z", "hip", "knee"]
    assert [legs["heavy"].model.joint(i).name for i in range(3)] == ["chassis_z", "hip", "knee"]
    expected = {("gantry", "chassis_x"): ([1, 0, 0], 10.0, None), ("gantry", "chassis_z"): ([0, 0, 1], 5.0, (0.01, 10.0)),
                ("heavy", "chassis_z"): ([0, 0, 1], 3.0, None)}
    for (variant, name), (axis, friction, springdamper) in expected.items():
        m = legs[variant].model
        j = m.joint(name)
        assert j.type[0] == mujoco.mjtJoint.mjJNT_SLIDE and j.limited[0] == 0
        np.testing.assert_array_equal(j.axis, axis)
        assert m.body(j.bodyid[0]).name == "chassis"
        assert m.dof_frictionloss[j.dofadr[0]] == friction
        k, b = m.jnt_stiffness[j.id], m.dof_damping[j.dofadr[0]]
        if springdamper is None:
            assert k == 0.0 and b == 0.0
        else:
            # MuJoCo turns (time constant tc, damping ratio r) into k = M/(tc r)^2 and b = 2M/tc
            # for the joint's effective mass M, so b/k = 2 tc r^2 whatever M is.
            tc, r = springdamper
            assert list(variants[variant]["slide_z"]["springdamper"]) == [tc, r]
            assert k > 0 and b / k == pytest.approx(2 * tc * r**2, rel=1e-9)
            assert m.qpos_spring[j.qposadr[0]] == 0.0  # the spring rests at the lowered height
    assert legs["heavy"].model.body("chassis").mass[0] == pytest.approx(10.0)


def test_in_air_foot_never_reaches_the_floor_but_gantry_foot_does(legs):
    grid = [(h, k) for h in np.linspace(-np.pi / 3, np.pi / 3, 13) for k in np.linspace(-np.pi / 2, 0, 10)]
    leg = legs["in_air"]
    d = mujoco.MjData(leg.model)
    lowest = np.inf
    for q in grid:
        set_hinges(leg, d, q)
        assert d.ncon == 0, q
        lowest = min(lowest, d.site("foot").xpos[2] - LINK_RADIUS)
    assert lowest > FLOOR_Z
    leg = legs["gantry"]
    d = mujoco.MjData(leg.model)
    set_hinges(leg, d, [0.0, 0.0])
    floor = leg.model.geom("floor").id
    touching = {leg.model.geom(g).name for c in d.contact[: d.ncon] for g in (c.geom1, c.geom2) if g != floor}
    assert "shank_link" in touching
    assert d.site("foot").xpos[2] < FLOOR_Z


@pytest.mark.parametrize("variant", VARIANTS)
def test_stepping_is_deterministic(legs, variant):
    leg = legs[variant]
    ctrl = np.random.default_rng(3).uniform(0, 1, (300, 3))
    runs = []
    for _ in range(2):
        d = mujoco.MjData(leg.model)
        qpos = []
        for c in ctrl:
            d.ctrl[:] = c
            mujoco.mj_step(leg.model, d)
            qpos.append(d.qpos.copy())
        runs.append((np.array(qpos), chassis_position(leg, d), tendon_lengths(d)))
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a, b)
    assert np.all(np.isfinite(runs[0][0])) and np.ptp(runs[0][0][:, leg.hinge_qpos], axis=0).min() > 0.05


def test_unknown_variant_names_the_allowed_ones(quick_cfg):
    with pytest.raises(ValueError, match=r"unknown plant variant 'moon'.*\['gantry', 'heavy', 'in_air'\]"):
        Leg.load("moon", quick_cfg["plant"])


def test_heavy_chassis_sinks_until_the_leg_stands(legs):
    """The heavy variant's free z slide: with no activation the 10 kg chassis falls and the leg
    ends on the floor, below its start; the in-air chassis is welded and stays put."""
    for variant, should_fall in (("heavy", True), ("in_air", False)):
        leg = legs[variant]
        d = mujoco.MjData(leg.model)
        mujoco.mj_forward(leg.model, d)
        z0 = chassis_position(leg, d)[2]
        for _ in range(400):
            mujoco.mj_step(leg.model, d)
        drop = z0 - chassis_position(leg, d)[2]
        if should_fall:
            assert drop > 0.05 and d.ncon > 0
        else:
            assert drop == 0.0


@pytest.mark.parametrize("variant", VARIANTS)
def test_chassis_from_qpos_equals_forward_kinematics(legs, variant):
    """The simulator reads the chassis from logged qpos; it must be the body's world position."""
    leg = legs[variant]
    d = mujoco.MjData(leg.model)
    rows, xpos = [], []
    for c in np.random.default_rng(8).uniform(0, 1, (300, 3)):
        d.ctrl[:] = c
        mujoco.mj_step(leg.model, d)
        mujoco.mj_kinematics(leg.model, d)  # xpos after mj_step belongs to the state before it
        rows.append(d.qpos.copy())
        xpos.append(chassis_position(leg, d))
    rows = np.array(rows)
    np.testing.assert_allclose(leg.chassis_from_qpos(rows), np.array(xpos), rtol=0, atol=1e-12)
    moved = np.ptp(np.array(xpos), axis=0)
    assert (moved.max() > 1e-3) == (variant != "in_air")
    rows[5] = np.nan  # a diverged row must not come back as a position
    out = leg.chassis_from_qpos(rows)
    assert np.all(np.isnan(out[5])) and np.all(np.isfinite(np.delete(out, 5, axis=0)))


# shared/spec/plant.md, "Link inertia of the published simulation": what MuJoCo 2.1.0 computed
# (published) and what MuJoCo 4 computes from the geometry (exact), written out independently.
PUBLISHED_LINKS = {
    "thigh": (3.7671402, (0, 0, -0.230091), (0.7071068, 0, 0, 0.7071068), (0.106331, 0.105831, 0.0045105)),
    "shank": (3.6452025, (0.156009, 0, -0.156009), (0.2705981, 0.6532815, 0.6532815, 0.2705981),
              (0.0961855, 0.0956855, 0.004387)),
}
EXACT_LINKS = {"thigh": (3.8625661, (0.1140583, 0.1135583, 0.0045298)),
               "shank": (3.7406284, (0.103402, 0.102902, 0.0044063))}


@pytest.mark.parametrize("variant", ["in_air", "gantry", "heavy"])
def test_link_inertia_options_compile_to_the_spec_values(quick_cfg, variant):
    assert quick_cfg["plant"]["link_inertia"] == "published"  # the default reproduces the paper's system
    pub = build_model(variant, quick_cfg["plant"])
    exact = build_model(variant, {**quick_cfg["plant"], "link_inertia": "exact"})
    for link, (mass, ipos, iquat, inertia) in PUBLISHED_LINKS.items():
        b = pub.body(link)
        assert b.mass[0] == pytest.approx(mass, abs=1e-7)
        np.testing.assert_allclose(b.ipos, ipos, atol=1e-7)
        np.testing.assert_allclose(b.iquat, np.array(iquat) / np.linalg.norm(iquat), atol=1e-7)
        np.testing.assert_allclose(b.inertia, inertia, atol=1e-7)
        e_mass, e_inertia = EXACT_LINKS[link]
        assert exact.body(link).mass[0] == pytest.approx(e_mass, abs=1e-6)
        np.testing.assert_allclose(exact.body(link).inertia, e_inertia, atol=1e-6)
    # Everything else is the same model: the chassis agrees exactly; the muscles' length ranges,
    # which the compiler finds by simulating the leg, agree to 1e-5 m (the inertia moves them).
    assert pub.body("chassis").mass[0] == exact.body("chassis").mass[0]
    np.testing.assert_allclose(pub.actuator_lengthrange, exact.actuator_lengthrange, rtol=0, atol=1e-5)
    with pytest.raises(ValueError, match="plant.link_inertia 'approx' unknown"):
        build_model(variant, {**quick_cfg["plant"], "link_inertia": "approx"})


def _model_bytes(model: mujoco.MjModel) -> bytes:
    buf = np.zeros(mujoco.mj_sizeModel(model), np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    return buf.tobytes()


@pytest.mark.parametrize("variant", VARIANTS)
def test_hinge_and_muscle_settings_come_from_the_config(quick_cfg, variant):
    """plant.hinges and plant.muscle_force: their defaults compile to the very model leg.xml
    alone gives (the same bytes, so the same numbers), and an override reaches both hinges and
    every muscle's gain and bias."""
    plain = {k: v for k, v in quick_cfg["plant"].items() if k not in ("hinges", "muscle_force")}
    assert _model_bytes(build_spec(variant, quick_cfg["plant"]).compile()) == _model_bytes(build_spec(variant, plain).compile())
    edited = {**quick_cfg["plant"], "hinges": {"damping": 2.5, "frictionloss": 0.5}, "muscle_force": 3000.0}
    m = build_spec(variant, edited).compile()
    for name in ("hip", "knee"):
        dof = m.joint(name).dofadr[0]
        assert m.dof_damping[dof] == 2.5 and m.dof_frictionloss[dof] == 0.5
    assert np.all(m.actuator_gainprm[:, 2] == 3000.0) and np.all(m.actuator_biasprm[:, 2] == 3000.0)
    base = build_spec(variant, quick_cfg["plant"]).compile()
    for prm in ("actuator_gainprm", "actuator_biasprm"):
        np.testing.assert_array_equal(np.delete(getattr(m, prm), 2, axis=1), np.delete(getattr(base, prm), 2, axis=1))
