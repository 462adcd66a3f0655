"""Rerun recordings rebuilt from raw logs: read back with the chunk reader and checked against the logs.

The logs here are small synthetic tables in the real RAW_SCHEMA / METRICS_SCHEMA (seeded), so
each test knows exactly what a recording must contain. The foot position is checked against
forward kinematics written out from shared/spec/plant.md, independent of MuJoCo.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from scipy.spatial.transform import Rotation

from g2p import palette
from g2p.artifacts import schema as S
from g2p.artifacts.parquet import write_table
from g2p.record import RecordError, record_run, record_summary, sample_set
from g2p.record.cli import record_command, resolve_target
from g2p.record.logs import LEARNER, Track, spread_conditions
from g2p.record.readback import read_entities
from g2p.record.run import FRAME, TIME
from g2p.record.settings import check, sample_refinements

# The leg of shared/spec/plant.md: hip 0.5 m above the chassis body, thigh 0.5 m, foot site at
# (0.34, 0, -0.34) in the shank frame, knee reference -45 deg.
HIP_ABOVE_CHASSIS = 0.5
THIGH = 0.5
FOOT_IN_SHANK = (0.34, -0.34)
KNEE_REF = -math.pi / 4
IN_AIR_Z, GANTRY_Z = 0.10, -0.20
FLOAT32_TOL = 1e-5  # m; Rerun stores positions as float32

N = 203          # frames per synthetic run (not a multiple of either stride)
POSE_EVERY, SIGNAL_EVERY = 8, 4


def foot_fk(q: np.ndarray, chassis_xz: np.ndarray) -> np.ndarray:
    """World foot position (F, 3) from hinge angles (F, 2) and chassis (x, z) (F, 2), planar in x-z."""
    def ry(a, x, z):  # rotation about +y: x' = x cos a + z sin a, z' = -x sin a + z cos a
        return x * np.cos(a) + z * np.sin(a), -x * np.sin(a) + z * np.cos(a)

    sx, sz = ry(q[:, 1] - KNEE_REF, *FOOT_IN_SHANK)
    fx, fz = ry(q[:, 0], sx, sz - THIGH)
    return np.stack([chassis_xz[:, 0] + fx, np.zeros(len(q)), chassis_xz[:, 1] + HIP_ABOVE_CHASSIS + fz], axis=1)


def _run(rng, experiment, trial, controller, *, condition="", value=float("nan"), map_="main", refinement=0,
         plant="in_air", dt=0.005, n=N, correction=0.0, diverged=False):
    """Columns of one synthetic run; closed loop commands desired velocity + `correction` * sin."""
    f = np.arange(n)
    t = (f + 1) * dt
    q_des = np.stack([0.6 * np.sin(2 * np.pi * t / 0.5), -0.8 + 0.5 * np.sin(2 * np.pi * t / 0.5 + 1.0)], axis=1)
    q = q_des + rng.normal(0.0, 0.05, q_des.shape)
    act = rng.uniform(0.0, 1.0, (n, 3))
    act[0, 0], act[POSE_EVERY, 0] = 0.0, 1.0  # known tendon colours at the first two drawn frames
    qd_des = np.gradient(q_des, axis=0) / dt
    corr = correction * np.stack([np.sin(3 * t), np.cos(3 * t)], axis=1)
    if plant == "gantry":
        chassis = np.stack([0.002 * f, GANTRY_Z + 0.01 * np.sin(t)], axis=1)
    else:
        chassis = np.tile([0.0, IN_AIR_Z], (n, 1))
    cols = {S.EXPERIMENT: [experiment] * n, S.TRIAL: [trial] * n, S.CONTROLLER: [controller] * n,
            S.CONDITION: [condition] * n, S.CONDITION_VALUE: [value] * n, S.MAP: [map_] * n,
            S.REFINEMENT: [refinement] * n, S.PLANT: [plant] * n, S.FRAME_INDEX: f.astype(np.int32), S.TIMESTAMP: t}
    for group, arr in ((S.Q_DES, q_des), (S.Q, q), (S.ACT, act), (S.QD_CMD, qd_des + corr), (S.CHASSIS, chassis)):
        for i, c in enumerate(group):
            cols[c] = arr[:, i].copy()
    if diverged:
        for c in S.Q:
            cols[c][n // 2:] = np.nan
    cols[S.DIVERGED] = np.full(n, diverged)
    return cols


def write_raw(path: Path, runs: list[dict], diverged_notes: list | None = None) -> Path:
    """Write the runs as a raw log; their signals are rounded in place to the logged precision, so
    the tests compare recordings with exactly what the log holds."""
    schema = S.RAW_SCHEMA
    if LEARNER not in schema.names:  # logs from before the learner column
        schema = schema.insert(schema.get_field_index(S.TRIAL) + 1, pa.field(LEARNER, pa.int32()))
    for r in runs:
        for c in S.SIGNALS:
            r[c] = np.asarray(r[c], dtype=S.RAW_SCHEMA.field(c).type.to_pandas_dtype()).astype(float)
        r.setdefault(LEARNER, np.zeros(len(r[S.TRIAL]), np.int32))
        r.setdefault(S.QD_CMD_OUTSIDE, np.zeros(len(r[S.TRIAL]), bool))
        if S.DIVERGENCE_REASON in schema.names:  # the reason is in the file's note (logs.py reads either)
            r.setdefault(S.DIVERGENCE_REASON, [""] * len(r[S.TRIAL]))
    table = pa.concat_tables([pa.Table.from_pydict(r, schema=schema) for r in runs])
    return write_table(table, path, {"g2p.diverged": json.dumps(diverged_notes or [])})


@pytest.fixture
def rcfg(cfg):
    cfg["record"]["decimate"] = {"pose_every": POSE_EVERY, "signal_every": SIGNAL_EVERY, "across_refinements": 1}
    return cfg


@pytest.fixture
def cyclical_log(tmp_path):
    rng = np.random.default_rng(7)
    runs = [_run(rng, "cyclical", 0, "open"), _run(rng, "cyclical", 0, "closed", correction=0.3),
            _run(rng, "cyclical", 1, "open"), _run(rng, "cyclical", 1, "closed", correction=0.3)]
    return write_raw(tmp_path / "runs" / "cyclical" / "shard_000.parquet", runs), runs


def unpack(packed: int) -> list[int]:
    """A Rerun colour (0xRRGGBBAA) as [r, g, b, a]."""
    return [(packed >> s) & 0xFF for s in (24, 16, 8, 0)]


def _rows(n: int, every: int) -> int:
    return -(-n // every)


def test_entity_paths_and_rows_per_timeline(rcfg, cyclical_log, tmp_path):
    path, runs = cyclical_log
    out = record_run(rcfg, [path], "cyclical", 0, tmp_path / "rec.rrd")
    ents = read_entities(out)
    for run in ("open", "closed"):
        for e in ("chassis", "thigh", "shank", "foot", "ghost/thigh", "ghost/shank",
                  "tendons/T0", "tendons/T1", "tendons/T2"):
            ent = ents[f"/world/{run}/{e}"]
            assert set(ent.index) == {FRAME, TIME}
            assert ent.rows == _rows(N, POSE_EVERY)
            np.testing.assert_array_equal(ent.index[FRAME], np.arange(0, N, POSE_EVERY))
            np.testing.assert_allclose(ent.index[TIME], (np.arange(0, N, POSE_EVERY) + 1) * 0.005, atol=1e-9)
        for c in ("q_hip", "q_knee", "act_0", "act_1", "act_2", "error"):
            ent = ents[f"/signals/{run}/{c}"]
            assert ent.rows == _rows(N, SIGNAL_EVERY)
            assert set(ent.index) == {FRAME, TIME}
        # Static geometry under the moving bodies: link capsules and wrapping cylinders.
        assert "Capsules3D:lengths" in ents[f"/world/{run}/thigh/thigh_link"].static
        assert "Cylinders3D:radii" in ents[f"/world/{run}/shank/knee_cylinder"].static
        assert "Boxes3D:half_sizes" in ents[f"/world/{run}/chassis/chassis_box"].static
        # Capsules start at the lower cap centre: the shank link runs from the knee to the foot.
        link = ents[f"/world/{run}/shank/shank_link"].static
        start, length = np.array(link["Capsules3D:translations"][0]), link["Capsules3D:lengths"][0]
        end = start + Rotation.from_quat(link["Capsules3D:quaternions"][0]).apply([0.0, 0.0, length])
        foot_site = [FOOT_IN_SHANK[0], 0.0, FOOT_IN_SHANK[1]]
        np.testing.assert_allclose(sorted([start.tolist(), end.tolist()]), [[0.0, 0.0, 0.0], foot_site], atol=FLOAT32_TOL)
    assert ents["/signals/desired/q_des_hip"].rows == _rows(N, SIGNAL_EVERY)
    assert "/signals/closed/qd_corr_hip" in ents and "/signals/open/qd_corr_hip" not in ents
    assert "/signals/open/chassis_x" not in ents  # no slide on the in-air plant
    assert "Boxes3D:half_sizes" in ents["/world/floor"].static
    assert "TextDocument:text" in ents["/info"].static
    # Signals are the logged values at the kept frames.
    keep = np.arange(0, N, SIGNAL_EVERY)
    np.testing.assert_allclose(ents["/signals/closed/q_knee"].array("Scalars:scalars"), runs[1][S.Q[1]][keep])
    err = np.mean([np.abs(runs[0][d] - runs[0][a]) for d, a in zip(S.Q_DES, S.Q)], axis=0)[keep]
    np.testing.assert_allclose(ents["/signals/open/error"].array("Scalars:scalars"), err)
    # The closed loop's correction is recovered from commanded minus desired velocity, up to the
    # log's rounding of the angles (amplified by 1/dt in the derivative).
    t = (keep + 1) * 0.005
    np.testing.assert_allclose(ents["/signals/closed/qd_corr_hip"].array("Scalars:scalars"), 0.3 * np.sin(3 * t),
                               atol=5e-5)


def test_posed_leg_matches_the_logged_angles(rcfg, cyclical_log, tmp_path):
    path, runs = cyclical_log
    ents = read_entities(record_run(rcfg, [path], "cyclical", 0, tmp_path / "rec.rrd"))
    keep = np.arange(0, N, POSE_EVERY)
    spacing = rcfg["record"]["layout"]["run_spacing"]
    names_z = []
    for i, (name, run) in enumerate((("open", runs[0]), ("closed", runs[1]))):
        q = np.column_stack([run[c] for c in S.Q])[keep]
        q_des = np.column_stack([run[c] for c in S.Q_DES])[keep]
        ch = np.column_stack([run[c] for c in S.CHASSIS])[keep]
        foot = ents[f"/world/{name}/foot"].array("Points3D:positions")
        np.testing.assert_allclose(foot, foot_fk(q, ch), atol=FLOAT32_TOL)
        # The body transforms compose to the same foot: shank pose applied to the foot site.
        shank_t = ents[f"/world/{name}/shank"].array("Transform3D:translation")
        shank_q = ents[f"/world/{name}/shank"].array("Transform3D:quaternion")  # x, y, z, w
        angle = 2 * np.arctan2(shank_q[:, 1], shank_q[:, 3])  # rotation about +y
        np.testing.assert_allclose(angle, q[:, 0] + q[:, 1] - KNEE_REF, atol=1e-5)
        fx = shank_t[:, 0] + FOOT_IN_SHANK[0] * np.cos(angle) + FOOT_IN_SHANK[1] * np.sin(angle)
        np.testing.assert_allclose(fx, foot[:, 0], atol=FLOAT32_TOL)
        # The ghost is posed from the desired angles.
        ghost_q = ents[f"/world/{name}/ghost/shank"].array("Transform3D:quaternion")
        np.testing.assert_allclose(2 * np.arctan2(ghost_q[:, 1], ghost_q[:, 3]), q_des.sum(axis=1) - KNEE_REF,
                                   atol=1e-5)
        # Legs stand side by side along y.
        offset = ents[f"/world/{name}"].static["Transform3D:translation"][0]
        np.testing.assert_allclose(offset, [0.0, i * spacing, 0.0])
        # Each leg's name rides above its chassis on a dot of its plot colour, each further leg's
        # higher by the stagger (the camera looks along the row: one height would overlap them).
        label = ents[f"/world/{name}/chassis/name"].static
        assert label["Points3D:labels"] == [name] and label["Points3D:show_labels"] in (True, [True])
        names_z.append(label["Points3D:positions"][0][2])
    lc = rcfg["record"]["layout"]
    assert lc["label_stagger"] > 0
    np.testing.assert_allclose(np.diff(names_z), lc["label_stagger"], atol=FLOAT32_TOL)
    assert names_z[0] > lc["label_lift"]  # above the chassis box's top, not at its centre


@pytest.mark.parametrize("key", ["layout.run_spacing", "layout.label_lift", "layout.label_stagger",
                                 "style.label_dot_radius", "pose_tolerance", "camera.distance"])
@pytest.mark.parametrize("value", [-0.1, True, float("nan"), float("inf"), "0.3"])
def test_record_layout_numbers_refused_by_key(cfg, key, value):
    """The record settings check (run by `g2p record` before anything is read) refuses a bad
    length with its key and what is allowed; a radius or tolerance must be > 0, a lift, spacing or
    camera distance >= 0."""
    from g2p.record import settings

    *section, name = key.split(".")
    (cfg["record"][section[0]] if section else cfg["record"])[name] = value
    allowed = "> 0" if key.startswith("style.") or key == "pose_tolerance" else ">= 0"
    with pytest.raises(RecordError, match=rf"config key record\.{key}: .*allowed: a finite number {allowed}"):
        settings.check(cfg)


def test_tendon_paths_run_through_wrap_points_coloured_by_activation(rcfg, cyclical_log, tmp_path):
    path, runs = cyclical_log
    ents = read_entities(record_run(rcfg, [path], "cyclical", 0, tmp_path / "rec.rrd"))
    t0 = ents["/world/open/tendons/T0"]
    strips = t0.data["LineStrips3D:strips"]
    first = np.array(strips[0][0])
    # T0 starts at the chassis site M0 (0.40, 0, 1.8) above the chassis body and ends on the shank.
    np.testing.assert_allclose(first[0], [0.40, 0.0, IN_AIR_Z + 1.8], atol=FLOAT32_TOL)
    assert first.shape[0] >= 5  # M0, hip wrap, thigh via, knee wrap, shank via (+ tangent points)
    colours = [c[0] for c in t0.data["LineStrips3D:colors"]]
    idle = rcfg["record"]["style"]["tendon_idle"]
    full = list(palette.rgb(rcfg["palette"]["muscles"][0]))  # the palette's first muscle colour
    assert unpack(colours[0])[:3] == idle        # act_0 = 0 at frame 0
    assert unpack(colours[1])[:3] == full        # act_0 = 1 at frame POSE_EVERY
    # The first leg's tendons carry their names as the 3-D view's key; the other leg's do not.
    assert t0.static["LineStrips3D:labels"] == ["T0"]
    assert "LineStrips3D:labels" not in ents["/world/closed/tendons/T0"].static


def test_gantry_chassis_slides_and_displacement(rcfg, tmp_path):
    rng = np.random.default_rng(3)
    runs = [_run(rng, "gantry", 0, "open", plant="gantry"), _run(rng, "gantry", 0, "closed", plant="gantry")]
    path = write_raw(tmp_path / "g.parquet", runs)
    ents = read_entities(record_run(rcfg, [path], "gantry", 0, tmp_path / "g.rrd"))
    keep = np.arange(0, N, POSE_EVERY)
    ch = np.column_stack([runs[0][c] for c in S.CHASSIS])[keep]
    pos = ents["/world/open/chassis"].array("Transform3D:translation")
    np.testing.assert_allclose(pos[:, [0, 2]], ch, atol=FLOAT32_TOL)
    q = np.column_stack([runs[0][c] for c in S.Q])[keep]
    np.testing.assert_allclose(ents["/world/open/foot"].array("Points3D:positions"), foot_fk(q, ch), atol=FLOAT32_TOL)
    sig = ents["/signals/open/chassis_x"]
    np.testing.assert_allclose(sig.array("Scalars:scalars"), runs[0][S.CHASSIS[0]][::SIGNAL_EVERY])


def test_log_from_another_plant_is_refused(rcfg, tmp_path):
    run = _run(np.random.default_rng(0), "cyclical", 0, "open")
    run[S.CHASSIS[1]] = run[S.CHASSIS[1]] + 0.3  # an in-air chassis cannot move
    path = write_raw(tmp_path / "bad.parquet", [run])
    with pytest.raises(RecordError, match="cannot be reached by plant variant 'in_air'"):
        record_run(rcfg, [path], "cyclical", 0, tmp_path / "bad.rrd")
    assert not (tmp_path / "bad.rrd").exists()


def test_diverged_run_fails_with_a_clear_message_and_no_file(rcfg, tmp_path):
    rng = np.random.default_rng(1)
    runs = [_run(rng, "cyclical", 0, "open"), _run(rng, "cyclical", 0, "closed", diverged=True)]
    path = write_raw(tmp_path / "d.parquet", runs, [["cyclical/trial 0/closed", "mjWARN_BADQACC at step 101"]])
    with pytest.raises(RecordError, match=r"closed.*diverged \(mjWARN_BADQACC at step 101\)"):
        record_run(rcfg, [path], "cyclical", 0, tmp_path / "d.rrd")
    assert list(tmp_path.glob("*.rrd")) == [] and list(tmp_path.glob(".*tmp")) == []


def test_default_set_leaves_a_diverged_leg_out_but_never_writes_an_empty_file(rcfg, tmp_path):
    rng = np.random.default_rng(1)
    runs = [_run(rng, "delay", 0, "open"), _run(rng, "delay", 0, "closed", condition="delay=0", value=0.0),
            _run(rng, "delay", 0, "closed", condition="delay=20", value=20.0, diverged=True)]
    path = write_raw(tmp_path / "d.parquet", runs, [["delay/trial 0/closed/delay=20", "mjWARN_BADQACC at step 90"]])
    ents = read_entities(record_run(rcfg, [path], "delay", 0, tmp_path / "d.rrd", diverged="skip"))
    assert "/world/closed_delay_0/foot" in ents and not any("delay_20" in p for p in ents)
    assert "Left out: cannot record delay/trial 0/closed/delay=20" in ents["/info"].static["TextDocument:text"][0]
    with pytest.raises(RecordError, match="diverged"):
        record_run(rcfg, [path], "delay", 0, tmp_path / "f.rrd")  # the default policy fails
    only = write_raw(tmp_path / "o.parquet", [runs[2]])
    with pytest.raises(RecordError, match="nothing to record for delay trial 0"):
        record_run(rcfg, [only], "delay", 0, tmp_path / "o.rrd", diverged="skip")
    assert not (tmp_path / "f.rrd").exists() and not (tmp_path / "o.rrd").exists()


def test_missing_logs_trials_and_experiments_are_named(rcfg, cyclical_log, tmp_path):
    path, _ = cyclical_log
    with pytest.raises(RecordError, match=r"trial 9 .* not in its raw logs; logged trials: \[0, 1\]"):
        record_run(rcfg, [path], "cyclical", 9, tmp_path / "x.rrd")
    with pytest.raises(RecordError, match="refinement"):
        record_run(rcfg, [path], "cyclical", 0, tmp_path / "x.rrd", refinements=[2])
    with pytest.raises(RecordError, match="does not exist"):
        record_run(rcfg, [tmp_path / "nope.parquet"], "cyclical", 0, tmp_path / "x.rrd")
    with pytest.raises(RecordError, match="unknown experiment 'nope'"):
        record_run(rcfg, [path], "nope", 0, tmp_path / "x.rrd")
    with pytest.raises(RecordError, match="hold runs of"):
        record_run(rcfg, [path], "gantry", 0, tmp_path / "x.rrd")
    assert not list(tmp_path.glob("*.rrd"))


def _refinement_log(tmp_path, refinements=(1, 2, 3), n=N):
    rng = np.random.default_rng(5)
    rows = [("open", "ol_map"), ("closed", "cl_map"), ("open", "cl_map"), ("closed", "ol_map")]
    runs = [_run(rng, "switched_maps", 0, c, condition="babbling=60s", value=60.0, map_=m, refinement=r, n=n,
                 correction=0.2 if c == "closed" else 0.0)
            for r in refinements for c, m in rows]
    return write_raw(tmp_path / "runs" / "switched_maps" / "shard_000.parquet", runs), runs


def test_refinements_play_one_after_another(rcfg, tmp_path):
    path, runs = _refinement_log(tmp_path)
    ents = read_entities(record_run(rcfg, [path], "switched_maps", 0, tmp_path / "s.rrd", refinements=[1, 3]))
    legs = {p.split("/")[2] for p in ents if p.startswith("/world/") and p.count("/") >= 3}
    # One condition for all rows, so it is left out of the names.
    assert legs == {"open_ol_map", "closed_cl_map", "open_cl_map", "closed_ol_map"}
    foot = ents["/world/closed_ol_map/foot"]
    per_block = np.arange(0, N, POSE_EVERY)
    np.testing.assert_array_equal(foot.index[FRAME], np.concatenate([per_block, N + per_block]))
    t_end = N * 0.005
    np.testing.assert_allclose(foot.index[TIME], np.concatenate([(per_block + 1) * 0.005,
                                                                 t_end + (per_block + 1) * 0.005]), atol=1e-9)
    # The second block is refinement 3's log: its closed/ol_map run is runs[2 * 4 + 3].
    r3 = runs[11]
    q = np.column_stack([r3[c] for c in S.Q])[per_block]
    ch = np.column_stack([r3[c] for c in S.CHASSIS])[per_block]
    np.testing.assert_allclose(foot.array("Points3D:positions")[len(per_block):], foot_fk(q, ch), atol=FLOAT32_TOL)
    ref = ents["/signals/refinement"].array("Scalars:scalars")
    assert set(ref[: _rows(N, SIGNAL_EVERY)]) == {1.0} and set(ref[_rows(N, SIGNAL_EVERY):]) == {3.0}
    assert "/signals/closed_ol_map/qd_corr_knee" in ents


def test_refinement_missing_for_one_leg_is_refused(rcfg, tmp_path):
    path, runs = _refinement_log(tmp_path, refinements=(1, 2))
    write_raw(path, runs[:-1])  # drop refinement 2's closed/ol_map run
    with pytest.raises(RecordError, match=r"closed ol_map: logged at refinements \[1\]"):
        record_run(rcfg, [path], "switched_maps", 0, tmp_path / "s.rrd")


def _metrics(experiment, rows):
    cols = {f.name: [] for f in S.METRICS_SCHEMA}
    for r in rows:
        base = {S.EXPERIMENT: experiment, S.CONDITION: "", S.CONDITION_VALUE: float("nan"), S.MAP: "main",
                S.REFINEMENT: 0, S.PLANT: "in_air", S.RMSE_HIP: 0.0, S.RMSE_KNEE: 0.0, S.N_FRAMES: N,
                S.FORWARD_TRAVEL: 0.0, S.CHASSIS_DROP: 0.0, S.DIVERGED: False, S.DIVERGENCE_REASON: "", LEARNER: 0}
        base.update(r)
        for k in cols:
            cols[k].append(base.get(k))  # columns a summary does not read stay null
    return pa.Table.from_pydict(cols, schema=S.METRICS_SCHEMA)


def test_summary_of_an_evaluation_experiment(rcfg, tmp_path):
    rows = [{S.TRIAL: t, S.CONTROLLER: c, S.ERROR: e, S.CONDITION: cond}
            for t in range(4) for c, cond, e in (("open", "", 0.5 + t), ("closed", "delay=0", 0.1 * t),
                                                 ("closed", "delay=10", 0.2 + t))]
    rows[-1][S.DIVERGED], rows[-1][S.ERROR] = True, float("nan")  # trial 3, delay=10 diverged
    path = write_table(_metrics("delay", rows), tmp_path / "delay.parquet", {})
    ents = read_entities(record_summary(rcfg, path, "delay", tmp_path / "sum.rrd"))
    e_open = ents["/error/open/mean"]  # one learner (no learner column): the mean is its value, sd 0
    np.testing.assert_array_equal(e_open.index["trial"], [0, 1, 2, 3])
    np.testing.assert_allclose(e_open.array("Scalars:scalars"), [0.5, 1.5, 2.5, 3.5])
    np.testing.assert_allclose(ents["/error/open/sd"].array("Scalars:scalars"), [[v, v] for v in (0.5, 1.5, 2.5, 3.5)])
    np.testing.assert_allclose(ents["/error/open/learner_0"].array("Scalars:scalars"), [0.5, 1.5, 2.5, 3.5])
    np.testing.assert_array_equal(ents["/error/closed_delay_10/mean"].index["trial"], [0, 1, 2])  # diverged left out
    text = ents["/info"].static["TextDocument:text"][0]
    assert "| closed | main | delay=10 | 0 | 1.2000 ± 1.0000 | 3 | 1 |" in text


def test_summary_of_a_learning_study_per_refinement(rcfg, tmp_path):
    rows = [{S.TRIAL: t, S.CONTROLLER: c, S.MAP: m, S.REFINEMENT: r, S.ERROR: base / r + 0.01 * t,
             S.CONDITION: "babbling=60s"}
            for t in range(3) for r in (1, 2, 3)
            for c, m, base in (("open", "ol_map", 0.6), ("closed", "cl_map", 0.2), ("open", "cl_map", 0.4))]
    path = write_table(_metrics("switched_maps", rows), tmp_path / "sm.parquet", {})
    ents = read_entities(record_summary(rcfg, path, "switched_maps", tmp_path / "sum.rrd"))
    mean = ents["/error/open_ol_map/mean"]  # one condition for all rows: left out of the names
    np.testing.assert_array_equal(mean.index["refinement"], [1, 2, 3])
    np.testing.assert_allclose(mean.array("Scalars:scalars"), [0.6 / r + 0.01 for r in (1, 2, 3)])
    sd = np.std([0.0, 0.01, 0.02])
    np.testing.assert_allclose(ents["/error/open_ol_map/sd"].array("Scalars:scalars"),
                               [[0.6 / r + 0.01 - sd, 0.6 / r + 0.01 + sd] for r in (1, 2, 3)])
    per_trial = ents["/error/closed_cl_map/trial_2"]
    np.testing.assert_allclose(per_trial.array("Scalars:scalars"), [0.2 / r + 0.02 for r in (1, 2, 3)])
    # Per-trial lines are the row's colour tinted; the mean and sd lines carry the legend names.
    tint = rcfg["record"]["summary"]["member_tint"]
    green = np.array(palette.rgb(rcfg["palette"]["ol_with_cl_map"]))
    assert unpack(ents["/error/open_cl_map/trial_0"].static["SeriesLines:colors"][0])[:3] == \
        np.round(green + tint * (255 - green)).astype(int).tolist()
    assert ents["/error/open_ol_map/mean"].static["SeriesLines:names"] == ["open ol_map"]


def test_summary_without_metrics_or_with_every_run_diverged(rcfg, tmp_path):
    with pytest.raises(RecordError, match="does not exist"):
        record_summary(rcfg, tmp_path / "none.parquet", "cyclical", tmp_path / "s.rrd")
    rows = [{S.TRIAL: 0, S.CONTROLLER: "open", S.ERROR: float("nan"), S.DIVERGED: True}]
    path = write_table(_metrics("cyclical", rows), tmp_path / "c.parquet", {})
    with pytest.raises(RecordError, match="every run .* diverged"):
        record_summary(rcfg, path, "cyclical", tmp_path / "s.rrd")
    assert not (tmp_path / "s.rrd").exists()


def test_recordings_verify_and_carry_a_blueprint(rcfg, cyclical_log, tmp_path):
    import rerun.chunk as rrc

    path, _ = cyclical_log
    run = record_run(rcfg, [path], "cyclical", 1, tmp_path / "r.rrd")
    summary = record_summary(rcfg, write_table(_metrics("cyclical", [{S.TRIAL: 0, S.CONTROLLER: "open", S.ERROR: 0.3}]),
                                               tmp_path / "m.parquet", {}), "cyclical", tmp_path / "s.rrd")
    for f in (run, summary):
        assert len(rrc.RrdReader(str(f)).blueprints()) == 1
    rerun = [sys.executable, "-m", "rerun_cli"]
    res = subprocess.run([*rerun, "rrd", "verify", str(run), str(summary)], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert "2 files verified without error" in res.stdout + res.stderr


def test_sweep_recordings_keep_conditions_spread_evenly():
    tracks = [Track("open", "", "main")] + [Track("closed", f"delay={d}", "main") for d in range(0, 21, 2)]
    kept = [t.condition for t in spread_conditions(tracks, 3)]
    assert kept == ["", "delay=0", "delay=10", "delay=20"]
    assert len(spread_conditions(tracks, None)) == len(tracks)


def test_default_sample_and_config_errors(cfg):
    s = sample_set(cfg)
    runs = {e: (t, r) for e, t, r in s.runs}
    evaluation = sorted(n for n, e in cfg["experiment"].items() if e["kind"] == "evaluation")
    assert sorted(set(runs) - {"switched_maps"}) == evaluation
    assert runs["cycle_period"] == (cfg["experiment"]["cycle_period"]["sample_trial"], None)
    R = cfg["experiment"]["switched_maps"]["refinements"]
    assert runs["switched_maps"][1] == sample_refinements(cfg, "switched_maps")
    assert runs["switched_maps"][1][0] == 1 and runs["switched_maps"][1][-1] == R
    assert set(s.summaries) == set(cfg["experiment"])
    cfg["record"]["decimate"]["pose_every"] = 0
    with pytest.raises(RecordError, match=r"record.decimate.pose_every: 0; allowed: an integer >= 1"):
        check(cfg)
    cfg["record"]["decimate"]["pose_every"] = 8
    cfg["record"]["sample"]["refinement"] = ["cyclical"]
    with pytest.raises(RecordError, match=r"record.sample.refinement: \['cyclical'\]; allowed"):
        sample_set(cfg)


def test_cli_records_from_a_data_folder(quick_cfg, tmp_path, capsys, monkeypatch):
    import argparse

    import yaml

    data = tmp_path / "data"
    rng = np.random.default_rng(11)
    write_raw(data / "runs" / "posture" / "shard_000.parquet",
              [_run(rng, "posture", 0, "open", plant="heavy"), _run(rng, "posture", 0, "closed", plant="heavy")])
    (data / "config.yaml").write_text(yaml.safe_dump(quick_cfg))
    monkeypatch.chdir(tmp_path)
    args = argparse.Namespace(experiment="posture", trial=0, refinement=None, data=str(data), out=None, learner=None)
    assert record_command(args) == 0
    out = tmp_path / "reports" / "recordings" / "posture" / "trial_0.rrd"
    assert out.exists() and str(out.relative_to(tmp_path)) in capsys.readouterr().out
    assert resolve_target(str(out), data) == out
    # A damaged recording is refused by `g2p view` and the screenshot before any viewer starts,
    # naming the file, and is left as it is: cut short anywhere (Rerun's own check misses the last
    # 32 bytes), emptied, another file under its name, or one byte changed anywhere (which Rerun's
    # decoding does not always notice: its SHA-256, written beside it, does).
    from g2p import paths
    from g2p.artifacts.parquet import CorruptArtifactError
    from g2p.cli import main as g2p_main
    from g2p.record.screenshot import main as screenshot_main

    whole = out.read_bytes()
    digest = Path(paths.recording_digest(out))
    assert digest.read_text().split() == [hashlib.sha256(whole).hexdigest(), out.name]

    def flipped(at: int) -> bytes:
        b = bytearray(whole)
        b[at] ^= 0x01
        return bytes(b)

    cases = [(whole[: len(whole) // 2], "it does not end in a Rerun footer"), (whole[:-2], "it does not end in a Rerun footer"),
             (whole[:-40], "it does not end in a Rerun footer"), (b"", "it does not end in a Rerun footer"),
             (b"not a recording at all" * 10, "it does not end in a Rerun footer")]
    cases += [(flipped(at), "its SHA-256 is not the one written beside it") for at in (0, len(whole) // 3, len(whole) - 1)]
    for i, (damaged, why) in enumerate(cases):
        bad = tmp_path / f"damaged_{i}.rrd"
        bad.write_bytes(damaged)
        if why.startswith("its SHA-256"):
            Path(paths.recording_digest(bad)).write_text(digest.read_text())
        with pytest.raises(CorruptArtifactError, match=rf"{bad}: {why}"):
            resolve_target(str(bad), data)
        assert g2p_main(["view", str(bad), "--data", str(data)]) == 2
        assert screenshot_main([str(bad), str(tmp_path / "shot.png"), "--data", str(data)]) == 2
        err = capsys.readouterr().err
        assert err.count(f"{bad}: {why}") == 2 and "Traceback" not in err, err
        assert bad.read_bytes() == damaged and not (tmp_path / "shot.png").exists()
    # A damaged digest is named as such, not as a recording that fails its checksum.
    bad = tmp_path / "digest_damaged.rrd"
    bad.write_bytes(whole)
    Path(paths.recording_digest(bad)).write_text("not a digest\n")
    with pytest.raises(CorruptArtifactError, match=rf"{bad}: the file written beside it to check it, "
                                                   rf"{bad}\.sha256, holds no SHA-256 \(it is damaged itself\)"):
        resolve_target(str(bad), data)
    # Without a digest beside it (a recording from elsewhere), Rerun's decoding is the check, and
    # the user is told that is all it was checked by.
    capsys.readouterr()
    bad = tmp_path / "foreign.rrd"
    bad.write_bytes(flipped(100))
    with pytest.raises(CorruptArtifactError, match=rf"{bad}: it is not a whole Rerun recording \(`rerun rrd verify`"):
        resolve_target(str(bad), data)
    assert f"g2p note: {bad} has no foreign.rrd.sha256 beside it, so it is checked as a whole Rerun recording only" \
        in capsys.readouterr().err
    assert out.read_bytes() == whole and resolve_target(str(out), data) == out
    # --out must name a recording: never another file (the report, say) nor a directory
    report = tmp_path / "report.md"
    report.write_text("the report")
    for bad in (report, tmp_path):
        args.out = str(bad)
        assert record_command(args) == 2
        assert f"--out {str(bad)!r}: allowed: a file path ending in .rrd" in capsys.readouterr().err
    assert report.read_text() == "the report"
    args.out = None
    args.trial = 4
    assert record_command(args) == 2
    assert "--trial 4: experiment 'posture' has trials 0..0" in capsys.readouterr().err  # before any log is read
    args.experiment, args.trial = "cyclical", 0
    assert record_command(args) == 2
    assert "no raw logs for experiment 'cyclical'" in capsys.readouterr().err
    # A damaged log: one line naming the file, no traceback, exit status 2 (through `g2p record`).
    from g2p.cli import main as cli_main

    shard = data / "runs" / "posture" / "shard_000.parquet"
    raw = bytearray(shard.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    shard.write_bytes(bytes(raw))
    assert cli_main(["record", "posture", "--data", str(data)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"g2p record: {shard}") and "--forcerun" in err, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_view_without_a_display_serves_the_web_viewer_on_localhost(quick_cfg, monkeypatch, tmp_path):
    from g2p.record.cli import _viewer_command

    for var in ("DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    cmd = _viewer_command(Path("x.rrd"), quick_cfg["record"]["view"])
    assert cmd[:3] == [sys.executable, "-m", "rerun_cli"] and "--web-viewer" in cmd and cmd[-1] == "x.rrd"
    assert cmd[cmd.index("--bind") + 1] == "127.0.0.1"
    with pytest.raises(RecordError, match="must be an integer"):
        resolve_target("cyclical/first", tmp_path)
    with pytest.raises(RecordError, match="does not exist"):
        resolve_target(str(tmp_path / "none.rrd"), tmp_path)


def test_view_refuses_a_port_another_viewer_holds_and_takes_others(quick_cfg, tmp_path):
    """Rerun's server only warns when its port is taken (and exits 0), and the page already served
    there shows another recording: a held port is refused by name before anything starts, and
    --port / --grpc-port choose others (checked: two different ports 1..65535)."""
    import socket

    from g2p.record.screenshot import check_ports_free, with_ports

    view = dict(quick_cfg["record"]["view"])
    with socket.socket() as held:
        held.bind((view["bind"], 0))
        held.listen()
        port = held.getsockname()[1]
        for key, flag in (("web_viewer_port", "--port"), ("grpc_port", "--grpc-port")):
            taken = {**view, key: port}
            with pytest.raises(RecordError, match=rf"^record\.view\.{key} {port} on 127\.0\.0\.1 cannot be used "
                                                  rf"\(Address already in use\).*give a free port with {flag} N"):
                check_ports_free(taken)
        # the command line's ports replace the config's
        with socket.socket() as free1, socket.socket() as free2:
            free1.bind((view["bind"], 0))
            free2.bind((view["bind"], 0))
            a, b = free1.getsockname()[1], free2.getsockname()[1]
        moved = with_ports({**view, "web_viewer_port": port}, a, b)
        assert (moved["web_viewer_port"], moved["grpc_port"]) == (a, b)
        check_ports_free(moved)
    for args, message in (((70000, None), r"--port 70000: allowed: a TCP port 1\.\.65535"),
                          ((None, 0), r"--grpc-port 0: allowed: a TCP port 1\.\.65535"),
                          ((view["grpc_port"], None), r"both \d+; allowed: two different ports")):
        with pytest.raises(RecordError, match=message):
            with_ports(view, *args)
    (tmp_path / "d.rrd").mkdir()
    with pytest.raises(RecordError, match=r"d\.rrd is a directory; allowed: a Rerun recording file"):
        resolve_target(str(tmp_path / "d.rrd"), tmp_path)


def test_posture_plots_the_chassis_on_its_vertical_slide_only(rcfg, tmp_path):
    rng = np.random.default_rng(2)
    run = _run(rng, "posture", 0, "closed", plant="heavy")
    run[S.CHASSIS[1]] = IN_AIR_Z - 0.001 * np.arange(N)  # the chassis sinks under the weight
    ents = read_entities(record_run(rcfg, [write_raw(tmp_path / "p.parquet", [run])], "posture", 0, tmp_path / "p.rrd"))
    assert "/signals/closed/chassis_z" in ents and "/signals/closed/chassis_x" not in ents
    z = ents["/world/closed/chassis"].array("Transform3D:translation")[:, 2]
    np.testing.assert_allclose(z, run[S.CHASSIS[1]][::POSE_EVERY], atol=FLOAT32_TOL)


def _static_colour(ent, component):
    return unpack(ent.static[component][0])


def test_colours_follow_the_one_palette(rcfg, tmp_path):
    """Switched-map rows, muscles, the desired line and the ghost, read back from the recording."""
    path, _ = _refinement_log(tmp_path, refinements=(1,))
    ents = read_entities(record_run(rcfg, [path], "switched_maps", 0, tmp_path / "s.rrd"))
    pal, st = rcfg["palette"], rcfg["record"]["style"]
    expect = {"open_ol_map": pal["open"], "closed_cl_map": pal["closed"], "open_cl_map": pal["ol_with_cl_map"],
              "closed_ol_map": pal["cl_with_ol_map"]}
    assert pal["open"] == "#1f77b4" and pal["closed"] == "#ff7f0e"  # the paper's blue and orange
    for slug, hex_ in expect.items():
        rgb = list(palette.rgb(hex_))
        assert _static_colour(ents[f"/signals/{slug}/q_hip"], "SeriesLines:colors") == rgb + [255]
        assert _static_colour(ents[f"/world/{slug}/foot"], "Points3D:colors") == rgb + [255]
        ctrl = slug.split("_")[0]
        k = st["activation"]["shade"][ctrl]
        for m, col in enumerate(S.ACT):  # activations in their muscle's colour, dimmer for the open loop
            muscle = np.array(palette.rgb(pal["muscles"][m]))
            ent = ents[f"/signals/{slug}/{col}"]
            assert _static_colour(ent, "SeriesLines:colors") == np.round(muscle * k).astype(int).tolist() + [255]
            assert ent.static["SeriesLines:widths"] == [pytest.approx(st["activation"]["width"][ctrl])]
    # The desired line: the palette's desired lifted toward white, translucent and thicker than the runs.
    black = np.array(palette.rgb(pal["desired"]))
    lifted = np.round(black + st["desired_lift"] * (255 - black)).astype(int).tolist()
    des = ents["/signals/desired/q_des_knee"]
    assert _static_colour(des, "SeriesLines:colors") == lifted + [st["desired_alpha"]]
    assert des.static["SeriesLines:widths"][0] > ents["/signals/open_ol_map/q_knee"].static["SeriesLines:widths"][0]
    ghost = ents["/world/closed_ol_map/ghost/shank/shank_link"]
    assert _static_colour(ghost, "Capsules3D:colors") == lifted + [st["ghost_alpha"]]
    # The summary of the same rows uses the same colours for its means.
    rows = [{S.TRIAL: 0, S.CONTROLLER: c, S.MAP: m, S.REFINEMENT: 1, S.ERROR: 0.1, S.CONDITION: "babbling=60s"}
            for c, m in (("open", "ol_map"), ("closed", "cl_map"), ("open", "cl_map"), ("closed", "ol_map"))]
    mpath = write_table(_metrics("switched_maps", rows), tmp_path / "m.parquet", {})
    sents = read_entities(record_summary(rcfg, mpath, "switched_maps", tmp_path / "sum.rrd"))
    for slug, hex_ in expect.items():
        assert _static_colour(sents[f"/error/{slug}/mean"], "SeriesLines:colors") == list(palette.rgb(hex_)) + [255]


def test_sweep_conditions_take_shades_of_the_loop_colour(rcfg, tmp_path):
    rng = np.random.default_rng(4)
    runs = [_run(rng, "delay", 0, "open")] + [_run(rng, "delay", 0, "closed", condition=f"delay={d}", value=float(d))
                                              for d in (0, 10, 20)]
    ents = read_entities(record_run(rcfg, [write_raw(tmp_path / "d.parquet", runs)], "delay", 0, tmp_path / "d.rrd"))
    orange = np.array(palette.rgb(rcfg["palette"]["closed"]))
    tint = rcfg["record"]["style"]["condition_tint"]
    for d, k in ((0, 0.0), (10, tint / 2), (20, tint)):
        got = _static_colour(ents[f"/signals/closed_delay_{d}/error"], "SeriesLines:colors")
        assert got == np.round(orange + k * (255 - orange)).astype(int).tolist() + [255]
    assert _static_colour(ents["/signals/open/error"], "SeriesLines:colors")[:3] == list(palette.rgb(rcfg["palette"]["open"]))


def _drop_learner(path: Path) -> Path:
    """A log without the learner column (as g2p wrote them before there were learners)."""
    from g2p.artifacts.parquet import read_meta, read_table, write_table

    meta = read_meta(path)
    table = read_table(path).drop_columns([LEARNER])
    return write_table(table.replace_schema_metadata(None), path, meta)


def test_evaluation_recordings_pick_a_learner(rcfg, tmp_path):
    rng = np.random.default_rng(9)
    runs = [_run(rng, "cyclical", 0, c) for _ in range(2) for c in ("open", "closed")]
    for r, k in zip(runs, (0, 0, 1, 1)):
        r[LEARNER] = np.full(N, k, np.int32)
    path = write_raw(tmp_path / "c.parquet", runs)
    keep = np.arange(0, N, SIGNAL_EVERY)
    rcfg["main_map"]["learners"] = 2
    for learner, run in ((None, runs[1]), (1, runs[3])):  # None: record.sample.learner (0)
        ents = read_entities(record_run(rcfg, [path], "cyclical", 0, tmp_path / f"l{learner}.rrd", learner=learner))
        np.testing.assert_allclose(ents["/signals/closed/q_hip"].array("Scalars:scalars"), run[S.Q[0]][keep])
        assert f"learner {learner or 0}" in ents["/info"].static["TextDocument:text"][0]
    with pytest.raises(RecordError, match=r"--learner: 2; allowed: an integer in 0..1"):
        record_run(rcfg, [path], "cyclical", 0, tmp_path / "x.rrd", learner=2)
    old = _drop_learner(write_raw(tmp_path / "old.parquet", runs[:2]))  # before the learner column: learner 0 only
    assert read_entities(record_run(rcfg, [old], "cyclical", 0, tmp_path / "o.rrd"))["/signals/open/q_hip"].rows
    with pytest.raises(RecordError, match="no 'learner' column"):
        record_run(rcfg, [old], "cyclical", 0, tmp_path / "x.rrd", learner=1)


def test_refinement_recordings_scrub_by_refinement(rcfg, tmp_path):
    path, runs = _refinement_log(tmp_path)
    loss = pa.table({S.EXPERIMENT: ["switched_maps"] * 12, S.TRIAL: pa.array([0] * 12, pa.int32()),
                     S.CONDITION: ["babbling=60s"] * 12, S.MAP: ["ol_map"] * 6 + ["cl_map"] * 6,
                     S.REFINEMENT: pa.array([0, 0, 1, 1, 2, 2] * 2, pa.int32()), "epoch": pa.array([1, 2] * 6, pa.int32()),
                     "loss": [0.5, 0.4, 0.3, 0.2, 0.1, 0.05, 0.6, 0.5, 0.4, 0.3, 0.2, 0.15]})
    lpath = write_table(loss, tmp_path / "training" / "shard_000.parquet", {})
    ents = read_entities(record_run(rcfg, [path], "switched_maps", 0, tmp_path / "s.rrd", loss_paths=[lpath]))
    foot = ents["/world/open_cl_map/foot"]
    k = _rows(N, POSE_EVERY)
    np.testing.assert_array_equal(foot.index["refinement"], np.repeat([1, 2, 3], k))  # every row knows its refinement
    err = ents["/progress/open_cl_map/error"]
    np.testing.assert_array_equal(err.index["refinement"], [1, 2, 3])
    np.testing.assert_array_equal(err.index[FRAME], [0, N, 2 * N])  # where each run starts playing
    want = [np.mean([np.sqrt(np.mean((r[d] - r[a]) ** 2)) for d, a in zip(S.Q_DES, S.Q)]) for r in runs[2::4]]
    np.testing.assert_allclose(err.array("Scalars:scalars"), want)
    # The foot path of each refinement's run, against the desired one.
    paths = ents["/world/open_cl_map/foot_path"].data["LineStrips3D:strips"]
    assert len(paths) == 3
    np.testing.assert_allclose(np.array(paths[2][0]), foot.array("Points3D:positions")[2 * k:], atol=FLOAT32_TOL)
    np.testing.assert_allclose(np.array(ents["/joint_space/open_cl_map"].data["LineStrips2D:strips"][1][0]),
                               np.column_stack([runs[6][c] for c in S.Q])[::SIGNAL_EVERY], atol=FLOAT32_TOL)
    # At refinement r, the final loss of the map the run used: refit after run r - 1 (0: initial training).
    np.testing.assert_array_equal(ents["/progress/loss/ol_map"].index["refinement"], [1, 2, 3])
    np.testing.assert_allclose(ents["/progress/loss/ol_map"].array("Scalars:scalars"), [0.4, 0.2, 0.05])
    np.testing.assert_allclose(ents["/progress/loss/cl_map"].array("Scalars:scalars"), [0.5, 0.3, 0.15])
    # An evaluation recording has no refinement timeline.
    one = read_entities(record_run(rcfg, [path], "switched_maps", 0, tmp_path / "one.rrd", refinements=[2]))
    assert set(one["/world/open_cl_map/foot"].index) == {FRAME, TIME} and "/progress/open_cl_map/error" not in one


def _babbling_file(data, path, rows):
    from g2p.experiments.maps import babbling_table

    return write_table(babbling_table(data, 0.005, 0).slice(rows.start, rows.stop - rows.start), path, {})


def test_babbling_recording_poses_the_leg_and_shows_coverage(rcfg, babbling_data, tmp_path):
    from g2p.record.stages import record_babbling

    rcfg["record"]["babbling"]["window"] = 4.0
    path = _babbling_file(babbling_data, tmp_path / "b.parquet", slice(0, len(babbling_data.activations)))
    ents = read_entities(record_babbling(rcfg, path, tmp_path / "b.rrd"))
    q, act = babbling_data.kinematics[:, [0, 3]], babbling_data.activations
    n_win = int(round(4.0 / 0.005))
    keep = np.arange(0, n_win, POSE_EVERY)
    foot = ents["/world/babbling/foot"]
    np.testing.assert_allclose(foot.array("Points3D:positions"),
                               foot_fk(q[keep], np.tile([0.0, IN_AIR_Z], (keep.size, 1))), atol=FLOAT32_TOL)
    np.testing.assert_allclose(foot.index[TIME], (keep + 1) * 0.005, atol=1e-9)
    # Tendons go from idle grey to their muscle's palette colour with the babbled activation.
    idle = np.array(rcfg["record"]["style"]["tendon_idle"], float)
    full = np.array(palette.rgb(rcfg["palette"]["muscles"][2]), float)
    want = np.round(idle + act[keep, 2:3] * (full - idle)).astype(int)
    got = np.array([unpack(c[0])[:3] for c in ents["/world/babbling/tendons/T2"].data["LineStrips3D:colors"]])
    np.testing.assert_array_equal(got, want)
    sig = ents["/signals/act_1"]
    np.testing.assert_allclose(sig.array("Scalars:scalars"), act[np.arange(0, n_win, SIGNAL_EVERY), 1])
    assert _static_colour(sig, "SeriesLines:colors")[:3] == list(palette.rgb(rcfg["palette"]["muscles"][1]))
    # Coverage: every n-th visited (hip, knee) of the whole babbling, and the task region outlined.
    every = rcfg["record"]["babbling"]["coverage_every"]
    np.testing.assert_allclose(ents["/coverage/visited"].static["Points2D:positions"], q[::every], atol=FLOAT32_TOL)
    task = rcfg["task"]["point_to_point"]
    corners = np.array(ents["/coverage/task_region"].static["LineStrips2D:strips"][0])
    np.testing.assert_allclose(corners.min(axis=0), [task["hip_range"][0], task["knee_range"][0]], atol=FLOAT32_TOL)
    np.testing.assert_allclose(corners.max(axis=0), [task["hip_range"][1], task["knee_range"][1]], atol=FLOAT32_TOL)
    with pytest.raises(RecordError, match="babbling file .* does not exist"):
        record_babbling(rcfg, tmp_path / "none.parquet", tmp_path / "x.rrd")
    rcfg["record"]["babbling"]["region_task"] = "posture"
    with pytest.raises(RecordError, match=r"record.babbling.region_task: 'posture' is not a task with a hip_range and a knee_range"):
        record_babbling(rcfg, path, tmp_path / "x.rrd")


def test_training_recording_shows_losses_and_held_out_predictions(rcfg, babbling_data, trained_maps, tmp_path):
    from g2p.record.stages import record_training

    rcfg["record"]["training"]["window"] = 2.0
    half = len(babbling_data.activations) // 2
    babs = [_babbling_file(babbling_data, tmp_path / f"b{i}.parquet", s)
            for i, s in enumerate((slice(0, half), slice(half, 2 * half)))]
    curves = [[0.3, 0.2, 0.1], [0.4, 0.25]]
    maps = []
    for m in range(2):
        bank = trained_maps.select([m])
        bank.meta = {"loss_curve": curves[m]}
        maps.append(bank.save(tmp_path / f"map{m}.safetensors"))
    ents = read_entities(record_training(rcfg, maps, babs, tmp_path / "t.rrd"))
    for m in range(2):
        bars = ents[f"/loss/learner_{m}"].static
        np.testing.assert_allclose(bars["BarChart:values"][0]["buffer"], curves[m])
        np.testing.assert_array_equal(bars["BarChart:abscissa"][0]["buffer"], np.arange(1, len(curves[m]) + 1))
        # Learner m predicts on the other learner's babbling, which it never trained on.
        other = slice(half, 2 * half) if m == 0 else slice(0, half)
        kin, act = babbling_data.kinematics[other], babbling_data.activations[other]
        keep = np.arange(0, int(round(2.0 / 0.005)), SIGNAL_EVERY)
        pred = trained_maps.select([m]).predict(kin[None, : int(round(2.0 / 0.005))])[0]
        np.testing.assert_allclose(ents[f"/prediction/learner_{m}/predicted/act_0"].array("Scalars:scalars"),
                                   pred[keep, 0], rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(ents[f"/prediction/learner_{m}/applied/act_2"].array("Scalars:scalars"), act[keep, 2])
    assert "| 1 | `map1.safetensors` | 2 | 0.25000 | `b0.parquet` (held out) |" in ents["/info"].static["TextDocument:text"][0]
    with pytest.raises(RecordError, match="one babbling file per map"):
        record_training(rcfg, maps, babs[:1], tmp_path / "x.rrd")


def test_stopping_g2p_view_stops_the_viewer_it_started(tmp_path):
    """The viewer command starts a child (as `python -m rerun_cli` starts the viewer binary);
    terminating g2p view must take that child down too."""
    pid_file = tmp_path / "child.pid"
    fake_viewer = ("import subprocess, sys, time; p = subprocess.Popen([sys.executable, '-c', 'import time; "
                   f"time.sleep(120)']); open({str(pid_file)!r}, 'w').write(str(p.pid)); p.wait()")
    runner = subprocess.Popen([sys.executable, "-c", "import sys; from g2p.record.cli import run_viewer; "
                               f"sys.exit(run_viewer([sys.executable, '-c', {fake_viewer!r}]))"])
    for _ in range(300):
        if pid_file.exists() and pid_file.read_text():
            break
        time.sleep(0.05)
    child = int(pid_file.read_text())
    os.kill(child, 0)  # running
    runner.terminate()
    assert runner.wait(timeout=30) == 128 + signal.SIGTERM
    for _ in range(200):
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)
    with pytest.raises(ProcessLookupError):
        os.kill(child, 0)


def test_pipe_fds_reach_the_child_whatever_numbers_the_pipes_got(tmp_path):
    """The DevTools pipe: in a fresh interpreter os.pipe() hands out fds 3 and 4, the very fds the
    browser expects, so a plain os.dup2(3, 3) would leave fd 3 close-on-exec (the bug that made
    Chromium exit at once and the screenshot hang). The child echoes fd 3 to fd 4."""
    script = (
        "import os, subprocess, sys\n"
        "from g2p.record.screenshot import _onto_fds\n"
        "to_r, to_w = os.pipe(); from_r, from_w = os.pipe()\n"
        "assert to_r == 3, to_r\n"
        "echo = [sys.executable, '-c', 'import os; os.write(4, os.read(3, 5))']\n"
        "p = subprocess.Popen(echo, close_fds=False, preexec_fn=lambda: _onto_fds((to_r, from_w), (3, 4)))\n"
        "os.close(to_r); os.close(from_w)\n"
        "os.write(to_w, b'hello'); print(os.read(from_r, 5).decode(), p.wait())\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60, close_fds=True)
    assert out.stdout.split() == ["hello", "0"], out.stderr


def test_a_browser_that_dies_is_an_error_quoting_it_not_a_hang(quick_cfg, tmp_path):
    import copy

    import rerun as rr

    from g2p.record.screenshot import screenshot

    rrd = tmp_path / "tiny.rrd"
    rec = rr.RecordingStream("g2p_test")
    rec.save(rrd)
    rec.log("x", rr.Scalars(1.0))
    rec.flush()
    rec.disconnect()  # writes the footer: a whole recording (the screenshot checks it first)
    fake = tmp_path / "fake-browser"
    fake.write_text("#!/bin/sh\necho 'no pipe for me' >&2\nexit 13\n")
    fake.chmod(0o755)
    cfg = copy.deepcopy(quick_cfg)
    view = cfg["record"]["view"]
    view["web_viewer_port"], view["grpc_port"] = 19090, 19876  # not the user's own viewer's ports
    view["screenshot"]["browser"] = str(fake)
    t0 = time.monotonic()
    with pytest.raises(RecordError, match="Chromium exited with code 13, its last line: no pipe for me"):
        screenshot(rrd, tmp_path / "shot.png", cfg)
    assert time.monotonic() - t0 < float(view["screenshot"]["server_timeout"]) + 30
    assert not (tmp_path / "shot.png").exists()
    # The viewer server it started is stopped: nothing listens on its port (SO_REUSEADDR: a closed
    # connection's TIME_WAIT does not count, a listening server would).
    import socket

    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind((view["bind"], view["web_viewer_port"]))


@pytest.mark.parametrize("kwargs, message", [
    ({"experiment": "cyclical", "trial": 10**23}, r"--trial 100000000000000000000000: experiment 'cyclical' has trials 0\.\.49"),
    ({"experiment": "cyclical", "trial": -1}, r"--trial -1: experiment 'cyclical' has trials 0\.\.49"),
    ({"experiment": "switched_maps", "trial": 0, "refinement": 10**20}, r"--refinement 1\d+: experiment 'switched_maps' has "
                                                                       r"refinements 1\.\.25"),
    ({"experiment": "cyclical", "trial": 0, "refinement": 1}, r"has refinements none \(an evaluation experiment"),
])
def test_a_trial_or_refinement_the_experiment_lacks_is_refused_before_any_log_is_read(tmp_path, kwargs, message):
    from g2p.record.cli import record

    with pytest.raises(RecordError, match=message):  # tmp_path holds no logs: the check comes first
        record(data_dir=tmp_path, **kwargs)


def test_out_may_not_put_a_run_under_another_runs_pipeline_recording(tmp_path, monkeypatch):
    from g2p.record.cli import record

    monkeypatch.chdir(tmp_path)
    for out in ("reports/recordings/gantry/trial_0.rrd", "reports/recordings/cyclical/trial_1.rrd",
                str(tmp_path / "reports/recordings/cyclical/summary.rrd")):
        with pytest.raises(RecordError, match=r"is in the pipeline's reports/recordings/, where each file is one run's"):
            record("cyclical", 0, data_dir=tmp_path / "data", out=out)
    assert not (tmp_path / "reports").exists()
