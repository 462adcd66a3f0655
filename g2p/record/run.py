"""Rebuild the Rerun recording of one trial from its raw frame logs.

Entity paths (one leg per track, `<run>` its slug such as `open`, `closed`, `closed_delay_4`,
`open_ol_map`; a condition every leg shares is left out of the names):

    world                          view coordinates (z up, as in MuJoCo)
    world/floor                    the floor plane, drawn as a thin box under the legs' reach
    world/<run>                    static offset of the leg (legs side by side along y)
    world/<run>/<body>             body pose from the logged angles (mj_fwdPosition); its geoms below
    world/<run>/tendons/<T>        tendon path through its wrap points, coloured by activation
    world/<run>/foot               foot site position
    world/<run>/ghost/<body>       the desired pose (wireframe), posed from the desired angles
    signals/desired/q_des_<joint>  desired angles (shared by every run of the trial), rad
    signals/<run>/<column>         raw-log columns (q_hip, q_knee, act_0..2; chassis_x/_z along a slide)
    signals/<run>/error            mean over joints of |desired - actual| angle, rad
    signals/<run>/qd_corr_<joint>  closed loop: commanded minus desired velocity, rad/s
    signals/refinement             which refinement is playing (recordings spanning several)
    info                           a markdown note: runs, their errors, sources, decimation

Every temporal row is on two timelines, `sim_time` (s) and `frame`. A recording spanning
several refinements plays them one after another on both timelines.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from g2p.artifacts import schema as S
from g2p.artifacts.parquet import temp_path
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
    so a failed recording never leaves an empty or partial .rrd behind."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_path(out)
    rec = rr.RecordingStream(APP_ID, recording_id=rec_id, send_properties=False)
    try:
        rec.save(tmp)
        yield rec
        rec.flush()
        rec.disconnect()
        os.replace(tmp, out)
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
QD_CORR = tuple(f"qd_corr_{j}" for j in JOINTS)


@dataclass
class Timing:
    """Global (frame, sim_time) of a track's kept rows and which block (refinement) each came from."""

    frame: np.ndarray
    time: np.ndarray
    block: np.ndarray  # index into track.runs
    local: np.ndarray  # frame index within its run

    def columns(self) -> list[rr.TimeColumn]:
        return [rr.TimeColumn(TIME, duration=self.time), rr.TimeColumn(FRAME, sequence=self.frame)]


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
    return Timing(*(np.concatenate(a) for a in (frames, times, blocks, local)))


def _gather(track: Track, tm: Timing, column: str) -> np.ndarray:
    return np.concatenate([run.column(column)[tm.local[tm.block == b]] for b, run in enumerate(track.runs)])


def _rgba(c: Sequence[int]) -> list[int]:
    return [int(v) for v in c] + ([255] if len(c) == 3 else [])


def _shade(c: Sequence[int], k: float) -> list[int]:
    return [int(round(v * k)) for v in c[:3]] + [255]


def _quat_xyzw(wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo stores quaternions w-first; Rerun takes them x-first."""
    return np.asarray(wxyz)[..., [1, 2, 3, 0]]


def _rotate(quat_wxyz: np.ndarray, v: np.ndarray) -> np.ndarray:
    w, x, y, z = quat_wxyz
    u = np.array([x, y, z])
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def _shape_archetype(g: GeomShape, colour: list[int], *, label: str | None = None,
                     fill: rr.components.FillMode | None = None) -> Any:
    """The Rerun archetype drawing geom `g` in its body's frame."""
    q = [_quat_xyzw(g.quat_wxyz)]
    common: dict[str, Any] = {"colors": [colour]}
    if fill is not None:
        common["fill_mode"] = fill
    if label is not None:
        common["labels"] = [label]
        common["show_labels"] = True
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


def _layouts(tracks: Sequence[Track], rc: Mapping[str, Any]) -> list[Layout]:
    spacing = float(rc["layout"]["run_spacing"])
    count = {"open": 0, "closed": 0}
    out = []
    for i, t in enumerate(tracks):
        pal = rc["style"]["palette"][t.controller]
        out.append(Layout(np.array([0.0, i * spacing, 0.0]), _rgba(pal[count[t.controller] % len(pal)])))
        count[t.controller] += 1
    return out


def _pose_track(leg: Leg, track: Track, tm: Timing, bodies: list[str], tol: float, desired: bool) -> Poses:
    cols = S.Q_DES if desired else S.Q
    q = np.column_stack([_gather(track, tm, c) for c in cols])
    ch = np.column_stack([_gather(track, tm, c) for c in S.CHASSIS])
    return pose_frames(leg, q, ch, bodies, tol)


def _log_leg(rec: rr.RecordingStream, leg: Leg, track: Track, lay: Layout, rc: Mapping[str, Any],
             shapes: list[GeomShape], bodies: list[str], ghost_bodies: list[str]) -> Poses:
    """The 3-D entities of one leg; returns its actual-pose batch (for the floor's extent)."""
    st = rc["style"]
    base = f"{WORLD}/{track.slug}"
    tm = timing(track, int(rc["decimate"]["pose_every"]))
    tol = float(rc["pose_tolerance"])
    poses = _pose_track(leg, track, tm, bodies, tol, desired=False)
    ghost = _pose_track(leg, track, tm, ghost_bodies, tol, desired=True)
    rec.log(base, rr.Transform3D(translation=lay.offset), static=True)
    for g in shapes:
        if g.body in bodies:
            rec.log(f"{base}/{g.body}/{g.name}",
                    _shape_archetype(g, _rgba(np.round(g.rgba * 255).astype(int)),
                                     label=track.label if g.body == CHASSIS and g.kind == "box" else None),
                    static=True)
        if g.body in ghost_bodies:
            rec.log(f"{base}/ghost/{g.body}/{g.name}",
                    _shape_archetype(g, _rgba(st["ghost"]), fill=rr.components.FillMode.MajorWireframe), static=True)
    idx = tm.columns()
    for prefix, ps, names in ((base, poses, bodies), (f"{base}/ghost", ghost, ghost_bodies)):
        for b in names:
            rec.send_columns(f"{prefix}/{b}", idx,
                             rr.Transform3D.columns(translation=ps.body_pos[b], quaternion=_quat_xyzw(ps.body_quat[b])))
    idle = np.array(st["tendon_idle"][:3], float)
    for t, name in enumerate(TENDONS):
        act = np.clip(_gather(track, tm, S.ACT[t]), 0.0, 1.0)[:, None]
        full = leg.model.tendon_rgba[t, :3] * 255.0
        colours = np.round(idle + act * (full - idle)).astype(np.uint8)
        path = f"{base}/tendons/{name}"
        rec.log(path, rr.LineStrips3D.from_fields(radii=[float(st["tendon_radius"])]), static=True)
        rec.send_columns(path, idx, rr.LineStrips3D.columns(strips=poses.tendons[t], colors=colours))
    rec.log(f"{base}/foot", rr.Points3D.from_fields(radii=[float(st["foot_radius"])], colors=[lay.colour]), static=True)
    rec.send_columns(f"{base}/foot", idx, rr.Points3D.columns(positions=poses.foot))
    return poses


def _series(rec: rr.RecordingStream, path: str, idx: list, values: np.ndarray, name: str, colour: list[int]) -> None:
    rec.log(path, rr.SeriesLines(names=[name], colors=[colour]), static=True)
    rec.send_columns(path, idx, rr.Scalars.columns(scalars=values))


def _log_desired(rec: rr.RecordingStream, track: Track, rc: Mapping[str, Any]) -> dict[str, list[str]]:
    """The desired angles, once: every run of a trial (and refinement) tracks the same reference."""
    tm = timing(track, int(rc["decimate"]["signal_every"]))
    plots = {}
    for j, joint in enumerate(JOINTS):
        path = f"{SIGNALS}/{DESIRED}/{S.Q_DES[j]}"
        _series(rec, path, tm.columns(), _gather(track, tm, S.Q_DES[j]), f"desired {S.Q_DES[j]}",
                _rgba(rc["style"]["desired"]))
        plots[joint] = [path]
    return plots


def _log_signals(rec: rr.RecordingStream, leg: Leg, track: Track, lay: Layout, rc: Mapping[str, Any],
                 slide_columns: Sequence[str]) -> dict[str, list[str]]:
    """The plotted series of one leg; returns plot name -> entity paths."""
    st = rc["style"]
    tm = timing(track, int(rc["decimate"]["signal_every"]))
    idx = tm.columns()
    base = f"{SIGNALS}/{track.slug}"
    plots: dict[str, list[str]] = {}

    def put(plot: str, column: str, values: np.ndarray, colour: list[int]) -> None:
        path = f"{base}/{column}"
        _series(rec, path, idx, values, f"{track.label} {column}", colour)
        plots.setdefault(plot, []).append(path)

    for j, joint in enumerate(JOINTS):
        put(joint, S.Q[j], _gather(track, tm, S.Q[j]), lay.colour)
    for m, col in enumerate(S.ACT):
        put("activations", col, _gather(track, tm, col), _shade(lay.colour, float(st["muscle_shade"][m])))
    err = np.mean([np.abs(_gather(track, tm, d) - _gather(track, tm, a)) for d, a in zip(S.Q_DES, S.Q)], axis=0)
    put(ERROR, ERROR, err, lay.colour)
    if track.controller == "closed":
        # The desired velocity is the reference's: central differences of the desired angles
        # (g2p.kinematics), so commanded minus desired is exactly the feedback's correction.
        corr = []
        for run in track.runs:
            qd_des = velocities_of(kinematics(run.stack(S.Q_DES), leg.dt))
            corr.append(run.stack(S.QD_CMD) - qd_des)
        for j, col in enumerate(QD_CORR):
            vals = np.concatenate([c[tm.local[tm.block == b], j] for b, c in enumerate(corr)])
            put("velocity correction", col, vals, _shade(lay.colour, float(st["muscle_shade"][j])))
    for j, col in enumerate(slide_columns):
        put("chassis", col, _gather(track, tm, col), _shade(lay.colour, float(st["muscle_shade"][j])))
    return plots


_PLOT_TITLES = {
    JOINTS[0]: "hip angle (rad): desired grey",
    JOINTS[1]: "knee angle (rad): desired grey",
    "activations": "muscle activations (0..1)",
    ERROR: "error |desired - actual| (rad, mean of joints)",
    "velocity correction": "closed loop: velocity correction (rad/s)",
    "chassis": "chassis position along its slides (m)",
    REFINEMENT: "refinement playing",
}


def _info(tracks: Sequence[Track], cfg: Mapping[str, Any], sources: Sequence[Path], skipped: Sequence[str]) -> str:
    exp = cfg["experiment"].get(tracks[0].runs[0].experiment, {})
    run0 = tracks[0].runs[0]
    refs = [r.refinement for r in tracks[0].runs]
    rc = cfg["record"]
    played = ""
    if any(refs):  # learning studies; evaluation runs all have refinement 0
        played = f"; refinement {', '.join(map(str, refs))}" + (", played one after another" if len(refs) > 1 else "")
    lines = [f"## {exp.get('number', '?')}. {exp.get('title', run0.experiment)}: trial {run0.trial}", "",
             f"Plant `{run0.plant}`{played}. Error: mean over joints of the RMSE (rad), from the full log.", "",
             "| run | refinement | frames | RMSE hip | RMSE knee | error |", "| --- | --- | --- | --- | --- | --- |"]
    for t in tracks:
        for r in t.runs:
            rmse = rmse_per_joint(r.stack(S.Q_DES), r.stack(S.Q))
            lines.append(f"| {t.label} | {r.refinement} | {r.n_frames} | {rmse[0]:.4f} | {rmse[1]:.4f} | "
                         f"{rmse.mean():.4f} |")
    for why in skipped:
        lines += ["", f"Left out: {why}"]
    lines += ["", f"Drawn every {rc['decimate']['pose_every']} frames, plotted every "
              f"{rc['decimate']['signal_every']}. Rebuilt from: " + ", ".join(f"`{p}`" for p in sources)]
    return "\n".join(lines)


def _blueprint(tracks: Sequence[Track], plots: dict[str, list[str]], rc: Mapping[str, Any], center: np.ndarray,
               follow: Track | None) -> rrb.Blueprint:
    cam = rc["camera"]
    d = np.asarray(cam["direction"], float)
    dist = float(cam["distance"]) + float(cam["distance_per_leg"]) * (len(tracks) - 1)
    eye = rrb.archetypes.EyeControls3D(position=center + dist * d / np.linalg.norm(d), look_target=center,
                                       eye_up=[0.0, 0.0, 1.0],
                                       tracking_entity=None if follow is None else f"/{WORLD}/{follow.slug}/{CHASSIS}")
    scene = rrb.Spatial3DView(origin=f"/{WORLD}", name="leg (wireframe: desired pose)", eye_controls=eye,
                              line_grid=rrb.archetypes.LineGrid3D(visible=False))
    views = [rrb.TimeSeriesView(origin=f"/{SIGNALS}", contents=[f"+ /{p}" for p in paths], name=_PLOT_TITLES[k])
             for k, paths in plots.items()]
    return rrb.Blueprint(
        rrb.Horizontal(scene, rrb.Grid(*views, rrb.TextDocumentView(origin=f"/{INFO}", name="run"), grid_columns=2),
                       column_shares=[1, 1]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=TIME, state="collapsed"),
        auto_views=False,
    )


def _floor(rec: rr.RecordingStream, shapes: list[GeomShape], extent: np.ndarray, rc: Mapping[str, Any]) -> None:
    """World planes as boxes under the region the legs use (MuJoCo planes are unbounded)."""
    margin, thick = float(rc["layout"]["floor_margin"]), float(rc["layout"]["floor_thickness"])
    lo, hi = extent[0] - margin, extent[1] + margin
    planes = [g for g in shapes if g.kind == "plane"]
    for g in planes:
        top = float(g.pos[2])
        centre = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, top - thick / 2]
        half = [(hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2, thick / 2]
        rec.log(f"{WORLD}/{g.name}", rr.Boxes3D(half_sizes=[half], centers=[centre],
                                                 colors=[_rgba(np.round(g.rgba * 255).astype(int))],
                                                 fill_mode=rr.components.FillMode.Solid), static=True)


def recording_id(experiment: str, trial: int, refinements: Sequence[int]) -> str:
    """Stable per run selection, so rebuilding a recording gives the viewer the same recording."""
    refs = "-".join(str(r) for r in refinements)
    return f"g2p:{experiment}:trial_{trial}:refinement_{refs}"


def record_run(cfg: Mapping[str, Any], raw_paths: Sequence[str | Path], experiment: str, trial: int,
               out: str | Path, refinements: Sequence[int] | None = None, diverged: str = "fail") -> Path:
    """Write the recording of `trial` of `experiment` to `out` (.rrd) from its raw logs.

    cfg: the resolved config (its `plant`, `record` and `experiment` sections are read).
    refinements: which refinement indices to play, in order (None: every logged one).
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
    sources = [Path(p) for p in raw_paths]
    selection = load_tracks(sources, experiment, trial, refinements, diverged)
    for why in selection.skipped:
        print(f"left out: {why}")
    tracks = spread_conditions(selection.tracks, rc["max_conditions"])
    plants = {r.plant for t in tracks for r in t.runs}
    if len(plants) != 1:
        raise RecordError(f"{experiment} trial {trial}: runs on several plants {sorted(plants)}; one per recording")
    leg = Leg.load(plants.pop(), cfg["plant"])
    shapes = geom_shapes(leg.model)
    bodies = drawn_bodies(leg.model)
    ghost_bodies = [b for b in moving_bodies(leg.model) if b in bodies]
    slides = slide_offsets(leg)
    # The chassis columns worth plotting: the axes the plant's slides move (none in the air).
    slide_columns = [S.CHASSIS[0] if axis == 0 else S.CHASSIS[1] for _, axis, _ in slides]
    layouts = _layouts(tracks, rc)

    out = Path(out)
    refs = [r.refinement for r in tracks[0].runs]
    with rrd_stream(out, recording_id(experiment, trial, refs)) as rec:
        rec.log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        points, first = [], []
        plots = _log_desired(rec, tracks[0], rc)
        for track, lay in zip(tracks, layouts):
            poses = _log_leg(rec, leg, track, lay, rc, shapes, bodies, ghost_bodies)
            pts = np.stack([poses.foot, *poses.body_pos.values()]) + lay.offset  # (bodies + 1, F, 3)
            points.append(pts.reshape(-1, 3))
            first.append(pts[:, 0])
            for k, v in _log_signals(rec, leg, track, lay, rc, slide_columns).items():
                plots.setdefault(k, []).extend(v)
        if len(refs) > 1:
            tm = timing(tracks[0], int(rc["decimate"]["signal_every"]))
            path = f"{SIGNALS}/{REFINEMENT}"
            _series(rec, path, tm.columns(), np.asarray(refs, float)[tm.block], REFINEMENT, _rgba(rc["style"]["desired"]))
            plots[REFINEMENT] = [path]
        allp = np.concatenate(points)
        _floor(rec, shapes, np.stack([allp.min(axis=0), allp.max(axis=0)]), rc)
        rec.log(INFO, rr.TextDocument(_info(tracks, cfg, sources, selection.skipped), media_type=rr.MediaType.MARKDOWN),
                static=True)
        # The eye looks at the middle of the legs as posed at the first frame.
        first_pts = np.concatenate(first)
        start = (first_pts.min(axis=0) + first_pts.max(axis=0)) / 2
        follow = None
        if any(axis == 0 for _, axis, _ in slides) and bool(rc["camera"]["track_moving_chassis"]):
            # Legs on a forward slide can end metres apart: the eye follows the one that travels farthest.
            travel = [max(abs(r.column(S.CHASSIS[0])[-1] - r.column(S.CHASSIS[0])[0]) for r in t.runs) for t in tracks]
            follow = tracks[int(np.argmax(travel))]
        rec.send_blueprint(_blueprint(tracks, plots, rc, start, follow), make_active=True, make_default=True)
    return out
