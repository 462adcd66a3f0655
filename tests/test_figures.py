"""Figures: each one drawn from small synthetic tables, then read back from the returned Figure.

The tables follow g2p.artifacts.schema exactly; the assertions compare what was plotted with
values computed here from the same tables, and check diverged runs are left out and counted.
"""

from __future__ import annotations

import json
import math

import matplotlib.image as mpimg
import mujoco
import numpy as np
import pyarrow as pa
import pytest
from matplotlib.colors import to_hex
from matplotlib.container import BarContainer, ErrorbarContainer

from g2p.analysis.population import group_rngs, population_summary
from g2p.artifacts import schema as S
from g2p.artifacts.parquet import write_table
from g2p.figures import (
    FigureError,
    Row,
    Style,
    across_tasks,
    babbling_duration,
    collapse_verdicts,
    error_vs_delay,
    error_vs_period,
    last_refinement_box,
    learners,
    pi_sensitivity,
    plot,
    posture_under_weight,
    refinement_curves,
    sample_run,
)
from g2p.figures.common import LEARNER, errors, save
from g2p.figures.population import learner_means, population_interval
from g2p.pipeline import stage_params
from g2p.plant.model import Leg
from g2p.plant.standing import standing_chassis_height

DT = 0.005


@pytest.fixture(scope="module")
def cfg(quick_cfg) -> dict:
    """The session's quick-preset config (conftest); these tests only read it."""
    return quick_cfg


@pytest.fixture(scope="module")
def style(cfg) -> Style:
    return Style.from_config(cfg["figures"], cfg["palette"])


# --- synthetic tables -------------------------------------------------------------------------

def metrics(rows: list[dict]) -> pa.Table:
    """A METRICS_SCHEMA table; each row gives what differs from an in-air open-loop run."""
    base = {LEARNER: 0, S.EXPERIMENT: "x", S.TRIAL: 0, S.CONTROLLER: "open", S.CONDITION: "", S.CONDITION_VALUE: math.nan,
            S.MAP: "main", S.REFINEMENT: 0, S.PLANT: "in_air", S.N_FRAMES: 100, S.FORWARD_TRAVEL: 0.0,
            S.CHASSIS_DROP: 0.0, S.DIVERGED: False, S.DIVERGENCE_REASON: ""}
    out = []
    for r in rows:
        row = {**base, **r}
        if row[S.DIVERGED]:
            row[S.ERROR] = math.nan
            row[S.DIVERGENCE_REASON] = "mjWARN_BADQACC"
        row[S.RMSE_HIP] = row[S.RMSE_KNEE] = row[S.ERROR]
        out.append(row)
    table = pa.Table.from_pylist(out, schema=S.METRICS_SCHEMA)
    if LEARNER not in table.column_names:  # until the schema carries the learner column
        table = table.append_column(LEARNER, pa.array([r[LEARNER] for r in out], pa.int32()))
    return table


def raw(experiment: str, trials: list[int], n: int = 200, offsets=(0.3, 0.05), z_end=(0.1, 0.1),
        diverged_closed: bool = False) -> pa.Table:
    """A RAW_SCHEMA frame log: per trial an open and a closed run tracking sin/cos references
    with constant angle offsets (so each run's RMSE per joint equals its offset)."""
    cols = {c: [] for c in S.RAW_SCHEMA.names}
    for trial in trials:
        for ctrl, off, z1 in zip(("open", "closed"), offsets, z_end):
            t = (np.arange(n) + 1) * DT
            des = np.column_stack([np.sin(t + trial), -0.5 - 0.5 * np.cos(t + trial)])
            act = des + off
            div = diverged_closed and ctrl == "closed"
            if div:
                act[n // 2:] = np.nan
            vals = {LEARNER: 0, S.EXPERIMENT: experiment, S.TRIAL: trial, S.CONTROLLER: ctrl, S.CONDITION: "",
                    S.CONDITION_VALUE: math.nan, S.MAP: "main", S.REFINEMENT: 0, S.PLANT: "in_air",
                    S.FRAME_INDEX: np.arange(n), S.TIMESTAMP: t, "q_des_hip": des[:, 0], "q_des_knee": des[:, 1],
                    "q_hip": act[:, 0], "q_knee": act[:, 1], "act_0": 0.1, "act_1": 0.2, "act_2": 0.3,
                    "qd_cmd_hip": 0.0, "qd_cmd_knee": 0.0, "chassis_x": np.linspace(0.0, 1.0 + trial, n),
                    "chassis_z": np.linspace(0.1, z1, n), S.DIVERGED: div,
                    S.DIVERGENCE_REASON: "mjWARN_BADQACC" if div else "", S.QD_CMD_OUTSIDE: False}
            for c in S.RAW_SCHEMA.names:
                v = vals[c]
                cols[c].extend(v.tolist() if isinstance(v, np.ndarray) else [v] * n)
    return pa.Table.from_pydict(cols, schema=S.RAW_SCHEMA)


# --- reading a figure back --------------------------------------------------------------------

def assert_images(paths) -> None:
    """Each output exists and is a real, non-blank image of its format."""
    for p in paths:
        data = p.read_bytes()
        if p.suffix == ".png":
            assert data[:8] == b"\x89PNG\r\n\x1a\n"
            img = mpimg.imread(p)
            assert img.shape[0] > 300 and img.shape[1] > 400
            assert img[..., :3].std() > 0.05  # more than a blank canvas
        else:
            assert data[:5] == b"%PDF-" and len(data) > 5000


def outs(tmp_path, name):
    return [tmp_path / f"{name}.png", tmp_path / f"{name}.pdf"]


def line(ax, label_start: str):
    found = [ln for ln in ax.get_lines() if ln.get_label().startswith(label_start)]
    assert len(found) == 1, [ln.get_label() for ln in ax.get_lines()]
    return found[0]


def legend_texts(fig) -> list[str]:
    return [t.get_text() for lg in fig.legends for t in lg.get_texts()]


def bars(ax, label: str) -> np.ndarray:
    found = [c for c in ax.containers if isinstance(c, BarContainer) and c.get_label() == label]
    assert len(found) == 1
    return np.asarray(found[0].datavalues, dtype=float)


def errorbar_line(ax, label_start: str):
    found = [c for c in ax.containers if isinstance(c, ErrorbarContainer) and c.get_label().startswith(label_start)]
    assert len(found) == 1
    return found[0].lines[0]


# --- evaluation figures -----------------------------------------------------------------------

def test_error_vs_period_plots_each_trial_at_its_period_and_counts_divergence(tmp_path, cfg, style):
    periods = {0: 0.5, 1: 3.0, 2: 7.0, 3: 10.0}
    ol = [0.8, 0.6, 0.7, 0.75]
    cl = [0.5, 0.2, math.nan, 0.1]
    m = metrics([{S.TRIAL: t, S.CONTROLLER: "open", S.ERROR: ol[t]} for t in periods]
                + [{S.TRIAL: t, S.CONTROLLER: "closed", S.ERROR: cl[t], S.DIVERGED: t == 2} for t in periods])
    fig = error_vs_period(m, periods, cfg["reference"], style, outs(tmp_path, "period"))
    assert_images(outs(tmp_path, "period"))
    ax = fig.axes[0]
    np.testing.assert_allclose(line(ax, "sim open loop").get_xydata(), np.column_stack([list(periods.values()), ol]))
    np.testing.assert_allclose(line(ax, "sim closed loop").get_xydata(), [[0.5, 0.5], [3.0, 0.2], [10.0, 0.1]])
    assert "sim closed loop (1 of 4 diverged)" in legend_texts(fig)
    phys = cfg["reference"]["physical"]["cycle_period"]
    np.testing.assert_allclose(line(ax, "phys closed loop").get_ydata(), np.deg2rad(phys["closed"]))
    np.testing.assert_allclose(line(ax, "phys open loop").get_xdata(), phys["period"])


def test_error_vs_period_draws_the_mean_over_maps_per_period_and_each_map_thin(tmp_path, cfg, style):
    """Two maps: one mean point per period (not a line zig-zagging through every map's point)."""
    periods = {0: 0.5, 1: 3.0, 2: 7.0}
    err = {(0, 0): 0.8, (0, 1): 0.6, (1, 0): 0.2, (1, 1): 0.4, (2, 0): 0.1, (2, 1): 0.9}
    rows = [{S.TRIAL: t, S.LEARNER: m, S.CONTROLLER: c, S.ERROR: e + (c == "open")} for (t, m), e in err.items()
            for c in ("open", "closed")]
    rows[-1][S.DIVERGED] = True  # closed loop, trial 2, map 1: its mean is map 0's alone
    fig = error_vs_period(metrics(rows), periods, None, style, outs(tmp_path, "period_maps"))
    ax = fig.axes[0]
    np.testing.assert_allclose(line(ax, "sim closed loop, mean of 2 maps").get_xydata(), [[0.5, 0.7], [3.0, 0.3], [7.0, 0.1]])
    np.testing.assert_allclose(line(ax, "sim open loop, mean of 2 maps").get_ydata(), [1.7, 1.3, 1.5])
    dots = line(ax, "sim closed loop, each map")
    assert dots.get_linestyle() == "None" and len(dots.get_xdata()) == 5
    assert "sim closed loop, mean of 2 maps (1 of 6 diverged)" in legend_texts(fig)


def test_error_vs_period_rejects_a_trial_without_period(tmp_path, cfg, style):
    m = metrics([{S.TRIAL: 5, S.ERROR: 0.3}])
    with pytest.raises(FigureError, match=r"trials \[5\] have no cycle period"):
        error_vs_period(m, {0: 1.0}, None, style, outs(tmp_path, "bad"))


def test_sample_run_draws_desired_open_closed_of_the_sample_trial(tmp_path, style):
    r = raw("gantry", [0, 1])
    fig = sample_run(r, 1, style, outs(tmp_path, "sample"), "gantry", chassis=["chassis_x"])
    assert_images(outs(tmp_path, "sample"))
    hip, knee, chassis = fig.axes
    t = (np.arange(200) + 1) * DT
    np.testing.assert_allclose(line(hip, "desired").get_ydata(), np.sin(t + 1))
    np.testing.assert_allclose(line(knee, "open loop").get_ydata(), -0.5 - 0.5 * np.cos(t + 1) + 0.3)
    np.testing.assert_allclose(line(knee, "closed loop").get_ydata(), -0.5 - 0.5 * np.cos(t + 1) + 0.05)
    np.testing.assert_allclose(line(chassis, "open loop").get_ydata(), np.linspace(0.0, 2.0, 200))
    # The legend reports each run's error (RMSE per joint, then their mean) from the raw frames.
    assert {"open loop, error 0.300 rad", "closed loop, error 0.050 rad"} <= set(legend_texts(fig))


def test_sample_run_marks_a_diverged_run_and_rejects_bad_requests(tmp_path, style):
    r = raw("cyclical", [0], diverged_closed=True)
    fig = sample_run(r, 0, style, outs(tmp_path, "div"))
    assert "closed loop (diverged)" in legend_texts(fig)
    with pytest.raises(FigureError, match=r"trial 7 is not in the raw log; trials present: \[0\]"):
        sample_run(r, 7, style, outs(tmp_path, "x"))
    with pytest.raises(FigureError, match="chassis panels \\['chassis_y'\\] unknown"):
        sample_run(r, 0, style, outs(tmp_path, "x"), chassis=["chassis_y"])
    with pytest.raises(FigureError, match="format 'svg' unsupported"):
        sample_run(r, 0, style, [tmp_path / "x.svg"])


def test_across_tasks_bars_equal_means_and_count_divergence(tmp_path, cfg, style):
    cyc = metrics([{S.EXPERIMENT: "cyclical", S.TRIAL: t, S.CONTROLLER: c, S.ERROR: e, S.DIVERGED: d}
                   for t, (c, e, d) in enumerate([("open", 0.7, False), ("open", 0.9, False), ("closed", 0.1, False),
                                                  ("closed", 0.2, False), ("closed", math.nan, True)])])
    gan = metrics([{S.EXPERIMENT: "gantry", S.TRIAL: 0, S.CONTROLLER: "open", S.ERROR: 0.8},
                   {S.EXPERIMENT: "gantry", S.TRIAL: 0, S.CONTROLLER: "closed", S.ERROR: 0.15}])
    ref_rows = []
    for r in (1, 2):
        for task in range(3):
            for ctrl, mp, e in (("open", "ol_map", 0.5 / r + 0.01 * task), ("closed", "cl_map", 0.1 / r + 0.01 * task),
                                ("open", "cl_map", 0.3 / r)):
                ref_rows.append({S.EXPERIMENT: "switched_maps", S.TRIAL: task, S.CONTROLLER: ctrl, S.MAP: mp,
                                 S.REFINEMENT: r, S.ERROR: e})
    spec = cfg["figures"]["across_tasks"]
    fig = across_tasks({"cyclical": cyc, "gantry": gan}, {"cyclical": "cyclical", "gantry": "gantry"}, style,
                       outs(tmp_path, "tasks"), published=cfg["reference"], refinement=metrics(ref_rows),
                       refinement_label="refinement (last)", refinement_rows=spec["refinement"]["rows"])
    assert_images(outs(tmp_path, "tasks"))
    ax = fig.axes[0]
    # Groups: cyclical, gantry, refinement; the diverged closed-loop cyclical run is not averaged.
    np.testing.assert_allclose(bars(ax, "sim open loop"), [0.8, 0.8, np.mean([0.25, 0.26, 0.27])])
    np.testing.assert_allclose(bars(ax, "sim closed loop"), [0.15, 0.15, np.mean([0.05, 0.06, 0.07])])
    phys = cfg["reference"]["physical"]["mean_sd"]
    np.testing.assert_allclose(bars(ax, "phys open loop"), [np.deg2rad(phys["open"]["cyclical"][0]), np.nan, np.nan])
    np.testing.assert_allclose(bars(ax, "phys closed loop")[0], np.deg2rad(phys["closed"]["cyclical"][0]))
    assert [t.get_text() for t in ax.texts] == ["1/3\ndiverged"]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["cyclical", "gantry", "refinement (last)"]
    # The published simulation mean of every task that has one, in the palette's published colour.
    pub = cfg["reference"]["simulation"]["mean"]
    marks = line(ax, "published sim mean")
    want = [pub[c][e] for c in ("open", "closed") for e in ("cyclical", "gantry") if e in pub[c]]
    np.testing.assert_allclose(sorted(marks.get_ydata()), sorted(want))
    assert to_hex(marks.get_color()) == cfg["palette"]["published"]


def test_error_vs_delay_means_per_delay_in_ms_with_open_reference(tmp_path, style):
    rows = []
    for t in range(3):
        rows.append({S.TRIAL: t, S.CONTROLLER: "open", S.ERROR: 0.8 + 0.1 * t})
        for d in (0, 10, 20):
            div = d == 20 and t == 0
            rows.append({S.TRIAL: t, S.CONTROLLER: "closed", S.CONDITION: f"delay={d}", S.CONDITION_VALUE: float(d),
                         S.ERROR: 0.1 + 0.01 * d + 0.02 * t, S.DIVERGED: div})
    fig = error_vs_delay(metrics(rows), DT, style, outs(tmp_path, "delay"))
    assert_images(outs(tmp_path, "delay"))
    ax = fig.axes[0]
    cl = errorbar_line(ax, "closed loop mean ± sd (1 of 9 diverged)")
    np.testing.assert_allclose(cl.get_xdata(), [0.0, 50.0, 100.0])
    np.testing.assert_allclose(cl.get_ydata(), [0.12, 0.22, np.mean([0.32, 0.34])])
    np.testing.assert_allclose(line(ax, "open loop mean").get_ydata(), [0.9, 0.9])
    dotted = sorted(ln.get_ydata()[0] for ln in ax.get_lines() if ln.get_linestyle() == ":")
    np.testing.assert_allclose(dotted, [0.8, 1.0])  # mean ± sd of 0.8, 0.9, 1.0
    assert [t.get_text() for t in ax.texts] == ["1/3 div."]
    with pytest.raises(FigureError, match="dt=0"):
        error_vs_delay(metrics(rows), 0, style, outs(tmp_path, "x"))
    assert not [ln for ln in ax.get_lines() if ln.get_gid() == "extrapolation"]  # no mark unless asked


def test_condition_figures_count_the_runs_outside_the_training_range(tmp_path, style):
    """An x over each sweep value's mean where finished runs left the map's training range on more
    than figures.extrapolation_mark of their steps, labelled m/n; a diverged run is not counted."""
    rows = [{S.TRIAL: t, S.CONTROLLER: "open", S.ERROR: 0.8, S.OUTSIDE_TRAINING: 0.9} for t in range(3)]
    outside = {(10, 1): 0.2, (20, 1): 0.5, (20, 2): 0.06, (20, 0): 0.9, (0, 2): 0.05}  # (delay, trial): fraction
    for t in range(3):
        for d in (0, 10, 20):
            rows.append({S.TRIAL: t, S.CONTROLLER: "closed", S.CONDITION: f"delay={d}", S.CONDITION_VALUE: float(d),
                         S.ERROR: 0.1 + 0.01 * d + 0.02 * t, S.DIVERGED: d == 20 and t == 0,
                         S.OUTSIDE_TRAINING: outside.get((d, t), 0.0)})
    fig = error_vs_delay(metrics(rows), DT, style, outs(tmp_path, "delay_x"), mark_above=0.05)
    ax = fig.axes[0]
    (mark,) = [ln for ln in ax.get_lines() if ln.get_gid() == "extrapolation"]
    np.testing.assert_allclose(mark.get_xydata(), [[50.0, 0.22], [100.0, np.mean([0.32, 0.34])]])
    assert sorted(t.get_text() for t in ax.texts) == ["1/3", "1/3 div.", "2/2"]  # 0.05 is not above 0.05
    assert "outside the map's training range\non > 5% of their steps" in mark.get_label()
    fig = pi_sensitivity(metrics([{**r, S.CONDITION_VALUE: r[S.CONDITION_VALUE] / 10} if S.CONDITION_VALUE in r else r
                                  for r in rows]), style,
                         outs(tmp_path, "pi_x"), mark_above=0.3)
    (mark,) = [ln for ln in fig.axes[0].get_lines() if ln.get_gid() == "extrapolation"]
    np.testing.assert_allclose(mark.get_xdata(), [2.0])
    with pytest.raises(FigureError, match="extrapolation_mark=1.5; allowed: a fraction"):
        error_vs_delay(metrics(rows), DT, style, outs(tmp_path, "x"), mark_above=1.5)


def test_pi_sensitivity_plots_gain_exponents(tmp_path, style):
    rows = [{S.TRIAL: t, S.CONTROLLER: "open", S.ERROR: 0.8} for t in range(2)]
    rows += [{S.TRIAL: t, S.CONTROLLER: "closed", S.CONDITION: f"gain_exponent={k}", S.CONDITION_VALUE: float(k),
              S.ERROR: 0.1 + abs(k) * 0.05 + t * 0.01} for t in range(2) for k in (-6, 0, 6)]
    fig = pi_sensitivity(metrics(rows), style, outs(tmp_path, "pi"))
    assert_images(outs(tmp_path, "pi"))
    cl = errorbar_line(fig.axes[0], "closed loop")
    np.testing.assert_allclose(cl.get_xydata(), [[-6, 0.405], [0, 0.105], [6, 0.405]])


def test_errors_refuses_unflagged_nan():
    m = metrics([{S.ERROR: 0.2}, {S.TRIAL: 1, S.ERROR: math.nan}])
    with pytest.raises(FigureError, match="not marked diverged have a non-finite error"):
        errors(m)


# --- posture under weight ---------------------------------------------------------------------

def test_standing_height_puts_the_straight_leg_on_the_floor(cfg):
    """Independent check: lower the chassis to the computed height (plus a 0.1 mm push) and
    MuJoCo's collision detection must find the leg touching the floor 0.1 mm deep."""
    z = standing_chassis_height(cfg["plant"], "heavy", [0.0, 0.0])
    leg = Leg.load("heavy", cfg["plant"])
    model, data = leg.model, mujoco.MjData(leg.model)
    slide = model.joint("chassis_z").qposadr[0]
    push = 1e-4
    data.qpos[leg.hinge_qpos] = 0.0  # straight (MjData starts at qpos0, where the knee sits at its ref angle)
    data.qpos[slide] = z - cfg["plant"]["variants"]["heavy"]["chassis_z"] - push
    mujoco.mj_forward(model, data)
    floor = model.geom("floor").id
    depth = [data.contact[i].dist for i in range(data.ncon) if floor in (data.contact[i].geom1, data.contact[i].geom2)]
    assert depth and min(depth) == pytest.approx(-push, abs=1e-7)


def _posture_frames(cfg, **kw):
    """A heavy-plant posture log whose chassis ends `z_end` per loop, and its metrics as
    compute_metrics writes them (g2p.analysis.tables.metrics_from_frames)."""
    from g2p.analysis.tables import metrics_from_frames

    r = raw("posture", [0], **kw)
    r = r.set_column(r.schema.get_field_index(S.PLANT), S.PLANT, pa.array(["heavy"] * r.num_rows))
    exp = dict(cfg["experiment"]["posture"], collapse_drop=0.15)
    return r, metrics_from_frames(r, dict(cfg, experiment={**cfg["experiment"], "posture": exp}), "posture")


def test_posture_figure_shows_the_metrics_verdicts(tmp_path, cfg, style):
    drop = 0.15
    # the synthetic references end away from (0, 0): the metric's standing height is at the final desired angles
    r, m = _posture_frames(cfg, z_end=(-0.45, 0.02))
    final_des = [float(r[c][r.num_rows // 2 - 1].as_py()) for c in S.Q_DES]
    standing = standing_chassis_height(cfg["plant"], "heavy", final_des)
    expect = {"open": standing + 0.45 > drop, "closed": standing - 0.02 > drop}
    verdicts = collapse_verdicts(m, 0, learner=0)
    assert {c: v == "collapsed" for c, (v, _) in verdicts.items()} == expect
    assert verdicts["open"][1] == pytest.approx(standing + 0.45, abs=1e-6)
    fig = posture_under_weight(r, m, 0, drop, style, outs(tmp_path, "posture"), phases=[0.3, 0.7], learner=0)
    assert_images(outs(tmp_path, "posture"))
    hip, knee, chassis = fig.axes
    np.testing.assert_allclose(by_gid(chassis, "chassis open").get_ydata(), np.linspace(0.1, -0.45, 200))
    # the threshold drawn is the one the metric used: the standing height it measured below, minus the drop
    np.testing.assert_allclose(line(chassis, "collapse threshold").get_ydata(), [standing - drop] * 2, atol=1e-6)
    texts = legend_texts(fig)
    word = {True: "collapsed", False: "held"}
    assert f"closed loop, error 0.050 rad; {word[expect['closed']]} (final z 0.020 m)" in texts
    assert sum(t.startswith("open loop") for t in texts) == 1
    span = [p for p in hip.patches if p.get_gid() == "earlier phases"]
    assert len(span) == 1 and (span[0].get_x(), span[0].get_width()) == pytest.approx((0.0, 0.3))
    with pytest.raises(FigureError, match="collapse_drop=0"):
        posture_under_weight(r, m, 0, 0.0, style, outs(tmp_path, "x"))
    with pytest.raises(FigureError, match=r"metrics hold 0 rows for \{'trial': 3"):
        collapse_verdicts(m, 3)


def test_posture_verdict_of_a_diverged_run(cfg):
    _, m = _posture_frames(cfg, diverged_closed=True)
    assert collapse_verdicts(m, 0)["closed"][0] == "diverged"


# --- refinement figures -----------------------------------------------------------------------

ROWS4 = [["open", "ol_map"], ["closed", "cl_map"], ["open", "cl_map"], ["closed", "ol_map"]]


def refinement_metrics(rows=ROWS4, refinements=3, tasks=4, conditions=(("", math.nan),), diverge=()) -> pa.Table:
    """Error of (row k, refinement r, task t, condition c) = (k + 1) / r + 0.01 t + 0.001 c;
    runs listed in `diverge` as (k, r, t) are diverged."""
    out = []
    for k, (ctrl, mp) in enumerate(rows):
        for r in range(1, refinements + 1):
            for t in range(tasks):
                for ci, (cond, val) in enumerate(conditions):
                    out.append({S.EXPERIMENT: "switched_maps", S.TRIAL: t, S.CONTROLLER: ctrl, S.MAP: mp,
                                S.REFINEMENT: r, S.CONDITION: cond, S.CONDITION_VALUE: val,
                                S.ERROR: (k + 1) / r + 0.01 * t + 0.001 * ci, S.DIVERGED: (k, r, t) in diverge})
    return metrics(out)


def expected(k, r, tasks, drop=()):
    return np.array([(k + 1) / r + 0.01 * t for t in range(tasks) if t not in drop])


def test_refinement_curves_mean_sd_per_refinement(tmp_path, style):
    m = refinement_metrics(diverge={(1, 3, 0)})
    rows = style.rows_of(ROWS4)
    fig = refinement_curves(m, rows, style, outs(tmp_path, "refine"))
    assert_images(outs(tmp_path, "refine"))
    ax = fig.axes[0]
    for k, row in enumerate(rows):
        ln = line(ax, row.label)
        np.testing.assert_allclose(ln.get_xdata(), [1, 2, 3])
        want = [expected(k, r, 4, drop={0} if (k, r) == (1, 3) else ()).mean() for r in (1, 2, 3)]
        np.testing.assert_allclose(ln.get_ydata(), want)
    band = ax.collections[1].get_paths()[0].vertices  # the CL, CL-map band
    sd3 = expected(1, 3, 4, drop={0}).std(ddof=1)
    assert np.isclose(band[:, 1].max(), expected(1, 1, 4).mean() + expected(1, 1, 4).std(ddof=1))
    assert np.any(np.isclose(band[:, 1], expected(1, 3, 4, drop={0}).mean() - sd3))
    assert f"{rows[1].label} (1 of 12 runs diverged)" in legend_texts(fig)
    # the legend says what the thin lines and the bands are
    assert {"thin: one learner (a task's own map) each", "dots and band: mean ± 1 sd over the learners"} <= set(legend_texts(fig))
    # Each learner (trial) of each row as its own thin line; the diverged run is a gap (NaN).
    np.testing.assert_allclose(by_gid(ax, f"{rows[0].label} learner 2").get_ydata(), [1 + 0.02, 0.5 + 0.02, 1 / 3 + 0.02])
    np.testing.assert_allclose(by_gid(ax, f"{rows[1].label} learner 0").get_ydata(), [2.0, 1.0, np.nan])
    with pytest.raises(FigureError, match=r"no runs of row \(controller='closed', map='main'\)"):
        refinement_curves(m, [Row("closed", "main", "x", "k")], style, outs(tmp_path, "x"))


def test_refinement_curves_mark_runs_that_leave_the_maps_training_range(tmp_path, style):
    m = refinement_metrics(diverge={(1, 3, 0)})
    # row 1 (CL, CL map): learner 0 extrapolates at refinements 2 and 3 (3 diverged: not marked),
    # learner 2 at refinement 1 only on 4 % of its steps (below the 5 % mark)
    frac = [0.0] * m.num_rows
    for i, r in enumerate(m.to_pylist()):
        if (r[S.CONTROLLER], r[S.MAP], r[S.TRIAL]) == ("closed", "cl_map", 0) and r[S.REFINEMENT] >= 2:
            frac[i] = 0.3
        if (r[S.CONTROLLER], r[S.MAP], r[S.TRIAL], r[S.REFINEMENT]) == ("closed", "cl_map", 2, 1):
            frac[i] = 0.04
    m = m.set_column(m.schema.get_field_index(S.OUTSIDE_TRAINING), S.OUTSIDE_TRAINING, pa.array(frac))
    rows = style.rows_of(ROWS4)
    fig = refinement_curves(m, rows, style, outs(tmp_path, "refine"), mark_above=0.05)
    ax = fig.axes[0]
    marks = [ln for ln in ax.lines if (ln.get_gid() or "").endswith("extrapolating")]
    assert [ln.get_gid() for ln in marks] == [f"{rows[1].label} learner 0 extrapolating"]
    np.testing.assert_allclose(marks[0].get_xdata(), [2])
    np.testing.assert_allclose(marks[0].get_ydata(), [1.0])
    assert "1 run commanding velocities outside the map's training range\non > 5% of their steps" in legend_texts(fig)
    clean = refinement_curves(refinement_metrics(), rows, style, outs(tmp_path, "clean"), mark_above=0.05)
    assert not any("training range" in t for t in legend_texts(clean))
    with pytest.raises(FigureError, match=r"figures.extrapolation_mark=1.5; allowed: a fraction in \[0, 1\]"):
        refinement_curves(m, rows, style, outs(tmp_path, "x"), mark_above=1.5)


def test_unknown_row_is_refused(style):
    with pytest.raises(FigureError, match="has no entry in figures.rows; allowed"):
        style.rows_of([["open", "mystery_map"]])


def test_babbling_duration_one_curve_per_duration(tmp_path, style):
    conds = (("babbling=30s", 30.0), ("babbling=60s", 60.0))
    m = refinement_metrics(ROWS4[:3], conditions=conds)
    rows = style.rows_of(ROWS4[:3])
    fig = babbling_duration(m, rows, style, outs(tmp_path, "babbling"))
    assert fig.axes[0].get_ylabel() == "error (rad): mean over learners,\nbars ± sd"  # says what the bars are
    assert_images(outs(tmp_path, "babbling"))
    assert len(fig.axes) == 3
    for k, ax in enumerate(fig.axes):
        assert ax.get_title() == rows[k].label
        for ci, (_, sec) in enumerate(conds):
            ln = line(ax, f"{sec:g} s babbling")
            np.testing.assert_allclose(ln.get_ydata(), [expected(k, r, 4).mean() + 0.001 * ci for r in (1, 2, 3)])
    # Mean ± sd error bars at refinements 1 and 3 (bars=2), each duration shifted by ± offset / 2.
    fig = babbling_duration(m, rows, style, outs(tmp_path, "babbling2"), bars=2, offset=0.2)
    bars_ = [c for c in fig.axes[0].containers if isinstance(c, ErrorbarContainer)]
    assert len(bars_) == 2
    seg = np.array([sg for sg in bars_[1].lines[2][0].get_segments()])
    np.testing.assert_allclose(seg[:, 0, 0], [1.1, 3.1])
    for seg_r, r in zip(seg, (1, 3)):
        e = expected(0, r, 4) + 0.001
        np.testing.assert_allclose(sorted(seg_r[:, 1]), [e.mean() - e.std(ddof=1), e.mean() + e.std(ddof=1)])
    # With a mark, each line's legend counts its runs outside the training range (none here).
    fig = babbling_duration(m, rows, style, outs(tmp_path, "babbling3"), mark_above=0.05)
    assert line(fig.axes[0], "30 s babbling").get_label() == "30 s babbling"
    m2 = m.set_column(m.schema.get_field_index(S.OUTSIDE_TRAINING), S.OUTSIDE_TRAINING,
                      pa.array([0.5 if (c, v, r) == ("open", 30.0, 2) else 0.0 for c, v, r in
                                zip(m[S.CONTROLLER].to_pylist(), m[S.CONDITION_VALUE].to_pylist(),
                                    m[S.REFINEMENT].to_pylist())], pa.float64()))
    fig = babbling_duration(m2, rows, style, outs(tmp_path, "babbling4"), mark_above=0.05)
    n_open30 = sum(1 for c, v, r, mp in zip(m[S.CONTROLLER].to_pylist(), m[S.CONDITION_VALUE].to_pylist(),
                                           m[S.REFINEMENT].to_pylist(), m[S.MAP].to_pylist())
                   if (c, v, r, mp) == ("open", 30.0, 2, rows[0].map))
    assert line(fig.axes[0], "30 s babbling").get_label() == f"30 s babbling ({n_open30} runs > 5% outside training)"
    with pytest.raises(FigureError, match="error_bars=0"):
        babbling_duration(m, rows, style, outs(tmp_path, "x"), bars=0)
    with pytest.raises(FigureError, match="mixes conditions"):
        refinement_curves(m, rows, style, outs(tmp_path, "x"))


def test_last_refinement_box_uses_only_the_last_refinement(tmp_path, style):
    m = refinement_metrics(diverge={(3, 3, 2)})
    rows = style.rows_of(ROWS4)
    fig = last_refinement_box(m, rows, style, outs(tmp_path, "box"))
    assert_images(outs(tmp_path, "box"))
    ax = fig.axes[0]
    medians = {ln.get_gid(): ln.get_ydata()[0] for ln in ax.get_lines() if (ln.get_gid() or "").startswith("median")}
    for k, row in enumerate(rows):
        want = np.median(expected(k, 3, 4, drop={2} if k == 3 else ()))
        assert medians[f"median {row.label}"] == pytest.approx(want)
    ticks = [t.get_text() for t in ax.get_xticklabels()]
    assert ticks[0] == f"{rows[0].label}\nn=4" and ticks[3] == f"{rows[3].label}\nn=3, 1 diverged"
    points = [ln for ln in ax.get_lines() if ln.get_marker() == "o"]
    np.testing.assert_allclose(points[3].get_ydata(), expected(3, 3, 4, drop={2}))


def test_last_refinement_box_puts_each_pair_side_by_side_with_its_p_value(tmp_path, style):
    rows = style.rows_of(ROWS4)
    pairs = [("cl", ("closed", "cl_map"), ("closed", "ol_map")), ("ol", ("open", "ol_map"), ("open", "cl_map"))]
    fig = last_refinement_box(refinement_metrics(), rows, style, outs(tmp_path, "box"), pairs=pairs,
                              p_values={"cl": 1.2e-7, "ol": 3.1e-4}, test_label="(anova)")
    ax = fig.axes[0]
    labels = [t.get_text().split("\n")[0] for t in ax.get_xticklabels()]
    assert labels == [rows[1].label, rows[3].label, rows[0].label, rows[2].label]
    np.testing.assert_allclose(ax.get_xticks(), [1, 2, 3.5, 4.5])
    assert [t.get_text() for t in ax.texts] == ["p = 1.2e-07 (anova)", "p = 0.00031 (anova)"]
    np.testing.assert_allclose(by_gid(ax, "pair ol").get_xdata(), [3.5, 3.5, 4.5, 4.5])
    with pytest.raises(FigureError, match=r"pair 'x' names rows \[\('open', 'main'\)\]"):
        last_refinement_box(refinement_metrics(), rows, style, outs(tmp_path, "x"),
                            pairs=[("x", ("open", "main"), ("open", "ol_map"))])


# --- the pipeline entry -----------------------------------------------------------------------

def test_plot_reads_files_and_dispatches(tmp_path, cfg):
    m = metrics([{S.EXPERIMENT: "delay", S.TRIAL: 0, S.CONTROLLER: "open", S.ERROR: 0.8},
                 {S.EXPERIMENT: "delay", S.TRIAL: 0, S.CONTROLLER: "closed", S.CONDITION: "delay=4",
                  S.CONDITION_VALUE: 4.0, S.ERROR: 0.2}])
    path = write_table(m, tmp_path / "delay.parquet", {})
    # The params a rule passes: JSON of the config sections (as Snakemake hands them to the job).
    params = json.loads(stage_params(cfg, ("figures", "palette", "plant"), {"experiment": "delay"}))
    fig = plot("error_vs_delay", params, {"metrics": str(path)}, outs(tmp_path, "delay"))
    assert_images(outs(tmp_path, "delay"))
    np.testing.assert_allclose(errorbar_line(fig.axes[0], "closed loop").get_xydata(), [[4 * 1000 * DT, 0.2]])
    with pytest.raises(FigureError, match="figure 'fig99' unknown; allowed"):
        plot("fig99", params, {}, [])
    with pytest.raises(FigureError, match="input 'metrics' is missing"):
        plot("error_vs_delay", params, {}, outs(tmp_path, "x"))


def test_save_is_atomic_and_leaves_no_temp_files(tmp_path, style):
    fig = pi_sensitivity(metrics([{S.CONTROLLER: "open", S.ERROR: 0.5},
                                  {S.CONTROLLER: "closed", S.CONDITION: "gain_exponent=0", S.CONDITION_VALUE: 0.0,
                                   S.ERROR: 0.1}]), style, outs(tmp_path, "pi"))
    first = (tmp_path / "pi.pdf").read_bytes()
    save(fig, [tmp_path / "pi.pdf"])
    assert (tmp_path / "pi.pdf").read_bytes() == first  # no creation date: same figure, same bytes
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pi.pdf", "pi.png"]


def test_plot_across_tasks_keeps_the_configured_group_order(tmp_path, cfg):
    """The params go through JSON with sorted keys; the bar groups must still follow the config."""
    files = []
    for name, ol, cl in (("cycle_period", 0.8, 0.3), ("cyclical", 0.7, 0.1)):
        m = metrics([{S.EXPERIMENT: name, S.TRIAL: 0, S.CONTROLLER: "open", S.ERROR: ol},
                     {S.EXPERIMENT: name, S.TRIAL: 0, S.CONTROLLER: "closed", S.ERROR: cl}])
        files.append(str(write_table(m, tmp_path / f"{name}.parquet", {})))
    params = json.loads(stage_params(cfg, ("figures", "palette", "reference", "experiment"), {}))
    fig = plot("across_tasks", params, {"metrics": files, "refinement": []}, outs(tmp_path, "tasks"))
    ax = fig.axes[0]
    order = [name for name, _ in cfg["figures"]["across_tasks"]["experiments"]]
    assert order.index("cyclical") < order.index("cycle_period")
    assert [t.get_text() for t in ax.get_xticklabels()] == ["cyclical", "cycle period"]
    np.testing.assert_allclose(bars(ax, "sim closed loop"), [0.1, 0.3])


# --- the population of learners ---------------------------------------------------------------

def learner_metrics(experiment="cyclical", learners=3, tasks=4, diverge=()) -> pa.Table:
    """Open error 0.4 + 0.05 m + 0.01 t, closed 0.1 + 0.02 m + 0.005 t for learner m, task t;
    closed runs listed in `diverge` as (m, t) diverged."""
    rows = []
    for m in range(learners):
        for t in range(tasks):
            rows.append({LEARNER: m, S.EXPERIMENT: experiment, S.TRIAL: t, S.CONTROLLER: "open",
                         S.ERROR: 0.4 + 0.05 * m + 0.01 * t})
            rows.append({LEARNER: m, S.EXPERIMENT: experiment, S.TRIAL: t, S.CONTROLLER: "closed",
                         S.ERROR: 0.1 + 0.02 * m + 0.005 * t, S.DIVERGED: (m, t) in diverge})
    return metrics(rows)


def by_gid(ax, gid):
    found = [ln for ln in ax.get_lines() if ln.get_gid() == gid]
    assert len(found) == 1, gid
    return found[0]


def test_learners_figure_draws_each_learner_the_population_mean_and_published(tmp_path, cfg, style):
    m = learner_metrics(diverge={(2, 0)})
    rng_for = group_rngs(7)
    fig = learners({"cyclical": m, "gantry": learner_metrics("gantry", learners=2)},
                   {"cyclical": "cyclical", "gantry": "gantry"}, style, outs(tmp_path, "learners"), rng_for,
                   published=cfg["reference"], level=0.95, n_boot=500)
    assert_images(outs(tmp_path, "learners"))
    ax = fig.axes[0]
    ol = np.array([np.mean([0.4 + 0.05 * k + 0.01 * t for t in range(4)]) for k in range(3)])
    cl = np.array([np.mean([0.1 + 0.02 * k + 0.005 * t for t in range(4) if (k, t) != (2, 0)]) for k in range(3)])
    np.testing.assert_allclose(by_gid(ax, "cyclical open learners").get_ydata(), ol)
    np.testing.assert_allclose(by_gid(ax, "cyclical closed learners").get_ydata(), cl)
    np.testing.assert_allclose(by_gid(ax, "cyclical learner 1").get_ydata(), [ol[1], cl[1]])  # paired by a line
    # Population mean over the finished (learner, task) runs and its crossed bootstrap interval,
    # the report's (g2p.analysis.population), from the same named stream.
    cont = [c for c in ax.containers if isinstance(c, ErrorbarContainer) and c.lines[0].get_gid() == "cyclical closed mean"]
    assert len(cont) == 1
    cells = [0.1 + 0.02 * k + 0.005 * t for k in range(3) for t in range(4) if (k, t) != (2, 0)]
    assert cont[0].lines[0].get_ydata()[0] == pytest.approx(np.mean(cells))
    mean, lo, hi = population_interval(m, "closed", 0.95, 500, rng_for)
    assert lo < mean < hi and mean == pytest.approx(np.mean(cells))
    # the tables' interval for the same group (population_summary: summary.md, the report), not another draw
    row = next(r for r in population_summary(m, 500, 0.95, group_rngs(7)).to_pylist()
               if r["controller"] == "closed" and r["condition"] == "")
    assert (row["mean"], row["ci_low"], row["ci_high"]) == (mean, lo, hi)
    seg = cont[0].lines[2][0].get_segments()[0]
    np.testing.assert_allclose(sorted(seg[:, 1]), [lo, hi])
    pub = cfg["reference"]["simulation"]["mean"]
    assert by_gid(ax, "cyclical open published").get_ydata()[0] == pytest.approx(pub["open"]["cyclical"])
    assert by_gid(ax, "gantry closed published").get_ydata()[0] == pytest.approx(pub["closed"]["gantry"])
    assert [t.get_text() for t in ax.texts] == ["1 div."]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["cyclical\n(n = 3 learners)", "gantry\n(n = 2 learners)"]
    # Colours: the one palette.
    pal = cfg["palette"]
    assert to_hex(by_gid(ax, "cyclical open learners").get_color()) == pal["open"]
    assert to_hex(cont[0].lines[0].get_color()) == pal["closed"]
    assert to_hex(by_gid(ax, "cyclical open published").get_color()) == pal["published"]


def test_a_table_without_learner_column_is_one_learner():
    m = learner_metrics(learners=1).drop_columns([LEARNER])
    ids, means, diverged = learner_means(m)
    assert ids.tolist() == [0] and diverged == {"open": 0, "closed": 0}
    np.testing.assert_allclose(means["open"], [np.mean([0.4 + 0.01 * t for t in range(4)])])


def test_colours_come_from_the_palette(tmp_path, cfg, style):
    pal = cfg["palette"]
    fig = sample_run(raw("cyclical", [0]), 0, style, outs(tmp_path, "sample"))
    hip = fig.axes[0]
    assert to_hex(line(hip, "open loop").get_color()) == pal["open"]
    assert to_hex(line(hip, "closed loop").get_color()) == pal["closed"]
    assert to_hex(line(hip, "desired").get_color()) == pal["desired"]
    fig = refinement_curves(refinement_metrics(), style.rows_of(ROWS4), style, outs(tmp_path, "refine"))
    want = [pal["open"], pal["closed"], pal["ol_with_cl_map"], pal["cl_with_ol_map"]]
    assert [to_hex(line(fig.axes[0], r.label).get_color()) for r in style.rows_of(ROWS4)] == want
    with pytest.raises(FigureError, match=r"figures.colors.\['open'\] duplicate palette colours"):
        Style.from_config({**cfg["figures"], "colors": {**cfg["figures"]["colors"], "open": "red"}}, pal)


def test_job_config_is_compared_in_full_but_shown_short(cfg):
    """Snakemake compares params by repr and prints old and new repr in a job's reason; the report
    prints them with str: both are the sections' names and a digest of all their content."""
    from g2p.pipeline import JobConfig

    jc = JobConfig.of(cfg, ("figures", "palette"), "delay")
    params = stage_params(cfg, ("figures", "palette"), {"experiment": "delay"})
    assert dict(jc) == json.loads(params) and repr(jc) == repr(params)  # a job reads the JSON, whole
    assert jc["palette"] == cfg["palette"] and jc["experiment_name"] == "delay"
    assert f"{jc}".startswith("sections experiment delay, figures, numerics, palette (sha256 ")
    assert len(repr(params)) < 100 < len(params)
    for section, key, value in (("palette", "open", "#000001"), ("figures", "dpi", 151)):
        other = {**cfg, section: {**cfg[section], key: value}}  # a change anywhere in the sections
        changed = JobConfig.of(other, ("figures", "palette"), "delay")
        assert repr(changed) != repr(jc) and str(changed) != str(jc)
        assert repr(stage_params(other, ("figures", "palette"), {"experiment": "delay"})) != repr(params)


@pytest.mark.parametrize("paper_figure, suffix", [(4, " (paper fig. 4)"), (None, "")])
def test_a_sample_run_title_names_its_paper_figure_only_if_it_has_one(tmp_path, cfg, paper_figure, suffix):
    """figures.sample_runs.<experiment>.paper_figure: null for an experiment of one's own, whose
    title then claims no figure of the paper."""
    from g2p.figures.render import plot_sample_run

    shard = write_table(raw("cyclical", [0]), tmp_path / "shard.parquet", {})
    cfg["figures"]["sample_runs"]["cyclical"]["paper_figure"] = paper_figure
    job = {**{k: cfg[k] for k in ("figures", "palette")}, "experiment": {"cyclical": cfg["experiment"]["cyclical"]},
           "experiment_name": "cyclical"}
    fig = plot_sample_run(job, {"raw": [shard]}, outs(tmp_path, "sample"))
    exp = cfg["experiment"]["cyclical"]
    assert fig._suptitle.get_text() == f"{exp['number']}. {exp['title']}: sample run, trial 0, learner 0{suffix}"
