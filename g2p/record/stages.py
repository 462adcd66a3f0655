"""Recordings of the stages before any task runs: motor babbling and map training.

`record_babbling` draws one learner's babbling (data/babbling/...): the leg posed from the babbled
angles with its tendons coloured by the babbled activations (a window of `record.babbling.window`
s from the first kept sample), the activations and angles, and the joint-space coverage (every
visited hip-knee angle, the task region outlined). Entity paths:

    world/babbling/<body>, world/babbling/tendons/<T>, world/babbling/foot    the posed leg
    signals/act_<k>, signals/q_<joint>                                        the plotted window
    coverage/visited (static), coverage/task_region (static), coverage/now    hip (x) vs knee (y)

`record_training` draws every main-map learner's training (data/maps/...): its loss per epoch
(static bars, from the map's `loss_curve` metadata, so they show on any timeline) and, on a window of `record.training.window`
s of held-out babbling (the next learner's, which this map never saw), the activations it
predicts beside the ones applied (timeline `sim_time`). Entity paths: `loss/learner_<m>`,
`prediction/learner_<m>/{applied,predicted}/act_<k>`, `info`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from g2p.artifacts import schema as S
from g2p.artifacts.parquet import read_table
from g2p.experiments import spec
from g2p.inverse_map import MapBank
from g2p.plant import JOINTS, TENDONS, Leg
from g2p.record import settings
from g2p.record.pose import drawn_bodies, geom_shapes, pose_frames
from g2p.record.run import (
    FRAME,
    INFO,
    SIGNALS,
    TIME,
    WORLD,
    _eye,
    _floor,
    _series,
    _shade,
    _tint,
    desired_rgba,
    layout,
    log_bodies,
    log_geoms,
    log_name,
    log_tendons,
    muscle_rgb,
    palette_rgb,
    rrd_stream,
)
from g2p.record.settings import RecordError, region

COVERAGE = "coverage"
LOSS = "loss"
PREDICTION = "prediction"
LEG = "babbling"


def _babbling(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(frame_index, timestamp, angles (N, 2), activations (N, 3)) of a babbling file."""
    if not path.exists():
        raise RecordError(f"babbling file {path} does not exist; run the pipeline's babble rule for it first")
    t = read_table(path)
    missing = [c for c in S.BABBLING_SCHEMA.names if c not in t.column_names]
    if missing or t.num_rows == 0:
        raise RecordError(f"{path} is not a babbling table (rows {t.num_rows}, missing columns {missing})")
    col = lambda c: t[c].to_numpy().astype(float)  # noqa: E731
    q = np.column_stack([col(S.KINEMATICS[0]), col(S.KINEMATICS[3])])
    return (t[S.FRAME_INDEX].to_numpy().astype(np.int64), col(S.TIMESTAMP), q, np.column_stack([col(c) for c in S.ACT]))


def _window(timestamp: np.ndarray, seconds: float) -> slice:
    """The samples of the first `seconds` (less than `seconds` after the first one; the relative
    1e-9 absorbs the rounding of timestamps made as (n + 1) dt)."""
    return slice(0, int(np.searchsorted(timestamp, timestamp[0] + seconds - 1e-9 * seconds, side="left")))


def _rest_chassis(leg: Leg) -> np.ndarray:
    """World (x, z) of the chassis of a variant without slides (where every logged frame has it)."""
    data = mujoco.MjData(leg.model)
    mujoco.mj_fwdPosition(leg.model, data)
    return data.xpos[leg.chassis_id][[0, 2]]


def _region(cfg: Mapping[str, Any]) -> np.ndarray:
    """The outlined task region: the configured task's hip_range x knee_range, as a closed strip."""
    (h0, h1), (k0, k1) = region(cfg)
    return np.array([[h0, k0], [h1, k0], [h1, k1], [h0, k1], [h0, k0]], float)


def record_babbling(cfg: Mapping[str, Any], babbling_path: str | Path, out: str | Path,
                    inertia: str | None = None) -> Path:
    """Write the recording of one babbling file to `out` (.rrd).

    cfg: the resolved config (`plant`, `babbling`, `task`, `record`, `palette` are read);
    inertia: the link-inertia option the babbling ran with (None: the plant's).
    """
    settings.check(cfg)
    rc, st = cfg["record"], cfg["record"]["style"]
    src = Path(babbling_path)
    frame, stamp, q, act = _babbling(src)
    leg = Leg.load(cfg["babbling"]["plant"], spec.plant_cfg(cfg, inertia or spec.link_inertia(cfg)))
    win = _window(stamp, float(rc["babbling"]["window"]))
    shapes, bodies = geom_shapes(leg.model), drawn_bodies(leg.model)
    pose_keep = np.arange(win.stop)[:: int(rc["decimate"]["pose_every"])]
    sig_keep = np.arange(win.stop)[:: int(rc["decimate"]["signal_every"])]
    chassis = np.tile(_rest_chassis(leg), (pose_keep.size, 1))
    poses = pose_frames(leg, q[pose_keep], chassis, bodies, float(rc["pose_tolerance"]))
    pose_idx = [rr.TimeColumn(TIME, duration=stamp[pose_keep]), rr.TimeColumn(FRAME, sequence=frame[pose_keep])]
    sig_idx = [rr.TimeColumn(TIME, duration=stamp[sig_keep]), rr.TimeColumn(FRAME, sequence=frame[sig_keep])]
    out = Path(out)
    with rrd_stream(out, f"g2p:babbling:{src.stem}") as rec:
        rec.log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        base = f"{WORLD}/{LEG}"
        log_geoms(rec, base, shapes, bodies, [], cfg)
        log_bodies(rec, base, poses, bodies, pose_idx)
        log_tendons(rec, base, poses.tendons, act[pose_keep], pose_idx, cfg, key=True)
        open_rgb = palette_rgb(cfg, "open") + [255]
        log_name(rec, base, shapes, "babbling", open_rgb, float(rc["layout"]["label_lift"]), cfg)
        rec.log(f"{base}/foot", rr.Points3D.from_fields(radii=[float(st["foot_radius"])], colors=[open_rgb]), static=True)
        rec.send_columns(f"{base}/foot", pose_idx, rr.Points3D.columns(positions=poses.foot))
        pts = np.concatenate([poses.foot, *poses.body_pos.values()])
        _floor(rec, shapes, np.stack([pts.min(axis=0), pts.max(axis=0)]), rc)
        acts, angles = [], []
        for k, (c, name, colour) in enumerate(zip(S.ACT, TENDONS, muscle_rgb(cfg))):
            _series(rec, f"{SIGNALS}/{c}", sig_idx, act[sig_keep, k], f"{name} ({c})", colour + [255])
            acts.append(f"{SIGNALS}/{c}")
        for j, joint in enumerate(JOINTS):
            colour = open_rgb if j == 0 else _shade(open_rgb, float(st["second_series_shade"]))
            _series(rec, f"{SIGNALS}/{S.Q[j]}", sig_idx, q[sig_keep, j], joint, colour, float(st["run_width"]))
            angles.append(f"{SIGNALS}/{S.Q[j]}")
        every = int(rc["babbling"]["coverage_every"])
        radius = float(st["coverage_radius"])
        translucent = _tint(open_rgb, 0.0, int(st["desired_alpha"]))  # dense where the leg dwells
        rec.log(f"{COVERAGE}/visited", rr.Points2D(q[::every], radii=[radius], colors=[translucent]), static=True)
        region = desired_rgba(cfg, 255)
        rec.log(f"{COVERAGE}/task_region", rr.LineStrips2D([_region(cfg)], colors=[region], radii=[radius],
                                                           labels=[f"{rc['babbling']['region_task']} task region"],
                                                           show_labels=True), static=True)
        rec.log(f"{COVERAGE}/now", rr.Points2D.from_fields(radii=[4 * radius], colors=[muscle_rgb(cfg)[0] + [255]]),
                static=True)
        rec.send_columns(f"{COVERAGE}/now", pose_idx, rr.Points2D.columns(positions=q[pose_keep]))
        lo, hi = q.min(axis=0), q.max(axis=0)
        inside = np.mean(np.all((q >= _region(cfg)[0]) & (q <= _region(cfg)[2]), axis=1))
        rec.log(INFO, rr.TextDocument("\n".join([
            f"## Motor babbling: `{src.name}`", "",
            f"{len(q)} samples ({stamp[-1] - stamp[0] + (stamp[1] - stamp[0]):.1f} s after the dropped warm-up) on "
            f"plant `{cfg['babbling']['plant']}`; the 3-D leg and the plots show the first "
            f"{stamp[win.stop - 1] - stamp[0]:.1f} s, the coverage every {every}-th sample of the whole babbling.", "",
            f"Visited hip {lo[0]:.3f}..{hi[0]:.3f} rad, knee {lo[1]:.3f}..{hi[1]:.3f} rad; "
            f"{100 * inside:.1f} % of the samples inside the {rc['babbling']['region_task']} task region (outlined).",
            "", "Tendons: grey at rest, their muscle's colour at full activation (the activation plot's colours).", "",
            f"Rebuilt from `{src}`."]), media_type=rr.MediaType.MARKDOWN), static=True)
        center = (pts.min(axis=0) + pts.max(axis=0)) / 2
        scene = rrb.Spatial3DView(origin=f"/{WORLD}", name="babbling leg, tendons coloured by activation",
                                  contents=[f"+ /{WORLD}/**"], eye_controls=_eye(center, rc, 1, None),
                                  line_grid=rrb.archetypes.LineGrid3D(visible=False))
        legend = rrb.PlotLegend(corner=rrb.Corner2D.RightBottom)
        right = rrb.Grid(
            rrb.TimeSeriesView(origin=f"/{SIGNALS}", contents=[f"+ /{p}" for p in acts], name="babbled activations (0..1)",
                               plot_legend=legend),
            rrb.TimeSeriesView(origin=f"/{SIGNALS}", contents=[f"+ /{p}" for p in angles], name="joint angles (rad)",
                               plot_legend=legend),
            rrb.Spatial2DView(origin=f"/{COVERAGE}", name="coverage: hip (x) vs knee (y, down), rad; outline: task region"),
            rrb.TextDocumentView(origin=f"/{INFO}", name="babbling"), grid_columns=2)
        rec.send_blueprint(layout(rrb.Horizontal(scene, right, column_shares=[1, 1]), TIME),
                           make_active=True, make_default=True)
    return out


def record_training(cfg: Mapping[str, Any], map_paths: Sequence[str | Path], babbling_paths: Sequence[str | Path],
                    out: str | Path) -> Path:
    """Write the map-training recording of learners 0..M-1 to `out` (.rrd).

    map_paths[m] is learner m's map, trained on babbling_paths[m]. Learner m's predictions are
    drawn on babbling_paths[(m + 1) % M], babbling it never trained on (with one learner there
    is none: its own babbling is used and the view says so).
    """
    settings.check(cfg)
    maps, babs = [Path(p) for p in map_paths], [Path(p) for p in babbling_paths]
    if not maps or len(maps) != len(babs):
        raise RecordError(f"record_training needs one babbling file per map; got {len(maps)} maps and {len(babs)} "
                          f"babbling files")
    for p in maps:
        if not p.exists():
            raise RecordError(f"map {p} does not exist; run the pipeline's train_map rule for it first")
    rc, st = cfg["record"], cfg["record"]["style"]
    M = len(maps)
    open_rgb = palette_rgb(cfg, "open")
    tint = float(st["condition_tint"])
    colours = [_tint(open_rgb, tint * m / (M - 1) if M > 1 else 0.0) for m in range(M)]
    act_cfg = st["activation"]
    applied_w, predicted_w = float(st["desired_width"]), float(act_cfg["width"]["closed"])
    out = Path(out)
    rows, tabs = [], []
    with rrd_stream(out, f"g2p:training:{out.stem}") as rec:
        for m, path in enumerate(maps):
            bank = MapBank.load(path)
            curve = np.asarray(bank.meta.get("loss_curve", []), float)
            if curve.size == 0:
                raise RecordError(f"{path} has no loss_curve in its metadata (not written by train_map?)")
            # Static bars (one per epoch), so the curve shows whatever the time cursor is on.
            rec.log(f"{LOSS}/learner_{m}", rr.BarChart(curve, color=colours[m], abscissa=np.arange(1, curve.size + 1)),
                    static=True)
            held = babs[(m + 1) % M]
            _, stamp, _, act = _babbling(held)
            kin = np.column_stack([read_table(held, columns=list(S.KINEMATICS))[c].to_numpy() for c in S.KINEMATICS])
            win = _window(stamp, float(rc["training"]["window"]))
            keep = np.arange(win.stop)[:: int(rc["decimate"]["signal_every"])]
            pred = bank.predict(kin[None, win], None)[0].astype(float)
            idx = [rr.TimeColumn(TIME, duration=stamp[keep] - stamp[0])]
            paths = []
            for k, (c, name, colour) in enumerate(zip(S.ACT, TENDONS, muscle_rgb(cfg))):
                ap, pp = f"{PREDICTION}/learner_{m}/applied/{c}", f"{PREDICTION}/learner_{m}/predicted/{c}"
                _series(rec, ap, idx, act[keep, k], f"{name} applied", _tint(colour, 0.0, int(st["desired_alpha"])),
                        applied_w)
                _series(rec, pp, idx, pred[keep - win.start, k], f"{name} predicted", colour + [255], predicted_w)
                paths += [ap, pp]
            mse = float(np.mean((pred - act[win]) ** 2))
            seen = "held out" if M > 1 else "its own training babbling: one learner, nothing held out"
            rows.append(f"| {m} | `{path.name}` | {curve.size} | {curve[-1]:.5f} | `{held.name}` ({seen}) | {mse:.5f} |")
            tabs.append(rrb.Vertical(
                rrb.BarChartView(origin=f"/{LOSS}/learner_{m}", name=f"learner {m}: training loss per epoch",
                                 plot_legend=rrb.PlotLegend(visible=False)),
                rrb.TimeSeriesView(origin=f"/{PREDICTION}/learner_{m}", plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.RightTop),
                                   name=f"learner {m}: predicted (thin) vs applied (thick) activations on held-out babbling"),
                name=f"learner {m}"))
        rec.log(INFO, rr.TextDocument("\n".join([
            "## Inverse-map training", "",
            f"Per learner: the training loss per epoch, and on the first {float(rc['training']['window']):g} s of "
            f"babbling it never trained on (the next learner's), the activations it predicts (thin, unclipped) over "
            f"the applied ones (thick, translucent), in the muscles' colours.", "",
            "| learner | map | epochs | final loss | predicted on | MSE of prediction |",
            "| --- | --- | --- | --- | --- | --- |", *rows, "",
            "Rebuilt from: " + ", ".join(f"`{p}`" for p in [*maps, *babs])]), media_type=rr.MediaType.MARKDOWN),
            static=True)
        bp = layout(rrb.Vertical(rrb.Tabs(*tabs), rrb.TextDocumentView(origin=f"/{INFO}", name="maps"),
                                 row_shares=[3, 1]), TIME)
        rec.send_blueprint(bp, make_active=True, make_default=True)
    return out
