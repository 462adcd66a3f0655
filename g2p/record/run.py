"""Rebuild the Rerun recording of one trial from its raw frame logs.

Entity paths (one leg per track, `<run>` its slug such as `open`, `closed`, `closed_delay_4`,
`open_ol_map`; a condition every leg shares is left out of the names):

    world                          view coordinates (z up, as in MuJoCo)
    world/floor                    the floor plane, drawn as a thin box under the legs' reach
    world/<run>                    static offset of the leg (legs side by side along y)
    world/<run>/<body>             body pose from the logged angles (mj_fwdPosition); its geoms below
    world/<run>/chassis/name       the run's name on a dot of its colour, above the chassis (each
                                   further leg's higher, so that names one behind another do not overlap)
    world/<run>/tendons/<T>        tendon path through its wrap points, grey at rest and its muscle's
                                   palette colour at full activation (the first leg's are labelled)
    world/<run>/foot               foot site position
    world/<run>/ghost/<body>       the desired pose (wireframe), posed from the desired angles
    signals/desired/q_des_<joint>  desired angles (shared by every run of the trial), rad
    signals/<run>/<column>         raw-log columns (q_hip, q_knee, act_0..2; chassis_x/_z along a slide)
    signals/<run>/error            mean over joints of |desired - actual| angle, rad
    signals/<run>/qd_corr_<joint>  closed loop: commanded minus desired velocity, rad/s
    signals/refinement             which refinement is playing (recordings spanning several)
    info                           a markdown note: runs, their errors, colours, sources, decimation

Across several refinements (a learning study's sample learner), also one row per run:

    world/<run>/foot_path, world/<run>/ghost/foot_path   the run's foot path and the desired one
    joint_space/<run>, joint_space/desired               its hip-knee path and the desired one
    progress/<run>/error           its error (mean of the joints' RMSE), rad
    progress/loss/<map>            the final training loss of the map that refinement's run used

Colours come from the one palette (conf/palette/paper.yaml): each run its (controller, map)
row's colour, shades of it toward white for several sweep conditions; activations in their
muscle's colour. Every temporal row is on the timelines `sim_time` (s) and `frame`; a
recording spanning several refinements plays them one after another on both, and puts every
row on a third, `refinement`, which it opens on.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import rerun as rr
import rerun.blueprint as rrb

from g2p import palette, paths
from g2p.artifacts import file_sha256
from g2p.artifacts import schema as S
from g2p.artifacts.parquet import read_table, temp_path, write_text
from g2p.experiments import spec
from g2p.kinematics import kinematics, velocities_of
from g2p.metrics import rmse_per_joint
from g2p.plant import JOINTS, TENDONS, Leg
from g2p.plant.model import CHASSIS
from g2p.record import settings
from g2p.record.logs import Track, load_tracks, spread_conditions
from g2p.record.pose import GeomShape, Poses, drawn_bodies, geom_shapes, moving_bodies, pose_frames, slide_offsets
from g2p.record.settings import RecordError

APP_ID = "g2p"


@contextlib.contextmanager
def rrd_stream(out: Path, rec_id: str) -> Iterator[rr.RecordingStream]:
    """A recording saved to a temporary file and renamed to `out` only when the body succeeds,
    so a failed recording never leaves an empty or partial .rrd behind; then its SHA-256 beside
    it (`paths.recording_digest`, checked by `settings.verified_recording`)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_path(out)
    rec = rr.RecordingStream(APP_ID, recording_id=rec_id, send_properties=False)
    try:
        rec.save(tmp)
        yield rec
        rec.flush()
        rec.disconnect()
        digest, sidecar = file_sha256(tmp), Path(paths.recording_digest(out))
        sidecar.unlink(missing_ok=True)  # never the old digest beside the new file, were this stopped here
        os.replace(tmp, out)
        write_text(f"{digest}  {out.name}\n", sidecar)
    finally:
        rec.disconnect()
        if tmp.exists():
            tmp.unlink()
TIME = "sim_time"
FRAME = "frame"
WORLD = "world"
SIGNALS = "signals"
INFO = "info"
ERROR = "error"
REFINEMENT = "refinement"
DESIRED = "desired"
PROGRESS = "progress"
JOINT_SPACE = "joint_space"
QD_CORR = tuple(f"qd_corr_{j}" for j in JOINTS)


@dataclass
class Timing:
    """Global (frame, sim_time) of a track's kept rows, which block (run) each came from and,
    across several refinements, each row's refinement (a third timeline)."""

    frame: np.ndarray
    time: np.ndarray
    block: np.ndarray  # index into track.runs
    local: np.ndarray  # frame index within its run
    refinement: np.ndarray | None = None

    def columns(self) -> list[rr.TimeColumn]:
        cols = [rr.TimeColumn(TIME, duration=self.time), rr.TimeColumn(FRAME, sequence=self.frame)]
        if self.refinement is not None:
            cols.append(rr.TimeColumn(REFINEMENT, sequence=self.refinement))
        return cols


def timing(track: Track, every: int) -> Timing:
    """Keep every `every`-th frame of each run (frame 0 always); runs follow one another."""
    frames, times, blocks, local = [], [], [], []
    f0, t0 = 0, 0.0
    for b, run in enumerate(track.runs):
        keep = np.arange(0, run.n_frames, every)
        frames.append(f0 + keep)
        times.append(t0 + run.timestamp[keep])
        blocks.append(np.full(keep.shape, b))
        local.append(keep)
        f0 += run.n_frames
        t0 += float(run.timestamp[-1])
    tm = Timing(*(np.concatenate(a) for a in (frames, times, blocks, local)))
    if len(track.runs) > 1:
        tm.refinement = np.array([r.refinement for r in track.runs])[tm.block]
    return tm


def block_columns(track: Track) -> list[rr.TimeColumn]:
    """One row per run (refinement): at its refinement and at the frame and time it starts playing."""
    tm = timing(track, max(r.n_frames for r in track.runs))
    return tm.columns()


def _gather(track: Track, tm: Timing, column: str) -> np.ndarray:
    return np.concatenate([run.column(column)[tm.local[tm.block == b]] for b, run in enumerate(track.runs)])


def _rgba(c: Sequence[int]) -> list[int]:
    return [int(v) for v in c] + ([255] if len(c) == 3 else [])


def _shade(c: Sequence[int], k: float) -> list[int]:
    """The colour scaled by k (darker below 1), opaque."""
    return [int(round(v * k)) for v in c[:3]] + [255]


def _tint(c: Sequence[int], k: float, alpha: int = 255) -> list[int]:
    """The colour mixed a share k toward white."""
    return [int(round(v + k * (255 - v))) for v in c[:3]] + [int(alpha)]


def palette_rgb(cfg: Mapping[str, Any], key: str) -> list[int]:
    return list(palette.rgb(palette.hex_color(cfg["palette"], key)))


def muscle_rgb(cfg: Mapping[str, Any]) -> list[list[int]]:
    return [list(palette.rgb(c)) for c in palette.muscle_colors(cfg["palette"])]


def desired_rgba(cfg: Mapping[str, Any], alpha: int) -> list[int]:
    """The palette's desired colour lifted for the viewer's dark background."""
    return _tint(palette_rgb(cfg, DESIRED), float(cfg["record"]["style"]["desired_lift"]), alpha)


def row_colours(cfg: Mapping[str, Any], rows: Sequence[Track]) -> list[list[int]]:
    """Each (controller, map, condition) row's colour: its loop's (or switched map's) palette colour;
    several conditions of one row take shades of it toward white, first to last."""
    tint = float(cfg["record"]["style"]["condition_tint"])
    out = []
    for t in rows:
        same = [u.condition for u in rows if (u.controller, u.map) == (t.controller, t.map)]
        k = tint * same.index(t.condition) / (len(same) - 1) if len(same) > 1 else 0.0
        out.append(_tint(palette.rgb(palette.row_color(cfg["palette"], t.controller, t.map)), k))
    return out


def _quat_xyzw(wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo stores quaternions w-first; Rerun takes them x-first."""
    return np.asarray(wxyz)[..., [1, 2, 3, 0]]


def _rotate(quat_wxyz: np.ndarray, v: np.ndarray) -> np.ndarray:
    w, x, y, z = quat_wxyz
    u = np.array([x, y, z])
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def _shape_archetype(g: GeomShape, colour: list[int], *, fill: rr.components.FillMode | None = None) -> Any:
    """The Rerun archetype drawing geom `g` in its body's frame."""
    q = [_quat_xyzw(g.quat_wxyz)]
    common: dict[str, Any] = {"colors": [colour]}
    if fill is not None:
        common["fill_mode"] = fill
    if g.kind == "box":
        return rr.Boxes3D(half_sizes=[g.size], centers=[g.pos], quaternions=q, **common)
    if g.kind == "capsule":
        # MuJoCo capsules are centred on their pos with half-length size[1] along local z;
        # Rerun's run from their translation along +z, so start at the lower cap centre.
        start = g.pos + _rotate(g.quat_wxyz, np.array([0.0, 0.0, -g.size[1]]))
        return rr.Capsules3D(lengths=[2 * g.size[1]], radii=[g.size[0]], translations=[start], quaternions=q, **common)
    if g.kind == "cylinder":
        return rr.Cylinders3D(lengths=[2 * g.size[1]], radii=[g.size[0]], centers=[g.pos], quaternions=q, **common)
    if g.kind == "sphere":
        return rr.Ellipsoids3D(half_sizes=[[g.size[0]] * 3], centers=[g.pos], **common)
    raise RecordError(f"geom {g.name!r} of kind {g.kind!r} has no drawing on a moving body")


@dataclass
class Layout:
    offset: np.ndarray  # (3,) of the leg in the scene
    colour: list[int]
    label_lift: float  # m above its chassis box, where its name is drawn


def _layouts(tracks: Sequence[Track], cfg: Mapping[str, Any]) -> list[Layout]:
    """Legs side by side along y. The camera looks along that row, so each further leg's name
    is drawn `label_stagger` higher than the one before: names of legs one behind another would
    overlap at one height."""
    lc = cfg["record"]["layout"]
    spacing, lift, stagger = (float(lc[k]) for k in ("run_spacing", "label_lift", "label_stagger"))
    return [Layout(np.array([0.0, i * spacing, 0.0]), c, lift + i * stagger)
            for i, c in enumerate(row_colours(cfg, tracks))]


def _pose_track(leg: Leg, track: Track, tm: Timing, bodies: list[str], tol: float, desired: bool) -> Poses:
    cols = S.Q_DES if desired else S.Q
    q = np.column_stack([_gather(track, tm, c) for c in cols])
    ch = np.column_stack([_gather(track, tm, c) for c in S.CHASSIS])
    return pose_frames(leg, q, ch, bodies, tol)


def log_tendons(rec: rr.RecordingStream, base: str, strips: list[list[np.ndarray]], act: np.ndarray,
                idx: list, cfg: Mapping[str, Any], key: bool) -> None:
    """Tendon paths under `base`/tendons/<T>, each coloured from idle (activation 0) to its
    muscle's palette colour (activation 1); `key` labels them with their names in the 3-D view."""
    st = cfg["record"]["style"]
    idle = np.array(st["tendon_idle"][:3], float)
    for t, (name, full) in enumerate(zip(TENDONS, muscle_rgb(cfg))):
        a = np.clip(act[:, t], 0.0, 1.0)[:, None]
        colours = np.round(idle + a * (np.array(full, float) - idle)).astype(np.uint8)
        path = f"{base}/tendons/{name}"
        extra = {"labels": [name], "show_labels": True} if key else {}
        rec.log(path, rr.LineStrips3D.from_fields(radii=[float(st["tendon_radius"])], **extra), static=True)
        rec.send_columns(path, idx, rr.LineStrips3D.columns(strips=strips[t], colors=colours))


def log_geoms(rec: rr.RecordingStream, base: str, shapes: list[GeomShape], bodies: list[str],
              ghost_bodies: list[str], cfg: Mapping[str, Any]) -> None:
    """The static geoms of a leg in their bodies' frames, and of its desired-pose ghost."""
    ghost = desired_rgba(cfg, int(cfg["record"]["style"]["ghost_alpha"]))
    for g in shapes:
        if g.body in bodies:
            rec.log(f"{base}/{g.body}/{g.name}", _shape_archetype(g, _rgba(np.round(g.rgba * 255).astype(int))),
                    static=True)
        if g.body in ghost_bodies:
            rec.log(f"{base}/ghost/{g.body}/{g.name}",
                    _shape_archetype(g, ghost, fill=rr.components.FillMode.MajorWireframe), static=True)


def log_name(rec: rr.RecordingStream, base: str, shapes: list[GeomShape], name: str, colour: list[int], lift: float,
             cfg: Mapping[str, Any]) -> None:
    """A leg's name on a dot of its colour (its lines' colour in the plots), `lift` m above its
    chassis box (its top as drawn unrotated; the chassis origin on a plant without one); it moves
    with the chassis."""
    top = max((g.pos[2] + g.size[2] for g in shapes if g.body == CHASSIS and g.kind == "box"), default=0.0)
    radius = float(cfg["record"]["style"]["label_dot_radius"])
    rec.log(f"{base}/{CHASSIS}/name", rr.Points3D([[0.0, 0.0, top + lift]], colors=[colour], radii=[radius],
                                                  labels=[name], show_labels=True), static=True)


def log_bodies(rec: rr.RecordingStream, prefix: str, poses: Poses, names: Sequence[str], idx: list) -> None:
    for b in names:
        rec.send_columns(f"{prefix}/{b}", idx,
                         rr.Transform3D.columns(translation=poses.body_pos[b], quaternion=_quat_xyzw(poses.body_quat[b])))


def _log_leg(rec: rr.RecordingStream, leg: Leg, track: Track, lay: Layout, cfg: Mapping[str, Any],
             shapes: list[GeomShape], bodies: list[str], ghost_bodies: list[str], key: bool) -> tuple[Poses, Poses, Timing]:
    """The 3-D entities of one leg; returns its actual and desired poses and their timing."""
    rc = cfg["record"]
    st = rc["style"]
    base = f"{WORLD}/{track.slug}"
    tm = timing(track, int(rc["decimate"]["pose_every"]))
    tol = float(rc["pose_tolerance"])
    poses = _pose_track(leg, track, tm, bodies, tol, desired=False)
    ghost = _pose_track(leg, track, tm, ghost_bodies, tol, desired=True)
    rec.log(base, rr.Transform3D(translation=lay.offset), static=True)
    log_geoms(rec, base, shapes, bodies, ghost_bodies, cfg)
    log_name(rec, base, shapes, track.label, lay.colour, lay.label_lift, cfg)
    idx = tm.columns()
    log_bodies(rec, base, poses, bodies, idx)
    log_bodies(rec, f"{base}/ghost", ghost, ghost_bodies, idx)
    act = np.column_stack([_gather(track, tm, c) for c in S.ACT])
    log_tendons(rec, base, poses.tendons, act, idx, cfg, key)
    rec.log(f"{base}/foot", rr.Points3D.from_fields(radii=[float(st["foot_radius"])], colors=[lay.colour]), static=True)
    rec.send_columns(f"{base}/foot", idx, rr.Points3D.columns(positions=poses.foot))
    return poses, ghost, tm


def _series(rec: rr.RecordingStream, path: str, idx: list, values: np.ndarray, name: str, colour: list[int],
            width: float | None = None) -> None:
    rec.log(path, rr.SeriesLines(names=[name], colors=[colour], widths=None if width is None else [width]), static=True)
    rec.send_columns(path, idx, rr.Scalars.columns(scalars=values))


def _log_desired(rec: rr.RecordingStream, track: Track, cfg: Mapping[str, Any]) -> dict[str, list[str]]:
    """The desired angles, once: every run of a trial (and refinement) tracks the same reference.
    Thick and translucent, so the runs' lines show through it and it is never hidden under them."""
    st = cfg["record"]["style"]
    tm = timing(track, int(cfg["record"]["decimate"]["signal_every"]))
    plots = {}
    for j, joint in enumerate(JOINTS):
        path = f"{SIGNALS}/{DESIRED}/{S.Q_DES[j]}"
        _series(rec, path, tm.columns(), _gather(track, tm, S.Q_DES[j]), f"desired {joint}",
                desired_rgba(cfg, int(st["desired_alpha"])), float(st["desired_width"]))
        plots[joint] = [path]
    return plots


def _log_signals(rec: rr.RecordingStream, leg: Leg, track: Track, lay: Layout, cfg: Mapping[str, Any],
                 slide_columns: Sequence[str]) -> dict[str, list[str]]:
    """The plotted series of one leg; returns plot name -> entity paths."""
    st = cfg["record"]["style"]
    tm = timing(track, int(cfg["record"]["decimate"]["signal_every"]))
    idx = tm.columns()
    base = f"{SIGNALS}/{track.slug}"
    plots: dict[str, list[str]] = {}
    second = _shade(lay.colour, float(st["second_series_shade"]))

    def put(plot: str, column: str, values: np.ndarray, colour: list[int], name: str, width: float) -> None:
        path = f"{base}/{column}"
        _series(rec, path, idx, values, f"{track.label} {name}", colour, width)
        plots.setdefault(plot, []).append(path)

    w = float(st["run_width"])
    for j, joint in enumerate(JOINTS):
        put(joint, S.Q[j], _gather(track, tm, S.Q[j]), lay.colour, joint, w)
    act = st["activation"]
    for col, name, colour in zip(S.ACT, TENDONS, muscle_rgb(cfg)):
        put("activations", col, _gather(track, tm, col), _shade(colour, float(act["shade"][track.controller])), name,
            float(act["width"][track.controller]))
    err = np.mean([np.abs(_gather(track, tm, d) - _gather(track, tm, a)) for d, a in zip(S.Q_DES, S.Q)], axis=0)
    put(ERROR, ERROR, err, lay.colour, ERROR, w)
    if track.controller == "closed":
        # The desired velocity is the reference's: central differences of the desired angles
        # (g2p.kinematics), so commanded minus desired is exactly the feedback's correction.
        corr = []
        for run in track.runs:
            qd_des = velocities_of(kinematics(run.stack(S.Q_DES), leg.dt))
            corr.append(run.stack(S.QD_CMD) - qd_des)
        for j, col in enumerate(QD_CORR):
            vals = np.concatenate([c[tm.local[tm.block == b], j] for b, c in enumerate(corr)])
            put("velocity correction", col, vals, lay.colour if j == 0 else second, JOINTS[j], w)
    for j, col in enumerate(slide_columns):
        put("chassis", col, _gather(track, tm, col), lay.colour if j == 0 else second, col, w)
    return plots


def _log_progress(rec: rr.RecordingStream, track: Track, lay: Layout, poses: Poses, ghost: Poses, tm: Timing,
                  cfg: Mapping[str, Any], first: bool) -> dict[str, list[str]]:
    """Across refinements, one row per run on the `refinement` timeline (and where it starts on the
    others): its error, its foot path against the desired one in 3-D, and its hip-knee path."""
    base, cols = f"{WORLD}/{track.slug}", block_columns(track)
    st = cfg["record"]["style"]
    desired = desired_rgba(cfg, int(st["desired_alpha"]))
    foot = [poses.foot[tm.block == b] for b in range(len(track.runs))]
    rec.log(f"{base}/foot_path", rr.LineStrips3D.from_fields(colors=[lay.colour], radii=[float(st["tendon_radius"]) / 2]),
            static=True)
    rec.send_columns(f"{base}/foot_path", cols, rr.LineStrips3D.columns(strips=foot))
    rec.log(f"{base}/ghost/foot_path", rr.LineStrips3D.from_fields(colors=[desired],
                                                                     radii=[float(st["tendon_radius"]) / 2]), static=True)
    rec.send_columns(f"{base}/ghost/foot_path", cols,
                     rr.LineStrips3D.columns(strips=[ghost.foot[tm.block == b] for b in range(len(track.runs))]))
    err = np.array([rmse_per_joint(r.stack(S.Q_DES), r.stack(S.Q)).mean() for r in track.runs])
    path = f"{PROGRESS}/{track.slug}/{ERROR}"
    rec.log(path, rr.SeriesLines(names=[track.label], colors=[lay.colour], widths=[float(st["run_width"])]), static=True)
    rec.log(path, rr.SeriesPoints(names=[track.label], colors=[lay.colour]), static=True)
    rec.send_columns(path, cols, rr.Scalars.columns(scalars=err))
    every, radius = int(cfg["record"]["decimate"]["signal_every"]), float(st["joint_path_radius"])
    jpath = f"{JOINT_SPACE}/{track.slug}"
    rec.log(jpath, rr.LineStrips2D.from_fields(colors=[lay.colour], radii=[radius]), static=True)
    rec.send_columns(jpath, cols, rr.LineStrips2D.columns(strips=[r.stack(S.Q)[::every] for r in track.runs]))
    if first:
        dpath = f"{JOINT_SPACE}/{DESIRED}"
        rec.log(dpath, rr.LineStrips2D.from_fields(colors=[desired], radii=[2 * radius]), static=True)
        rec.send_columns(dpath, cols, rr.LineStrips2D.columns(strips=[r.stack(S.Q_DES)[::every] for r in track.runs]))
    return {"error by refinement": [path]}


def _log_losses(rec: rr.RecordingStream, loss_paths: Sequence[Path], track: Track, cfg: Mapping[str, Any]) -> list[str]:
    """At each played refinement r, the final training loss of the map that run used (its refit
    after run r - 1; the initial training for r = 1), from the refine stage's loss shards."""
    if not loss_paths:
        return []
    run = track.runs[0]
    parts = [read_table(p, filters=[(S.TRIAL, "=", run.trial), (S.CONDITION, "=", track.condition)])
             for p in loss_paths]
    t = pa.concat_tables(parts)
    out = []
    refs = [r.refinement for r in track.runs]
    for m in sorted(set(t[S.MAP].to_pylist())):
        sel = t.filter(pc.equal(t[S.MAP], m))
        ref, epoch, loss = (sel[c].to_numpy() for c in (S.REFINEMENT, S.EPOCH, S.LOSS))
        # Run r used the map as refit after run r - 1 (refinement 0: the initial training).
        keep = [r for r in refs if np.any(ref == r - 1)]
        if not keep:
            continue
        final = np.array([loss[ref == r - 1][np.argmax(epoch[ref == r - 1])] for r in keep])
        ctrl = "open" if m == "ol_map" else "closed"
        path = f"{PROGRESS}/loss/{m}"
        colour = _rgba(palette.rgb(palette.row_color(cfg["palette"], ctrl, m)))
        rec.log(path, rr.SeriesLines(names=[m], colors=[colour]), static=True)
        rec.log(path, rr.SeriesPoints(names=[m], colors=[colour]), static=True)
        rec.send_columns(path, [rr.TimeColumn(REFINEMENT, sequence=keep)], rr.Scalars.columns(scalars=final))
        out.append(path)
    return out


_PLOT_TITLES = {  # short enough for a panel of the two-column grid; the run panel says the rest (_PLOT_NOTES)
    JOINTS[0]: "hip angle (rad)",
    JOINTS[1]: "knee angle (rad)",
    "activations": "muscle activations (0..1)",
    ERROR: "error |desired - actual| (rad)",
    "velocity correction": "velocity correction (rad/s)",
    "chassis": "chassis position along its slides (m)",
    REFINEMENT: "refinement playing (grey)",
    "error by refinement": "error per refinement (rad)",
    "loss": "final training loss of the map each run used",
}
_PLOT_NOTES = ("Plots: in the angle plots the thick translucent line is the desired angle; activations in the "
               "tendons' colours, open loop dim and thin, closed loop bright; the error is the mean over the joints, "
               "in the runs' colours; the velocity correction is the closed loop's, hip in its run's colour, knee "
               "darker.")


def _info(tracks: Sequence[Track], cfg: Mapping[str, Any], sources: Sequence[Path], skipped: Sequence[str],
          learner: int | None) -> str:
    exp = cfg["experiment"].get(tracks[0].runs[0].experiment, {})
    run0 = tracks[0].runs[0]
    refs = [r.refinement for r in tracks[0].runs]
    rc = cfg["record"]
    played = ""
    if any(refs):  # learning studies; evaluation runs all have refinement 0
        played = f"; refinement {', '.join(map(str, refs))}" + (", played one after another" if len(refs) > 1 else "")
    who = f", learner {learner}" if learner is not None else ""
    lines = [f"## {exp.get('number', '?')}. {exp.get('title', run0.experiment)}: trial {run0.trial}{who}", "",
             f"Plant `{run0.plant}`{played}. Error: mean over joints of the RMSE (rad), from the full log.", "",
             "| run | refinement | frames | RMSE hip | RMSE knee | error |", "| --- | --- | --- | --- | --- | --- |"]
    for t in tracks:
        for r in t.runs:
            rmse = rmse_per_joint(r.stack(S.Q_DES), r.stack(S.Q))
            lines.append(f"| {t.label} | {r.refinement} | {r.n_frames} | {rmse[0]:.4f} | {rmse[1]:.4f} | "
                         f"{rmse.mean():.4f} |")
    for why in skipped:
        lines += ["", f"Left out: {why}"]
    muscles = ", ".join(f"{n} {c}" for n, c in zip(TENDONS, palette.muscle_colors(cfg["palette"])))
    lines += ["", f"Colours (conf/palette): open loop {palette.hex_color(cfg['palette'], 'open')}, closed loop "
              f"{palette.hex_color(cfg['palette'], 'closed')}; tendons grey at rest, their muscle's colour at full "
              f"activation ({muscles}); wireframe and thick translucent lines: desired.", "", _PLOT_NOTES]
    if len(refs) > 1:
        lines += ["", "Scrub the `refinement` timeline: each leg's foot path (and its hip-knee path, thick: desired) at "
                  "that refinement against the desired one; switch to `sim_time` to play the runs one after another."]
    lines += ["", f"Drawn every {rc['decimate']['pose_every']} frames, plotted every "
              f"{rc['decimate']['signal_every']}. Rebuilt from: " + ", ".join(f"`{p}`" for p in sources)]
    return "\n".join(lines)


def _eye(center: np.ndarray, rc: Mapping[str, Any], legs: int, follow: str | None) -> rrb.EyeControls3D:
    cam = rc["camera"]
    d = np.asarray(cam["direction"], float)
    dist = float(cam["distance"]) + float(cam["distance_per_leg"]) * (legs - 1)
    return rrb.archetypes.EyeControls3D(position=center + dist * d / np.linalg.norm(d), look_target=center,
                                        eye_up=[0.0, 0.0, 1.0], tracking_entity=follow)


# Plots whose legend is their key; the others say in their title which plot's colours they share,
# so fewer legends lie over the data.
_LEGENDS = {JOINTS[0], JOINTS[1], "activations", "velocity correction", "chassis", "error by refinement", "loss"}


def _legend(plot: str) -> rrb.PlotLegend:
    return rrb.PlotLegend(corner=rrb.Corner2D.RightBottom, visible=plot in _LEGENDS)


def _blueprint(tracks: Sequence[Track], plots: dict[str, list[str]], rc: Mapping[str, Any], starts: np.ndarray,
               chassis0: np.ndarray, per_leg: bool, floors: Sequence[str], progress: dict[str, list[str]]) -> rrb.Blueprint:
    """starts: (legs, 3) each leg's middle at its first frame, chassis0 its chassis there (world).
    per_leg: one 3-D view per leg in its chassis' frame, so it follows its own chassis (legs on a
    forward slide end metres apart) while the floor slides by; else one view of them all."""
    grid = dict(line_grid=rrb.archetypes.LineGrid3D(visible=False))
    if per_leg:
        scenes = [rrb.Spatial3DView(origin=f"/{WORLD}/{t.slug}/{CHASSIS}", name=f"{t.label} (wireframe: desired pose)",
                                    contents=[f"+ /{WORLD}/{t.slug}/**", *(f"+ /{f}" for f in floors)],
                                    eye_controls=_eye(s - c, rc, 1, None), **grid)
                  for t, s, c in zip(tracks, starts, chassis0)]
        scene: Any = rrb.Vertical(*scenes)
    else:
        center = (starts.min(axis=0) + starts.max(axis=0)) / 2
        scene = rrb.Spatial3DView(origin=f"/{WORLD}", name="leg (wireframe: desired pose)",
                                  eye_controls=_eye(center, rc, len(tracks), None), **grid)
    views = [rrb.TimeSeriesView(origin=f"/{SIGNALS}", contents=[f"+ /{p}" for p in paths], name=_PLOT_TITLES[k],
                                plot_legend=_legend(k))
             for k, paths in plots.items()]
    info = rrb.TextDocumentView(origin=f"/{INFO}", name="run")
    timeline = TIME
    if progress:
        timeline = REFINEMENT
        pviews = [rrb.TimeSeriesView(origin=f"/{PROGRESS}", contents=[f"+ /{p}" for p in paths], name=_PLOT_TITLES[k],
                                     plot_legend=_legend(k))
                  for k, paths in progress.items()]
        joints = rrb.Spatial2DView(origin=f"/{JOINT_SPACE}", name="hip (x) vs knee (y, down), rad")
        right: Any = rrb.Tabs(rrb.Grid(*pviews, joints, info, grid_columns=2, name="by refinement"),
                              rrb.Grid(*views, grid_columns=2, name="within each run (timeline sim_time)"))
    else:
        right = rrb.Grid(*views, info, grid_columns=2)
    return layout(rrb.Horizontal(scene, right, column_shares=[1, 1]), timeline)


def layout(content: Any, timeline: str) -> rrb.Blueprint:
    """Every recording's blueprint: its views, with the side and time panels collapsed."""
    return rrb.Blueprint(content, rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(timeline=timeline, state="collapsed"), auto_views=False)


def _floor(rec: rr.RecordingStream, shapes: list[GeomShape], extent: np.ndarray, rc: Mapping[str, Any]) -> list[str]:
    """World planes as boxes under the region the legs use (MuJoCo planes are unbounded)."""
    margin, thick = float(rc["layout"]["floor_margin"]), float(rc["layout"]["floor_thickness"])
    lo, hi = extent[0] - margin, extent[1] + margin
    out = []
    for g in (g for g in shapes if g.kind == "plane"):
        top = float(g.pos[2])
        centre = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, top - thick / 2]
        half = [(hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2, thick / 2]
        rec.log(f"{WORLD}/{g.name}", rr.Boxes3D(half_sizes=[half], centers=[centre],
                                                 colors=[_rgba(np.round(g.rgba * 255).astype(int))],
                                                 fill_mode=rr.components.FillMode.Solid), static=True)
        out.append(f"{WORLD}/{g.name}")
    return out


def recording_id(experiment: str, trial: int, refinements: Sequence[int], learner: int | None = None) -> str:
    """Stable per run selection, so rebuilding a recording gives the viewer the same recording."""
    refs = "-".join(str(r) for r in refinements)
    who = "" if learner is None else f":learner_{learner}"
    return f"g2p:{experiment}:trial_{trial}{who}:refinement_{refs}"


def record_run(cfg: Mapping[str, Any], raw_paths: Sequence[str | Path], experiment: str, trial: int,
               out: str | Path, refinements: Sequence[int] | None = None, diverged: str = "fail",
               learner: int | None = None, loss_paths: Sequence[str | Path] = ()) -> Path:
    """Write the recording of `trial` of `experiment` to `out` (.rrd) from its raw logs.

    cfg: the resolved config (its `plant`, `record`, `palette`, `experiment` and `main_map`
    sections are read). refinements: which refinement indices to play, in order (None: every
    logged one). learner: an evaluation experiment's learner (None: `record.sample.learner`);
    a refinement study's learner is the trial. loss_paths: a refinement study's loss shards
    (data/training/...), whose final loss per refit is plotted on the refinement timeline.
    diverged: "fail" (a diverged run is an error) or "skip" (its leg is left out and named in
    the recording's note; the pipeline's default set does this so one unstable sweep point
    cannot stop it). Raises RecordError, leaving no file, for a missing or diverged log and
    when nothing is left to draw; the file only appears once complete (written beside `out`,
    then renamed).
    """
    settings.check(cfg)
    rc = cfg["record"]
    if experiment not in cfg["experiment"]:
        raise RecordError(f"unknown experiment {experiment!r}; allowed: {sorted(cfg['experiment'])}")
    if cfg["experiment"][experiment]["kind"] == "refinement":
        if learner not in (None, trial):
            raise RecordError(f"learner={learner!r}: a refinement study's learner is its trial ({trial})")
        learner = None
    else:
        learner = settings.sample_learner(cfg, learner)
    sources = [Path(p) for p in raw_paths]
    selection = load_tracks(sources, experiment, trial, refinements, diverged, learner)
    for why in selection.skipped:
        print(f"left out: {why}")
    tracks = spread_conditions(selection.tracks, rc["max_conditions"])
    plants = {r.plant for t in tracks for r in t.runs}
    if len(plants) != 1:
        raise RecordError(f"{experiment} trial {trial}: runs on several plants {sorted(plants)}; one per recording")
    leg = Leg.load(plants.pop(), spec.plant_cfg(cfg, spec.link_inertia(cfg, experiment)))
    shapes = geom_shapes(leg.model)
    bodies = drawn_bodies(leg.model)
    ghost_bodies = [b for b in moving_bodies(leg.model) if b in bodies]
    slides = slide_offsets(leg)
    # The chassis columns worth plotting: the axes the plant's slides move (none in the air).
    slide_columns = [S.CHASSIS[0] if axis == 0 else S.CHASSIS[1] for _, axis, _ in slides]
    layouts = _layouts(tracks, cfg)

    out = Path(out)
    refs = [r.refinement for r in tracks[0].runs]
    if len(refs) > 1:  # R runs per leg in one file: draw and plot each more sparsely
        dec = rc["decimate"]
        k = int(dec["across_refinements"])
        rc = dict(rc, decimate=dict(dec, pose_every=k * int(dec["pose_every"]), signal_every=k * int(dec["signal_every"])))
        cfg = dict(cfg, record=rc)
    with rrd_stream(out, recording_id(experiment, trial, refs, learner)) as rec:
        rec.log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        points, first, chassis0 = [], [], []
        plots = _log_desired(rec, tracks[0], cfg)
        progress: dict[str, list[str]] = {}
        for i, (track, lay) in enumerate(zip(tracks, layouts)):
            poses, ghost, tm = _log_leg(rec, leg, track, lay, cfg, shapes, bodies, ghost_bodies, key=i == 0)
            pts = np.stack([poses.foot, *poses.body_pos.values()]) + lay.offset  # (bodies + 1, F, 3)
            points.append(pts.reshape(-1, 3))
            first.append(pts[:, 0])
            chassis0.append(poses.chassis[0] + lay.offset)
            for k, v in _log_signals(rec, leg, track, lay, cfg, slide_columns).items():
                plots.setdefault(k, []).extend(v)
            if len(refs) > 1:
                for k, v in _log_progress(rec, track, lay, poses, ghost, tm, cfg, first=i == 0).items():
                    progress.setdefault(k, []).extend(v)
        if len(refs) > 1:
            tm = timing(tracks[0], int(rc["decimate"]["signal_every"]))
            path = f"{SIGNALS}/{REFINEMENT}"
            _series(rec, path, tm.columns(), np.asarray(refs, float)[tm.block], REFINEMENT,
                    desired_rgba(cfg, 255))
            plots[REFINEMENT] = [path]
            losses = _log_losses(rec, [Path(p) for p in loss_paths], tracks[0], cfg)
            if losses:
                progress["loss"] = losses
        allp = np.concatenate(points)
        floors = _floor(rec, shapes, np.stack([allp.min(axis=0), allp.max(axis=0)]), rc)
        rec.log(INFO, rr.TextDocument(_info(tracks, cfg, sources, selection.skipped, learner),
                                      media_type=rr.MediaType.MARKDOWN), static=True)
        # Each eye looks at the middle of its legs as posed at the first frame.
        starts = np.stack([(f.min(axis=0) + f.max(axis=0)) / 2 for f in first])
        per_leg = any(axis == 0 for _, axis, _ in slides) and bool(rc["camera"]["view_per_leg_on_slide"])
        rec.send_blueprint(_blueprint(tracks, plots, rc, starts, np.stack(chassis0), per_leg, floors, progress),
                           make_active=True, make_default=True)
    return out
