"""Per-run metrics from raw frame logs."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pytest

from g2p.analysis.tables import BadFrames, metrics_from_files, metrics_from_frames, read_metrics
from g2p.artifacts import schema as S
from g2p.artifacts.parquet import CorruptArtifactError, provenance, write_table


def _frames(runs: list[tuple[np.ndarray, np.ndarray, str]]) -> pa.Table:
    """Raw frames of runs (desired, actual, divergence reason: "" for a valid run)."""
    cols: dict[str, list] = {c: [] for c in S.RAW_SCHEMA.names}
    for trial, (qd, q, why) in enumerate(runs):
        n = len(qd)
        for k, v in ((S.EXPERIMENT, "x"), (S.TRIAL, trial), (S.LEARNER, 0), (S.CONTROLLER, "closed"),
                     (S.CONDITION, ""), (S.CONDITION_VALUE, np.nan), (S.MAP, "main"), (S.REFINEMENT, 0),
                     (S.PLANT, "in_air"), (S.DIVERGED, bool(why)), (S.DIVERGENCE_REASON, why)):
            cols[k] += [v] * n
        cols[S.QD_CMD_OUTSIDE] += [i % 4 == 0 for i in range(n)]  # every fourth frame
        cols[S.FRAME_INDEX] += list(range(n))
        cols[S.TIMESTAMP] += list((np.arange(n) + 1) * 0.005)
        for j, c in enumerate(S.Q_DES):
            cols[c] += list(qd[:, j])
        for j, c in enumerate(S.Q):
            cols[c] += list(q[:, j])
        for c in S.ACT + S.QD_CMD:
            cols[c] += [0.5] * n
        cols[S.CHASSIS[0]] += list(np.linspace(0, 1, n))
        cols[S.CHASSIS[1]] += [0.1] * n
    return pa.Table.from_pydict(cols, schema=S.RAW_SCHEMA)


def test_metrics_are_rmse_per_joint_and_identical_runs_get_identical_values():
    rng = np.random.default_rng(0)
    qd = rng.normal(size=(997, 2)).astype(np.float32)
    q = (qd + rng.normal(scale=0.1, size=qd.shape)).astype(np.float32)
    other = rng.normal(size=(501, 2)).astype(np.float32)
    t = _frames([(other, other * 0.5, ""), (qd, q, ""), (other, other, ""), (qd, q, "")])
    m = metrics_from_frames(t).to_pandas()
    expected = np.sqrt(((qd.astype(float) - q.astype(float)) ** 2).mean(0))
    assert m.rmse_hip[1] == pytest.approx(expected[0], rel=1e-12)
    assert m.rmse_knee[1] == pytest.approx(expected[1], rel=1e-12)
    assert m.error[1] == pytest.approx(expected.mean(), rel=1e-12)
    assert m.error[2] == 0.0
    # the same run at another position in the file: bitwise the same metrics
    assert m.error[1] == m.error[3] and m.rmse_hip[1] == m.rmse_hip[3]
    assert m.forward_travel[0] == pytest.approx(1.0)


def test_diverged_runs_keep_nan_metrics():
    qd = np.zeros((10, 2), np.float32)
    t = _frames([(qd, qd + 1, "MuJoCo warning"), (qd, qd + 1, "")])
    m = metrics_from_frames(t).to_pandas()
    assert np.isnan(m.error[0]) and m.diverged[0] and m.divergence_reason[0] == "MuJoCo warning"
    assert m.error[1] == pytest.approx(1.0) and not m.diverged[1]


def test_experiment_metrics_period_hold_error_and_standing(quick_cfg):
    """task_period from the trial's task, hold_error over the last hold_window s, and the depth
    below standing (standing height at the final desired angles minus the final chassis z)."""
    from g2p.plant.standing import standing_chassis_height

    cfg = quick_cfg
    n = 400
    qd = np.zeros((n, 2), np.float32)
    q = np.zeros((n, 2), np.float32)
    q[-100:] = 0.3  # off by 0.3 rad on both joints over the last 100 frames (0.5 s)
    t = _frames([(qd, q, "")])
    # the posture experiment runs on the heavy plant, whose chassis slides along z
    t = t.set_column(t.schema.get_field_index(S.PLANT), S.PLANT, pa.array(["heavy"] * n))
    standing = standing_chassis_height(cfg["plant"], "heavy", [0.0, 0.0])
    z = np.full(n, standing - 0.4, np.float32)
    t = t.set_column(t.schema.get_field_index(S.CHASSIS[1]), S.CHASSIS[1], pa.array(z))
    exp = dict(cfg["experiment"]["posture"], hold_window=1.0, collapse_drop=0.15)
    c = dict(cfg, experiment={**cfg["experiment"], "posture": exp})
    m = metrics_from_frames(t, c, "posture").to_pandas()
    # 200 frames in the 1 s window, 100 of them off by 0.3: RMSE 0.3 * sqrt(1/2) per joint
    assert m.hold_error[0] == pytest.approx(0.3 * np.sqrt(0.5), rel=1e-6)
    assert m.outside_training[0] == pytest.approx(0.25)  # every fourth of the 400 frames
    assert m.below_standing[0] == pytest.approx(0.4, abs=1e-6)
    assert bool(m.collapsed[0])
    assert np.isnan(m.task_period[0])
    # cycle-period sweep: each trial's own period; an in-air chassis is never "below standing"
    cp = metrics_from_frames(_frames([(qd, q, ""), (qd, q, "")]), cfg, "cycle_period").to_pandas()
    sweep = cfg["experiment"]["cycle_period"]["trial_sweep"]
    periods = np.linspace(sweep["start"], sweep["stop"], cfg["experiment"]["cycle_period"]["trials"])
    np.testing.assert_allclose(cp.task_period, periods[:2])
    assert cp.below_standing.isna().all() and not cp.collapsed.any()


def test_metrics_from_files_read_row_groups_and_carry_runs_across_them(tmp_path):
    """A file is read a row group at a time; a run split between groups (here every run is) is
    carried over whole, so the metrics equal those of the whole table, row for row."""
    from g2p.analysis.tables import metrics_from_files
    from g2p.artifacts.parquet import ParquetSink

    rng = np.random.default_rng(3)
    runs = [(rng.normal(size=(n, 2)), rng.normal(size=(n, 2)), "") for n in (7, 30, 3, 12)]
    table = _frames(runs)
    path = tmp_path / "runs.parquet"
    with ParquetSink(path, S.RAW_SCHEMA, {"g2p.seed": "1"}, **S.RAW_WRITE_OPTIONS) as sink:
        for s in range(0, table.num_rows, 5):  # row groups of 5 frames: runs cross group boundaries
            sink.write(table.slice(s, 5))
        sink.close()
    import pyarrow.parquet as pq

    assert pq.ParquetFile(path).num_row_groups == 11
    got = metrics_from_files([path])
    assert got.to_pandas().equals(metrics_from_frames(table).to_pandas())  # NaN keys compare equal here
    assert got[S.N_FRAMES].to_pylist() == [7, 30, 3, 12]


def test_summary_rows_read_as_their_sweep_in_number_order():
    from g2p.analysis.population import group_rngs, population_summary
    from g2p.analysis.tables import condition_label, format_summary

    assert condition_label("delay=10", 0.005) == "delay 10 steps (50 ms)"
    assert condition_label("gain_exponent=-3", 0.005) == "gains x 2^-3"
    assert condition_label("babbling=150s", 0.005) == "babbling=150s" and condition_label("", 0.005) == "-"
    conds = ["delay=10", "delay=2", "delay=0", "delay=20", "gain_exponent=1", "gain_exponent=-6", "gain_exponent=0",
             "babbling=300s", "babbling=60s", "babbling=150s"]
    rows = [{S.EXPERIMENT: "x", S.TRIAL: t, S.LEARNER: 0, S.CONTROLLER: "closed", S.CONDITION: c,
             S.CONDITION_VALUE: float(c.split("=")[1].rstrip("s")), S.MAP: "main", S.REFINEMENT: 0, S.PLANT: "in_air",
             S.RMSE_HIP: 0.1,
             S.RMSE_KNEE: 0.1, S.ERROR: 0.1 + 0.01 * t, S.N_FRAMES: 10, S.FORWARD_TRAVEL: 0.0, S.CHASSIS_DROP: 0.0,
             S.DIVERGED: False, S.DIVERGENCE_REASON: ""} for c in conds for t in range(3)]
    summary = population_summary(pa.Table.from_pylist(rows, schema=S.METRICS_SCHEMA), 100, 0.9, group_rngs(1))
    assert summary[S.CONDITION].to_pylist() == ["babbling=60s", "babbling=150s", "babbling=300s", "delay=0", "delay=2",
                                                "delay=10", "delay=20", "gain_exponent=-6", "gain_exponent=0",
                                                "gain_exponent=1"]
    lines = format_summary(summary, "8. Feedback delay", 0.005)
    assert "| delay 10 steps (50 ms) |" in lines[5] and "| gains x 2^-6 |" in lines[7], lines


def _edit(t: pa.Table, column: str, rows, value) -> pa.Table:
    v = t[column].to_numpy(zero_copy_only=False).copy()
    v[rows] = value
    return t.set_column(t.schema.get_field_index(column), t.schema.field(column), pa.array(v, t.schema.field(column).type))


def test_frames_no_simulation_writes_are_refused(quick_cfg):
    """A missing, repeated or misplaced frame; a non-finite signal or an angle beyond the joint range
    (+ plant.joint_range_margin) in a run not marked diverged: refused, naming the row or run."""
    qd = np.zeros((20, 2), np.float32)
    good = _frames([(qd, qd + 0.1, ""), (qd, qd + 0.2, "")])
    metrics_from_frames(good, quick_cfg, "cyclical")  # the plain case passes
    cases = [
        (good.take(list(range(5)) + list(range(6, 40))), r"row 5: frame_index 6 where 5 was due"),   # frame 5 lost
        (good.slice(1), r"row 0: frame_index 1 where 0 was due"),
        (_edit(good, S.Q[0], [25], np.nan), r"trial=1.*non-finite signal at frame 5 of a run not marked diverged"),
        (_edit(good, S.CHASSIS[0], [3], np.inf), r"trial=0.*non-finite signal at frame 3"),
        (_edit(good, S.Q[0], [7], 1e28), r"trial=0.*hinge angles .* at frame 7 lie beyond the joint range"),
    ]
    for frames, match in cases:
        with pytest.raises(BadFrames, match=match):
            metrics_from_frames(frames, quick_cfg, "cyclical")
    # the same values in a run the simulation flagged diverged are its NaN fill: counted, not refused
    flagged = _edit(_edit(good, S.Q[0], [25], np.nan), S.DIVERGED, list(range(20, 40)), True)
    m = metrics_from_frames(flagged, quick_cfg, "cyclical").to_pandas()
    assert m.diverged.tolist() == [False, True] and np.isnan(m.error[1])


def test_a_raw_log_with_another_experiments_frames_is_refused(tmp_path):
    qd = np.zeros((20, 2), np.float32)
    path = write_table(_frames([(qd, qd, "")]), tmp_path / "shard_000.parquet", provenance("x", 0))
    metrics_from_files([path], None, "x")
    # the helper's case: the last frame of a run replaced by a copy of the first: one frame short,
    # and the copy reads as a second, one-frame run of the same keys
    twice = write_table(pa.concat_tables([_frames([(qd, qd, "")]).slice(0, 19), _frames([(qd, qd, "")]).slice(0, 1)]),
                        tmp_path / "shard_001.parquet", provenance("x", 0))
    with pytest.raises(CorruptArtifactError, match=r"shard_001.parquet: run .*'trial': 0.* is logged twice \(again "
                                                   r"in this file\)"):
        metrics_from_files([twice], None, "x")
    with pytest.raises(CorruptArtifactError, match=r"shard_000.parquet: run .* is logged twice \(again in .*shard_000"):
        metrics_from_files([path, path], None, "x")
    with pytest.raises(CorruptArtifactError, match=r"shard_000.parquet: frames of experiments \['x'\] in a raw log "
                                                   r"of experiment 'cyclical'"):
        metrics_from_files([path], None, "cyclical")


def test_a_metrics_file_that_is_not_one_is_refused(tmp_path):
    qd = np.zeros((20, 2), np.float32)
    m = metrics_from_frames(_frames([(qd, qd + 0.1, ""), (qd, qd + 0.2, "MuJoCo warning")]))
    good = write_table(m, tmp_path / "x.parquet", provenance("x", 0))
    assert read_metrics(good, "x").num_rows == 2
    err = m[S.ERROR].to_numpy(zero_copy_only=False).copy()
    err[0] = np.nan  # a NaN error in a run not marked diverged
    nan = write_table(m.set_column(m.schema.get_field_index(S.ERROR), S.ERROR, pa.array(err)), tmp_path / "nan.parquet",
                      provenance("x", 0))
    with pytest.raises(CorruptArtifactError, match=r"nan.parquet: 1 run\(s\) not marked diverged have a non-finite "
                                                   r"error, e.g. .*'trial': 0"):
        read_metrics(nan, "x")
    with pytest.raises(CorruptArtifactError, match=r"x.parquet: it holds runs of experiments \['x'\], not only of 'y'"):
        read_metrics(good, "y")
    other = write_table(pa.table({S.FRAME_INDEX: pa.array([0, 1], pa.int32())}), tmp_path / "babbling.parquet",
                        provenance("x", 0))
    with pytest.raises(CorruptArtifactError, match=r"babbling.parquet: it lacks the metrics columns \['experiment'"):
        read_metrics(other)
