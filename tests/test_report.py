"""The reproduction report (g2p.report): verdicts from synthetic metrics whose answer is known.

A synthetic study directory (metrics Parquet in METRICS_SCHEMA, the statistics stage's real
table, a posture raw log, the config snapshot) is built so that every claim of the paper holds
with the thresholds of the real composed config; each test then changes one metric and shows
the verdict move accordingly. Bad inputs (a configured experiment without its metrics file, an
unknown claim id) must fail with a message naming the problem.
"""

from __future__ import annotations

import contextlib
import copy
import math
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pytest
import yaml
from scipy import stats as sps

from g2p import paths
from g2p.analysis import bootstrap as bs
from g2p.analysis import stats as st
from g2p.analysis.tables import metrics_from_frames
from g2p.artifacts import schema as S
from g2p.artifacts.parquet import provenance, read_table, write_table
from g2p.config import ConfigError, config_hash, load
from g2p.experiments.spec import shards
from g2p.plant.standing import standing_chassis_height
from g2p.report import checks as ck
from g2p.report import robustness as rb
from g2p.report.build import evaluate_claims, value_cell, write_report, write_report_job
from g2p.report.claims import Context
from g2p.report.settings import load_settings

REPO = Path(__file__).resolve().parents[1]
# The experiments the claims read; the others are left out of the synthetic config.
USED = ("cyclical", "point_to_point", "cycle_period", "gantry", "posture", "switched_maps", "delay", "pi_sensitivity",
        "refine_same_task", "refine_new_task", "babbling_duration", "cyclical_exact_inertia")
TRIALS = {"cyclical": 6, "point_to_point": 6, "gantry": 6, "cycle_period": 12, "delay": 6, "pi_sensitivity": 6,
          "switched_maps": 6, "posture": 1, "refine_same_task": 5, "refine_new_task": 5, "babbling_duration": 5,
          "cyclical_exact_inertia": 6}
EXACT_INERTIA_EFFECT = {"open": 0.03, "closed": 0.01}   # rad the exact-inertia twin adds to each cyclical run
REFINEMENTS = 12
LEARNERS = 3                  # maps of every evaluation experiment (crossed with its tasks)
BABBLING = (60.0, 300.0)      # s, experiment 9's durations
POSTURE_FRAMES = 300
DELAYS = (0, 10, 20)          # steps: 0, 50, 100 ms at dt = 5 ms
GAINS = (-6, 0, 6)


@pytest.fixture(scope="module")
def base_cfg() -> dict:
    """The real quick config; only sizes and bootstrap counts change, never a threshold."""
    cfg = load(["preset=quick", "stats.n_boot=300", "report.bootstrap.n_boot=300"])
    cfg["experiment"] = {k: v for k, v in cfg["experiment"].items() if k in USED}
    for name, n in TRIALS.items():
        cfg["experiment"][name]["trials"] = n
        cfg["experiment"][name]["sample_trial"] = 0
    for name in ("switched_maps", "refine_same_task", "refine_new_task", "babbling_duration"):
        cfg["experiment"][name]["refinements"] = REFINEMENTS
    cfg["experiment"]["babbling_duration"]["babbling_durations"] = list(BABBLING)
    cfg["main_map"]["learners"] = LEARNERS
    cfg["experiment"]["delay"]["closed_sweep"]["values"] = list(DELAYS)
    cfg["experiment"]["pi_sensitivity"]["closed_sweep"]["values"] = list(GAINS)
    return cfg


def _row(exp: str, trial: int, ctrl: str, err: float, *, cond: str = "", cv: float = math.nan, map_: str = "main",
         ref: int = 0, plant: str = "in_air", travel: float = 0.0, drop: float = 0.0, diverged: bool = False,
         learner: int | None = None, period: float = math.nan) -> dict:
    e = math.nan if diverged else float(err)
    return {S.EXPERIMENT: exp, S.TRIAL: trial, S.LEARNER: trial if learner is None else learner, S.CONTROLLER: ctrl, S.CONDITION: cond, S.CONDITION_VALUE: cv,
            S.MAP: map_, S.REFINEMENT: ref, S.PLANT: plant, S.RMSE_HIP: e, S.RMSE_KNEE: e, S.ERROR: e,
            S.N_FRAMES: 1000, S.FORWARD_TRAVEL: math.nan if diverged else travel,
            S.CHASSIS_DROP: math.nan if diverged else drop, S.DIVERGED: diverged,
            S.TASK_PERIOD: period, S.HOLD_ERROR: math.nan, S.BELOW_STANDING: math.nan, S.COLLAPSED: False,
            S.DIVERGENCE_REASON: "non-finite state" if diverged else ""}


def paper_like(cfg: dict) -> dict[str, list[dict]]:
    """Metrics rows for which every claim holds by a wide margin (seeded noise).

    Evaluation experiments run every task under LEARNERS maps (each map a little better or
    worse); refinement experiments give each task its own learner (learner == trial).
    """
    rng = np.random.default_rng(11)
    noise = lambda: float(rng.normal(0.0, 0.004))  # noqa: E731
    maps = [(m, 0.01 * (m - 1)) for m in range(LEARNERS)]   # (learner, its offset)
    out: dict[str, list[dict]] = {}
    for name in ("cyclical", "point_to_point"):
        out[name] = [_row(name, t, c, (0.40 if c == "open" else 0.10) + dm + noise(), learner=m)
                     for m, dm in maps for t in range(TRIALS[name]) for c in ("open", "closed")]
    out["cyclical_exact_inertia"] = [{**r, S.EXPERIMENT: "cyclical_exact_inertia",
                                      S.ERROR: r[S.ERROR] + EXACT_INERTIA_EFFECT[r[S.CONTROLLER]]} for r in out["cyclical"]]
    out["gantry"] = [_row("gantry", t, c, (0.50 if c == "open" else 0.12) + dm + noise(), plant="gantry",
                          travel=(0.1 if c == "open" else 1.0) * (-1) ** t, learner=m)
                     for m, dm in maps for t in range(TRIALS["gantry"]) for c in ("open", "closed")]
    periods = np.linspace(0.5, 10.0, TRIALS["cycle_period"])
    out["cycle_period"] = []
    for m, dm in maps:
        for t, T in enumerate(periods):
            # OL smallest near 1.6 s (and poor below 1 s), not improving beyond it, about twice CL at long periods;
            # CL poor below 2 s only, then falling slowly.
            ol = 0.20 + 0.02 * abs(T - 1.6) + (0.1 if T < 1.0 else 0.0)
            cl = 0.40 if T < 2.0 else 0.13 - 0.003 * (T - 2.0)
            out["cycle_period"] += [_row("cycle_period", t, "open", ol + dm + noise(), learner=m, period=float(T)),
                                    _row("cycle_period", t, "closed", cl + dm + noise(), learner=m, period=float(T))]
    out["delay"] = []
    out["pi_sensitivity"] = []
    for m, dm in maps:
        for t in range(TRIALS["delay"]):
            out["delay"].append(_row("delay", t, "open", 0.40 + dm + noise(), learner=m))
            out["delay"] += [_row("delay", t, "closed", 0.10 + 0.01 * d + dm + noise(), cond=f"delay={d}", cv=float(d),
                                  learner=m) for d in DELAYS]
        for t in range(TRIALS["pi_sensitivity"]):
            out["pi_sensitivity"].append(_row("pi_sensitivity", t, "open", 0.40 + dm + noise(), learner=m))
            out["pi_sensitivity"] += [_row("pi_sensitivity", t, "closed", (0.15 if k < 0 else 0.10) + dm + noise(),
                                           cond=f"gain_exponent={k}", cv=float(k), learner=m) for k in GAINS]
    r = np.arange(1, REFINEMENTS + 1)
    curves = {("open", "ol_map"): 0.15 + 0.35 * np.exp(-(r - 1) / 4.0),   # slow: flat only near the end
              ("closed", "cl_map"): 0.03 + 0.06 * np.exp(-(r - 1) / 1.0),  # fast: flat after a few
              ("open", "cl_map"): 0.10 + 0.35 * np.exp(-(r - 1) / 4.0),   # the CL map helps the open loop
              ("closed", "ol_map"): 0.04 + 0.06 * np.exp(-(r - 1) / 1.0)}
    # The closed loop's spread across tasks is smaller with the CL map (the paper's "smaller [...] standard deviation").
    spread = {("closed", "ol_map"): 4.0}
    out["switched_maps"] = [_row("switched_maps", t, c, curves[(c, m)][j] + noise() / 4 * spread.get((c, m), 1.0),
                                 cond="babbling=60s",
                                 cv=60.0, map_=m, ref=int(ref))
                            for j, ref in enumerate(r) for t in range(TRIALS["switched_maps"]) for (c, m) in curves]
    three = [("open", "ol_map"), ("closed", "cl_map"), ("open", "cl_map")]
    for name in ("refine_same_task", "refine_new_task"):
        out[name] = [_row(name, t, c, curves[(c, m)][j] + noise() / 4, cond="babbling=60s", cv=60.0, map_=m,
                          ref=int(ref)) for j, ref in enumerate(r) for t in range(TRIALS[name]) for (c, m) in three]
    # Experiment 9: after 60 s the CL error is as small as after 300 s (own learners per duration).
    out["babbling_duration"] = [
        _row("babbling_duration", t, c, curves[(c, m)][j] + (0.002 if d == BABBLING[0] else 0.0) + noise() / 4,
             cond=f"babbling={d:g}s", cv=d, map_=m, ref=int(ref))
        for d in BABBLING for j, ref in enumerate(r) for t in range(TRIALS["babbling_duration"]) for (c, m) in three]
    out["posture"] = [_row("posture", 0, c, 0.2, plant="heavy", learner=m) for m, _ in maps for c in ("open", "closed")]
    return out


def posture_raw(cfg: dict, open_sink: float = 0.4, closed_sink: float = 0.0, closed_q_err: float = 0.02) -> pa.Table:
    """Raw frames of the posture trial: each loop's chassis ends `sink` m below the standing height,
    its angles off the desired posture by `q_err` rad (the open loop's by 0.5)."""
    dt = cfg["plant"]["timestep"]
    standing = standing_chassis_height(cfg["plant"], cfg["experiment"]["posture"]["plant"], (0.0, 0.0))
    rows: dict[str, list] = {f.name: [] for f in S.RAW_SCHEMA}
    n = POSTURE_FRAMES
    for learner, (ctrl, sink, q_err) in ((m, run) for m in range(LEARNERS) for run in
                                         (("open", open_sink, 0.5), ("closed", closed_sink, closed_q_err))):
        z = np.linspace(0.10, standing - sink, n)
        cols = {S.EXPERIMENT: "posture", S.TRIAL: 0, S.LEARNER: learner, S.CONTROLLER: ctrl, S.CONDITION: "",
                S.CONDITION_VALUE: math.nan, S.MAP: "main", S.REFINEMENT: 0, S.PLANT: "heavy", S.DIVERGED: False,
                S.DIVERGENCE_REASON: "", S.QD_CMD_OUTSIDE: False}
        for i in range(n):
            for k, v in cols.items():
                rows[k].append(v)
            rows[S.FRAME_INDEX].append(i)
            rows[S.TIMESTAMP].append((i + 1) * dt)
            for c in S.Q_DES:
                rows[c].append(0.0)
            for c in S.Q:
                rows[c].append(q_err)
            for c in S.ACT + S.QD_CMD:
                rows[c].append(0.0)
            rows[S.CHASSIS[0]].append(0.0)
            rows[S.CHASSIS[1]].append(float(z[i]))
    return pa.Table.from_pydict(rows, schema=S.RAW_SCHEMA)


def write_study(root: Path, cfg: dict, rows: dict[str, list[dict]], raw: pa.Table | None = None) -> Path:
    """The pipeline's layout under `root`: snapshot, metrics, statistics, posture raw log."""
    (root / "data").mkdir(parents=True, exist_ok=True)
    (root / "data" / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=True))
    for name, rs in rows.items():
        if name not in cfg["experiment"]:
            continue
        table = pa.Table.from_pylist(rs, schema=S.METRICS_SCHEMA)
        if name == "posture":  # the posture's metrics come from its raw frames, as compute_metrics makes them
            table = metrics_from_frames(raw if raw is not None else posture_raw(cfg), cfg, "posture")
        write_table(table, root / "data" / "metrics" / f"{name}.parquet",
                    provenance(config_hash(cfg["experiment"][name]), cfg["seed"], {"physics_steps": 1000 * len(rs)}))
    if "switched_maps" in rows and "switched_maps" in cfg["experiment"]:
        exp = cfg["experiment"]["switched_maps"]
        metrics = pa.Table.from_pylist(rows["switched_maps"], schema=S.METRICS_SCHEMA)
        table = st.pair_stats(metrics, st.load_settings(cfg), rows=exp["rows"], n_trials=exp["trials"],
                              refinements=exp["refinements"])
        write_table(table, root / "data" / "stats" / "switched_maps.parquet", provenance("x", cfg["seed"]))
    if "posture" in cfg["experiment"]:
        frames = raw if raw is not None else posture_raw(cfg)
        for i, shard in enumerate(shards(cfg, "posture")):  # the pipeline's shards: learners x trials
            mine = pc.is_in(frames[S.LEARNER], pa.array(list(shard.learners), pa.int32()))
            write_table(frames.filter(mine), root / paths.run_shard("posture", i),
                        provenance("x", cfg["seed"], {"physics_steps": 2 * len(shard.learners) * POSTURE_FRAMES}))
    return root


def verdicts(cfg: dict, root: Path) -> dict[str, str]:
    return {r.id: r.verdict for r in evaluate_claims(cfg, root)}


@pytest.fixture(scope="module")
def baseline(base_cfg, tmp_path_factory) -> tuple[Path, dict]:
    root = write_study(tmp_path_factory.mktemp("study"), base_cfg, paper_like(base_cfg))
    return root, verdicts(base_cfg, root)


def test_every_claim_holds_on_paper_like_data(baseline):
    _, v = baseline
    assert list(v) == [c.id for c in load_settings(load(["preset=quick"])).claims]
    assert v == {k: ck.HOLDS for k in v}, v


def test_the_cl_map_claims_cell_gives_each_controllers_advantage(base_cfg, baseline):
    # The cell's number per controller is that controller's advantage check (the sd check beside the
    # closed loop's once put its one-sided p there, labelled rad).
    res = {r.id: r for r in evaluate_claims(base_cfg, baseline[0])}["cl_map_better"]
    cells = res.outcome.value_text.split("; ")
    advantages = [c for c in res.outcome.checks if "error with the other map" in c.label]
    assert len(cells) == len(advantages) == 2 and any("sd of the error" in c.label for c in res.outcome.checks)
    for cell, check in zip(cells, advantages):
        who, rest = cell.split(": ", 1)
        assert check.label.startswith(who + ": ")
        lo, hi = check.ci
        assert rest.startswith(f"{check.estimate:+.3g} [{lo:+.3g}, {hi:+.3g}] rad, p = "), (cell, check)
        assert lo <= check.estimate <= hi


def _edit(rows: dict[str, list[dict]], name: str, where: Callable[[dict], bool], **changes) -> None:
    hit = 0
    for r in rows[name]:
        if where(r):
            r.update(changes)
            hit += 1
    assert hit, f"no row of {name} matched"


def _closed(cond: str = "") -> Callable[[dict], bool]:
    return lambda r: r[S.CONTROLLER] == "closed" and r[S.CONDITION] == cond


# (claim, edit to the paper-like rows, verdict after the edit)
FLIPS = {
    "closed_beats_open": (lambda rows, cfg: _edit(rows, "point_to_point", _closed(), **{S.ERROR: 0.6}), ck.PARTLY),
    "error_vs_period": (lambda rows, cfg: _edit(rows, "cycle_period", _closed(), **{S.ERROR: 0.45}), ck.PARTLY),
    "gantry_contact": (lambda rows, cfg: _edit(rows, "gantry", lambda r: r[S.CONTROLLER] == "open",
                                               **{S.ERROR: 0.13, S.FORWARD_TRAVEL: 1.0}), ck.PARTLY),
    "delay_robust": (lambda rows, cfg: _edit(rows, "delay", _closed("delay=20"), **{S.ERROR: 0.7}), ck.PARTLY),
    "pi_sensitivity": (lambda rows, cfg: _edit(rows, "pi_sensitivity", _closed("gain_exponent=-6"),
                                               **{S.ERROR: 0.39}), ck.PARTLY),
    # The CL-refined map made worse under both controllers: every check of the claim fails.
    "cl_map_better": (lambda rows, cfg: _worse_cl_map(rows), ck.NOT_HOLD),
    # The CL map still lowers the closed loop's mean error but spreads it wider: the sd check alone fails.
    "cl_map_better/wider spread": (lambda rows, cfg: _wider_cl_map(rows), ck.PARTLY),
    # The open loop improving steadily with longer periods (the paper: it does not).
    "error_vs_period/OL improves": (lambda rows, cfg: [r.update({S.ERROR: 0.36 - 0.015 * (r[S.TASK_PERIOD] - 3.0)})
                                                      for r in rows["cycle_period"] if r[S.CONTROLLER] == "open"
                                                      and r[S.TASK_PERIOD] >= 3.0], ck.PARTLY),
    # Experiment 6: every row ends worse than it started.
    "same_task_improves": (lambda rows, cfg: _edit(rows, "refine_same_task", lambda r: r[S.REFINEMENT] == REFINEMENTS,
                                                   **{S.ERROR: 0.9}), ck.NOT_HOLD),
    # Experiment 6: one row only (the closed loop) ends worse.
    "same_task_improves/one row": (lambda rows, cfg: _edit(
        rows, "refine_same_task", lambda r: r[S.REFINEMENT] == REFINEMENTS and r[S.CONTROLLER] == "closed",
        **{S.ERROR: 0.9}), ck.PARTLY),
    # Experiment 7: the error rises on new tasks (over-fitting): slope > 0 and a late rise.
    "new_task_generalizes": (lambda rows, cfg: _rising(rows["refine_new_task"]), ck.NOT_HOLD),
    # Experiment 9: after 60 s of babbling the closed loop is poor, and far worse than after 300 s.
    "short_babbling_suffices": (lambda rows, cfg: _edit(rows, "babbling_duration", lambda r: r[S.CONTROLLER] == "closed"
                                                        and r[S.CONDITION_VALUE] == BABBLING[0], **{S.ERROR: 0.3}),
                                ck.NOT_HOLD),
}


def _rising(rows: list[dict]) -> None:
    for r in rows:
        r[S.ERROR] = 0.1 + 0.01 * r[S.REFINEMENT] + 0.001 * r[S.TRIAL]


def _worse_cl_map(rows: dict[str, list[dict]]) -> None:
    for r in rows["switched_maps"]:
        if r[S.MAP] == "cl_map":  # worse on average and spread wider across tasks
            r[S.ERROR] += 0.2 + 0.02 * (r[S.TRIAL] % 3)


def _wider_cl_map(rows: dict[str, list[dict]]) -> None:
    for r in rows["switched_maps"]:
        if r[S.MAP] == "cl_map" and r[S.CONTROLLER] == "closed":  # still lower on average, spread wider
            r[S.ERROR] += 0.006 * (r[S.TRIAL] % 3) - 0.006


@pytest.mark.parametrize("case", sorted(FLIPS))
def test_changing_a_metric_flips_its_verdict(case, base_cfg, baseline, tmp_path):
    edit, expected = FLIPS[case]
    claim = case.split("/")[0]
    rows = paper_like(base_cfg)
    edit(rows, base_cfg)
    v = verdicts(base_cfg, write_study(tmp_path, base_cfg, rows))
    assert baseline[1][claim] == ck.HOLDS
    assert v[claim] == expected, v
    # Only the claims reading the edited experiment move.
    assert all(v[k] == ck.HOLDS for k in v if k != claim and k not in ("closed_beats_open", "learning_plateau")), v


def test_learning_plateau_flips_when_feedback_does_not_speed_learning(base_cfg, tmp_path):
    rows = paper_like(base_cfg)
    slow = {r[S.REFINEMENT]: r[S.ERROR] for r in rows["switched_maps"]
            if (r[S.CONTROLLER], r[S.MAP], r[S.TRIAL]) == ("open", "ol_map", 0)}
    for r in rows["switched_maps"]:
        if (r[S.CONTROLLER], r[S.MAP]) == ("closed", "cl_map"):
            r[S.ERROR] = 0.3 * slow[r[S.REFINEMENT]]  # the open loop's curve, scaled: as slow, just lower
    res = {r.id: r for r in evaluate_claims(base_cfg, write_study(tmp_path, base_cfg, rows))}
    lp = res["learning_plateau"]
    assert lp.verdict == ck.PARTLY
    by_label = {c.label.split(":")[0]: c.status for c in lp.checks}
    assert by_label["CL mean plateaus early"] == ck.FAIL
    assert by_label["feedback accelerates learning"] == ck.FAIL
    assert by_label["CL error falls"] == ck.PASS


def test_learning_plateau_checks_the_sd_curve_too(base_cfg, tmp_path):
    # The CL mean curve stays flat, but the learners spread apart until the last refinement:
    # the sd curve has not plateaued by plateau_by, so the claim holds only partly.
    rows = paper_like(base_cfg)
    for r in rows["switched_maps"]:
        if (r[S.CONTROLLER], r[S.MAP]) == ("closed", "cl_map"):
            sign = 1.0 if r[S.TRIAL] % 2 else -1.0
            r[S.ERROR] = 0.05 + sign * 0.002 * r[S.REFINEMENT]
    res = {r.id: r for r in evaluate_claims(base_cfg, write_study(tmp_path, base_cfg, rows))}
    lp = res["learning_plateau"]
    by_label = {c.label.split(":")[0]: c for c in lp.checks}
    # (the mean is flat only on the full sample: a resample mixing more rising than falling learners tilts it)
    assert by_label["CL mean plateaus early"].estimate == 1.0
    assert by_label["CL mean plateaus early"].status in (ck.PASS, ck.POINT)
    assert by_label["CL sd plateaus early"].status == ck.FAIL
    assert by_label["CL sd plateaus early"].estimate > load_settings(base_cfg).claims[4].params["plateau_by"]
    assert lp.verdict == ck.PARTLY
    assert any("sd curve" in n for n in lp.outcome.notes)


def test_learning_plateau_headline_is_na_when_the_run_ends_by_plateau_by(base_cfg, tmp_path):
    # A run whose refinements end at plateau_by cannot show a plateau: its checks say "no data",
    # and the headline must not print a refinement number beside them.
    by = load_settings(base_cfg).claims[4].params["plateau_by"]
    cfg = copy.deepcopy(base_cfg)
    cfg["experiment"]["switched_maps"]["refinements"] = int(by)
    rows = paper_like(cfg)
    rows["switched_maps"] = [r for r in rows["switched_maps"] if r[S.REFINEMENT] <= by]
    res = {r.id: r for r in evaluate_claims(cfg, write_study(tmp_path, cfg, rows))}
    lp = res["learning_plateau"]
    plateau_checks = [c for c in lp.checks if "plateaus early" in c.label or "accelerates" in c.label]
    assert len(plateau_checks) == 3 and all(c.status == ck.NA for c in plateau_checks)
    cell = value_cell(lp)
    assert cell.startswith("n/a") and f"refinement {by:g}" in cell, cell
    # The full-length run keeps its number in the headline.
    full = {r.id: r for r in evaluate_claims(base_cfg, write_study(tmp_path / "full", base_cfg, paper_like(base_cfg)))}
    assert not value_cell(full["learning_plateau"]).startswith("n/a")
    assert [c.status for c in full["learning_plateau"].checks if "accelerates" in c.label] != [ck.NA]


@pytest.mark.parametrize("experiment, claim, main", [
    ("refine_new_task", "new_task_generalizes", "slope"),
    # same task: the error at the last refinement is below the first, yet it climbs back over the
    # last half: "improving with the data coming from each experience" does not hold all the way
    ("refine_same_task", "same_task_improves", "first refinement"),
])
def test_refinement_claims_catch_a_late_rise(base_cfg, tmp_path, experiment, claim, main):
    # Falls steeply over the first half, then climbs back by 0.05 rad: overall slope < 0 and the
    # last refinement below the first, but the last half rises by more than late_rise_max.
    rows = paper_like(base_cfg)
    for r in rows[experiment]:
        k = r[S.REFINEMENT]
        r[S.ERROR] = (0.5 - 0.06 * k if k <= REFINEMENTS // 2 else 0.14 + 0.01 * (k - REFINEMENTS // 2)) + 0.001 * r[S.TRIAL]
    res = {r.id: r for r in evaluate_claims(base_cfg, write_study(tmp_path, base_cfg, rows))}[claim]
    falls = [c for c in res.checks if main in c.label]
    rises = [c for c in res.checks if "rise" in c.label]
    assert len(falls) == len(rises) == 3
    assert all(c.status == ck.PASS for c in falls) and all(c.status == ck.FAIL for c in rises)
    span = REFINEMENTS - (REFINEMENTS // 2 + 1)
    assert rises[0].estimate == pytest.approx(0.01 * span, rel=1e-9)  # an exact line: slope 0.01 × its span
    assert res.verdict == ck.PARTLY
    if claim == "same_task_improves":
        assert res.outcome.value == min(c.estimate for c in falls)  # the headline stays the smallest drop
    # report.claims.<claim>.late_window sets which refinements are late: over all of them the
    # error falls, so no rise; over the last fifth it is the same 0.01 rad per refinement line.
    for window, status in ((1.0, ck.PASS), (0.2, ck.FAIL)):
        cfg = copy.deepcopy(base_cfg)
        cfg["report"]["claims"][claim]["late_window"] = window
        got = {r.id: r for r in evaluate_claims(cfg, write_study(tmp_path / f"window{window}", cfg, rows))}[claim]
        late = [c for c in got.checks if "rise" in c.label]
        assert all(c.status == status for c in late), (window, [c.estimate for c in late])
        words = "all of the refinements" if window == 1 else f"the last {window * 100:g} % of the refinements"
        assert late[0].label.endswith(f"fitted rise of error over {words}"), late[0].label
        if window == 0.2:
            assert late[0].estimate == pytest.approx(0.01 * (math.ceil(0.2 * REFINEMENTS) - 1), rel=1e-9)


def test_period_trends_are_the_fitted_slope_times_the_span(base_cfg, tmp_path):
    rows = paper_like(base_cfg)
    FLIPS["error_vs_period/OL improves"][0](rows, base_cfg)  # OL falls 0.015 rad per s beyond 3 s
    res = {r.id: r for r in evaluate_claims(base_cfg, write_study(tmp_path, base_cfg, rows))}["error_vs_period"]
    checks = {c.label.split(":")[0]: c for c in res.checks}
    long = [T for T in np.linspace(0.5, 10.0, TRIALS["cycle_period"]) if T >= 2.0]
    # One least-squares line through every (map, task) run at T >= 2 s, times the periods' span.
    ol_long = [(r[S.TASK_PERIOD], r[S.ERROR]) for r in rows["cycle_period"]
               if r[S.CONTROLLER] == "open" and r[S.TASK_PERIOD] >= 2.0]
    slope = np.polyfit(*np.asarray(ol_long).T, 1)[0]
    ol = checks["OL does not improve with longer periods, T ≥ 2 s"]
    assert ol.estimate == pytest.approx(slope * (long[-1] - long[0]), rel=1e-9) and ol.status == ck.FAIL
    cl = checks["CL keeps falling slowly, T ≥ 2 s"]  # paper-like CL: 0.13 - 0.003 (T - 2) + noise
    assert cl.estimate == pytest.approx(-0.003 * (long[-1] - long[0]), abs=0.01) and cl.status == ck.PASS
    assert [c.status for c in res.checks].count(ck.FAIL) == 1


def test_babbling_claim_needs_its_durations(base_cfg, tmp_path):
    cfg = copy.deepcopy(base_cfg)
    rows = paper_like(cfg)
    rows["babbling_duration"] = [r for r in rows["babbling_duration"] if r[S.CONDITION_VALUE] == BABBLING[0]]
    res = {r.id: r for r in evaluate_claims(cfg, write_study(tmp_path, cfg, rows))}["short_babbling_suffices"]
    assert [c.status for c in res.checks] == [ck.PASS, ck.NA]
    assert "needs 300 s" in res.checks[1].note
    assert res.verdict == ck.PARTLY


def test_new_claim_settings_are_validated(base_cfg):
    for cid, key, value, match in (
            ("new_task_generalizes", "late_rise_max", -0.1, r"late_rise_max: -0.1; allowed: a finite number >= 0"),
            ("same_task_improves", "late_rise_max", float("nan"), r"late_rise_max: nan; allowed: a finite number >= 0"),
            ("same_task_improves", "late_window", 0, r"late_window: 0; allowed: a number in \(0, 1\]"),
            ("new_task_generalizes", "late_window", 1.5, r"late_window: 1.5; allowed: a number in \(0, 1\]"),
            ("new_task_generalizes", "late_window", True, r"late_window: True; allowed: a number in \(0, 1\]"),
            ("same_task_improves", "rows", [["sideways", "ol_map"]], r"rows\[0\]: .*controller open or closed"),
            ("short_babbling_suffices", "long_babbling", 30.0, r"long_babbling: 30.0; allowed: a duration .* longer"),
            ("short_babbling_suffices", "max_error", "small", r"max_error: 'small'; allowed: a finite number"),
            ("cl_map_better", "paper_text_p", {"nope": 0.1}, r"paper_text_p: .*allowed: a mapping of stats.pairs ids"),
            ("cl_map_better", "paper_text_p", {"open_loop_ol_map_vs_cl_map": 2.0}, r"allowed: a p-value in \[0, 1\]"),
            ("cl_map_better", "sd_controllers", ["closed", "sideways"], r"allowed: a list of distinct controllers"),
            ("cl_map_better", "test", "nope", r"test: 'nope' is not a test the statistics stage runs; allowed: one of"),
            ("closed_beats_open", "experiments", [], r"allowed: a non-empty list of distinct experiment names"),
            ("closed_beats_open", "margin", "0", r"margin: '0'; allowed: a finite number >= 0"),
            ("error_vs_period", "plateau_band", [0.25, 0.05], r"allowed: a \[low, high\] pair with low <= high"),
            ("error_vs_period", "ratio_band", [1.5], r"allowed: a \[low, high\] pair of finite numbers"),
            ("error_vs_period", "ol_min_band", [1.0, float("inf")], r"ol_min_band\[1\]: inf; allowed: a finite"),
            ("error_vs_period", "smooth_trials", 0, r"smooth_trials: 0; allowed: an integer >= 1"),
            ("error_vs_period", "beyond_period", 0, r"beyond_period: 0; allowed: a period > 0"),
            ("error_vs_period", "ol_flat_tolerance", -0.01, r"ol_flat_tolerance: -0.01; allowed: a finite number >= 0"),
            ("gantry_contact", "fail_ratio", "twice", r"fail_ratio: 'twice'; allowed: a finite number"),
            ("posture_collapse", "hold_error", True, r"hold_error: True; allowed: a finite number"),
            ("learning_plateau", "closed_row", ["closed"], r"closed_row: \['closed'\]; allowed: a \[controller, map\]"),
            ("learning_plateau", "plateau_by", float("nan"), r"plateau_by: nan; allowed"),
            ("delay_robust", "max_delay", -0.1, r"max_delay: -0.1; allowed: a finite number >= 0"),
            ("pi_sensitivity", "exponent_range", [6, -6], r"allowed: a \[low, high\] pair with low <= high"),
            ("pi_sensitivity", "experiment", "", r"experiment: ''; allowed: an experiment name"),
            # an experiment of the wrong kind would be read as the claim's (gain exponents as delays)
            ("delay_robust", "experiment", "pi_sensitivity", r"'pi_sensitivity' has closed_sweep param 'gain_exponent', "
                                                             r"not 'delay'; allowed: an experiment this claim can read \(\['delay'\]\)"),
            ("error_vs_period", "experiment", "cyclical", r"'cyclical' has trial_sweep param None, not 'period'"),
            ("gantry_contact", "experiment", "posture", r"'posture' runs on plant 'heavy', not 'gantry'"),
            ("posture_collapse", "experiment", "cyclical", r"'cyclical' sets no \['collapse_drop', 'hold_window'\]"),
            ("learning_plateau", "experiment", "cyclical", r"'cyclical' is an evaluation experiment, not a refinement one"),
            ("new_task_generalizes", "experiment", "refine_same_task", r"has new_task_each_refinement False, not True"),
            ("learning_plateau", "open_row", ["open", "foo"], r"\['open', 'foo'\] is not a row of experiment 'switched_maps'"),
            ("same_task_improves", "rows", [["open", "ol_map"], ["closed", "ol_map"]], r"rows\[1\]: \['closed', 'ol_map'\] is "
                                                                                 r"not a row of experiment")):
        cfg = copy.deepcopy(base_cfg)
        cfg["report"]["claims"][cid][key] = value
        with pytest.raises(ConfigError, match=rf"report\.claims\.{cid}\.{key}.*"):
            load_settings(cfg)
        with pytest.raises(ConfigError, match=match):
            load_settings(cfg)


def test_posture_flips_when_the_open_loop_stands(base_cfg, tmp_path):
    root = write_study(tmp_path, base_cfg, paper_like(base_cfg), raw=posture_raw(base_cfg, open_sink=0.0))
    res = {r.id: r for r in evaluate_claims(base_cfg, root)}
    assert res["posture_collapse"].verdict == ck.PARTLY
    assert res["posture_collapse"].checks[0].status == ck.FAIL   # OL collapses: no
    assert res["posture_collapse"].checks[1].status == ck.PASS   # CL holds: yes
    assert f"0 of {LEARNERS} runs end beyond it" in res["posture_collapse"].checks[0].note  # no leg collapses
    assert f"0 of {LEARNERS} runs end beyond it" in res["posture_collapse"].checks[1].note
    root2 = write_study(tmp_path / "b", base_cfg, paper_like(base_cfg),
                        raw=posture_raw(base_cfg, open_sink=0.0, closed_sink=0.5, closed_q_err=0.5))
    assert verdicts(base_cfg, root2)["posture_collapse"] == ck.NOT_HOLD


def test_closed_beats_open_does_not_hold_when_open_wins_everywhere(base_cfg, tmp_path):
    rows = paper_like(base_cfg)
    for name in ("cyclical", "point_to_point", "cycle_period", "gantry"):
        _edit(rows, name, _closed(), **{S.ERROR: 0.9})
    assert verdicts(base_cfg, write_study(tmp_path, base_cfg, rows))["closed_beats_open"] == ck.NOT_HOLD


def test_diverged_runs_are_counted_not_averaged(base_cfg, tmp_path):
    rows = paper_like(base_cfg)
    _edit(rows, "cyclical", lambda r: r[S.CONTROLLER] == "closed" and r[S.TRIAL] == 2 and r[S.LEARNER] == 1,
          **{S.ERROR: math.nan, S.RMSE_HIP: math.nan, S.RMSE_KNEE: math.nan, S.DIVERGED: True,
             S.DIVERGENCE_REASON: "mjWARN_BADQACC"})
    res = {r.id: r for r in evaluate_claims(base_cfg, write_study(tmp_path, base_cfg, rows))}
    c = res["closed_beats_open"]
    cyc = next(ch for ch in c.checks if ch.label.startswith("cyclical"))
    assert cyc.diverged == 1 and cyc.status == ck.POINT and f"{LEARNERS} maps × 6 tasks, crossed" in cyc.note
    # The mean is over the 17 cells that finished under both loops; NaN never enters it.
    kept = {(r[S.LEARNER], r[S.TRIAL]): r[S.ERROR] for r in rows["cyclical"] if r[S.CONTROLLER] == "open"}
    cl = {(r[S.LEARNER], r[S.TRIAL]): r[S.ERROR] for r in rows["cyclical"] if r[S.CONTROLLER] == "closed"}
    want = np.mean([kept[k] - cl[k] for k in kept if math.isfinite(cl[k])])
    assert cyc.estimate == pytest.approx(want, rel=1e-12)
    # "in all cases": the note counts the single runs the mean speaks for
    wins = sum(cl[k] < kept[k] for k in kept if math.isfinite(cl[k]))
    assert f"CL below OL in {wins} of {len(kept) - 1} (map, task) runs" in cyc.note, cyc.note
    assert c.verdict == ck.PARTLY
    assert "1 diverged run counted, not averaged" in cyc.text()


def test_absent_experiment_is_not_evaluated_and_missing_file_errors(base_cfg, tmp_path):
    cfg = copy.deepcopy(base_cfg)
    del cfg["experiment"]["delay"]
    res = {r.id: r for r in evaluate_claims(cfg, write_study(tmp_path / "a", cfg, paper_like(cfg)))}
    assert res["delay_robust"].verdict == ck.NOT_EVALUATED
    assert "'delay' is not in the config" in res["delay_robust"].reason
    root = write_study(tmp_path / "b", base_cfg, paper_like(base_cfg))
    (root / "data" / "metrics" / "gantry.parquet").unlink()
    with pytest.raises(FileNotFoundError, match=r"metrics file of experiment 'gantry'.*gantry\.parquet"):
        evaluate_claims(base_cfg, root)


def test_unknown_claim_id_and_bad_settings_error_clearly(base_cfg):
    cfg = copy.deepcopy(base_cfg)
    cfg["report"]["claims"]["made_up_claim"] = {"title": "x", "paper": "y", "figures": []}
    cfg["report"]["order"].append("made_up_claim")
    with pytest.raises(ConfigError, match=r"report\.claims\.made_up_claim: claim id 'made_up_claim' is unknown; "
                                          r"allowed: \[.*'closed_beats_open'"):
        load_settings(cfg)
    cfg = copy.deepcopy(base_cfg)
    del cfg["report"]["claims"]["delay_robust"]["max_delay"]
    with pytest.raises(ConfigError, match=r"report\.claims\.delay_robust\.max_delay"):
        load_settings(cfg)
    cfg = copy.deepcopy(base_cfg)
    cfg["report"]["robustness"]["seeds"] = [1, 1]
    with pytest.raises(ConfigError, match="repeats a seed"):
        load_settings(cfg)
    cfg = copy.deepcopy(base_cfg)
    cfg["report"]["order"] = cfg["report"]["order"][:-1]
    with pytest.raises(ConfigError, match="report.order"):
        load_settings(cfg)
    # The same through a command-line override: composing the config already refuses it.
    with pytest.raises(ConfigError, match="claim id 'nope' is unknown"):
        load(["preset=quick", "+report.claims.nope={title:x,paper:y,figures:[]}"])


def _claim_rows(md: str) -> list[list[str]]:
    block = md.split("## Claims", 1)[1].split("## Side by side", 1)[0]
    rows = [ln for ln in block.splitlines() if ln.startswith("| ") and not ln.startswith(("| #", "| ---"))]
    return [[c.strip() for c in re.split(r"(?<!\\)\|", ln)[1:-1]] for ln in rows]


def test_markdown_has_every_row_filled(base_cfg, baseline, tmp_path):
    root, _ = baseline
    (root / "reports" / "figures").mkdir(parents=True, exist_ok=True)
    (root / "reports" / "figures" / "pi_sensitivity.png").write_bytes(b"\x89PNG")
    (root / "benchmarks" / "evaluate").mkdir(parents=True, exist_ok=True)
    (root / "benchmarks" / "evaluate" / "cyclical_shard_000.tsv").write_text("s\th:m:s\tmax_rss\n12.5\t0:00:12\t100\n")
    (root / "logs" / "statistics").mkdir(parents=True, exist_ok=True)
    (root / "logs" / "statistics" / "statistics.log").write_text("[statistics] start\n[statistics] done in 0.75 s\n")
    path = write_report(base_cfg, root, "reports/report.md")
    md = path.read_text()
    rows = _claim_rows(md)
    settings = load_settings(base_cfg)
    assert [r[1].split("(`")[1].rstrip("`)") for r in rows] == [c.id for c in settings.claims]
    for r in rows:
        assert len(r) == 8 and all(cell for cell in r), r
        assert "nan" not in " ".join(r).lower().split()
        verdict, _, tally = r[5].partition(" (")
        assert verdict.strip("*") in ck.VERDICTS
        assert re.fullmatch(r"(\d+ [✓≈✗–](, )?)+\)", tally), r[5]  # the checks it rests on, by status
    pi = next(r for r in rows if "`pi_sensitivity`" in r[1])
    assert "[pi_sensitivity](figures/pi_sensitivity.png)" in pi[7]
    delay = next(r for r in rows if "`delay_robust`" in r[1])
    assert "(not made in this run)" in delay[7]
    # The value cell shows this run's number: the smallest OL - CL over the delays, recomputed here.
    errs = {}
    for r in paper_like(base_cfg)["delay"]:
        errs.setdefault(r[S.CONDITION], []).append(r[S.ERROR])
    want = min(np.mean(errs[""]) - np.mean(errs[f"delay={d}"]) for d in DELAYS)
    assert f"{want:.3g}" in delay[4]
    # Provenance: the snapshot's hash, the benchmark and the job log, physics steps from metadata.
    assert config_hash(yaml.safe_load((root / "data" / "config.yaml").read_text())) in md
    assert re.search(r"\| evaluate \| 1 \| 12\.5 \| 12\.5 \| benchmarks/\*\.tsv \| [0-9,]+ \|", md)
    assert re.search(r"\| statistics \| 1 \| 0\.8 \| 0\.8 \| job log \| — \(does not simulate\) \|", md)
    steps = sum(1000 * len(v) for k, v in paper_like(base_cfg).items() if base_cfg["experiment"][k]["kind"] == "evaluation")
    assert f"| evaluate | 1 | 12.5 | 12.5 | benchmarks/*.tsv | {steps:,} |" in md
    # The published simulation means placed among this run's per-map means (cyclical: 3 maps).
    sim = base_cfg["reference"]["simulation"]["mean"]
    for ctrl in ("open", "closed"):
        means = [np.mean([r[S.ERROR] for r in paper_like(base_cfg)["cyclical"]
                          if r[S.CONTROLLER] == ctrl and r[S.LEARNER] == m]) for m in range(LEARNERS)]
        pub = sim[ctrl]["cyclical"]
        pct = 100 * (np.sum(np.asarray(means) < pub) + 0.5 * np.sum(np.asarray(means) == pub)) / LEARNERS
        lo, hi = np.quantile(means, [0.025, 0.975])
        where = "inside" if lo <= pub <= hi else "outside"
        assert f"{pub:g}: percentile {pct:.0f} of {LEARNERS} per-map means, {where} their central 95 %" in md
    # Both link-inertia populations side by side, and the effect of the choice (exactly the offsets here).
    line = next(ln for ln in md.splitlines() if ln.startswith("| cyclical_exact_inertia (exact) |"))
    assert "+0.03 [+0.03, +0.03] rad" in line and "+0.01 [+0.01, +0.01] rad" in line
    assert any(ln.startswith("| cyclical (published) |") for ln in md.splitlines())
    # One group, one interval: cyclical's OL and CL cells are the same in the side-by-side table, in
    # the link-inertia table and in summary.md (which writes them to 4 decimals).
    side = next(ln for ln in md.splitlines() if ln.startswith("| cyclical |")).split(" | ")[1:3]
    inertia = next(ln for ln in md.splitlines() if ln.startswith("| cyclical (published) |")).split(" | ")[1:3]
    assert side == inertia and all("[" in c for c in side)
    from g2p.analysis.tables import write_summary

    metrics_dir = root / "data" / "metrics"
    summary = write_summary(base_cfg, [metrics_dir / "switched_maps.parquet", metrics_dir / "cyclical.parquet"],
                            tmp_path / "summary.md").read_text()
    # In the paper's order whatever order the files came in; a refinement study's learners have a task each.
    titles = [ln.split(" | ")[0].lstrip("| ") for ln in summary.splitlines() if re.match(r"\| \d+\. ", ln)]
    assert titles[0].startswith(f"{base_cfg['experiment']['cyclical']['number']}. ")
    assert titles[-1].startswith(f"{base_cfg['experiment']['switched_maps']['number']}. ")
    sw = next(ln for ln in summary.splitlines() if "| closed | " in ln and "| cl_map |" in ln)
    assert "learners, a task each (one-level)" in sw, sw
    for ctrl, cell in zip(("open", "closed"), side):
        row = next(ln for ln in summary.splitlines() if f"| {ctrl} | - | main | 0 |" in ln)
        mean, lo, hi = (float(x) for x in re.findall(r"[-0-9.]+", row.split(" | ")[5])[:3])
        want = [float(x) for x in re.findall(r"[-0-9.e]+", cell)[:3]]
        np.testing.assert_allclose(want, [mean, lo, hi], atol=6e-4)
    # The p-values: the paper's text attribution beside the authors' stored results, said to be swapped.
    assert "swapped" in md
    closed = next(ln for ln in md.splitlines() if ln.startswith("| closed loop + CL map vs closed loop + OL map |"))
    assert "| 1.0234e-07 | 3.0927e-04 |" in closed
    # Side by side: the physical system's degrees converted to rad.
    deg = base_cfg["reference"]["physical"]["mean_sd"]["open"]["cyclical"][0]
    assert f"{deg * math.pi / 180:.3g} ± " in md


def test_report_job_reads_the_snapshot_and_refuses_a_stale_one(base_cfg, baseline, tmp_path):
    root, _ = baseline
    params = {k: base_cfg[k] for k in ("report", "reference", "stats", "experiment", "plant", "task", "seed")}
    out = write_report_job(params, root, root / "reports" / "job.md")
    assert out.is_file()
    stale = copy.deepcopy(params)
    stale["report"]["claims"]["delay_robust"]["max_delay"] = 0.05
    with pytest.raises(ValueError, match=r"data/config.yaml disagrees .*\['report'\]"):
        write_report_job(stale, root, root / "reports" / "job.md")


def test_check_statuses_and_verdict_rule():
    assert ck.Check("x", 0.3, ">", 0.0, (0.1, 0.5)).status == ck.PASS
    assert ck.Check("x", 0.3, ">", 0.0, (-0.1, 0.5)).status == ck.POINT
    assert ck.Check("x", 0.3, ">", 0.0, None).status == ck.POINT            # too few tasks for an interval
    assert ck.Check("x", 0.3, ">", 0.0, None, ci_expected=False).status == ck.PASS
    assert ck.Check("x", -0.3, ">", 0.0, (-0.5, 0.1)).status == ck.FAIL
    assert ck.Check("x", 0.3, ">", 0.0, (0.1, 0.5), diverged=1).status == ck.POINT
    assert ck.Check("x", 0.15, "in", (0.1, 0.2), (0.12, 0.19)).status == ck.PASS
    assert ck.Check("x", math.nan, "<", 1.0).status == ck.NA
    p, f, n = ck.Check("a", 1, ">", 0, (1, 2)), ck.Check("b", -1, ">", 0, (-2, -1)), ck.Check("c", math.nan, ">", 0)
    assert ck.verdict([p, p]) == ck.HOLDS
    assert ck.verdict([f, f]) == ck.NOT_HOLD
    assert ck.verdict([p, f]) == ck.PARTLY
    assert ck.verdict([p, n]) == ck.PARTLY
    assert ck.verdict([n]) == ck.NOT_EVALUATED
    with pytest.raises(ValueError, match="op '=~' is unknown"):
        ck.Check("x", 1.0, "=~", 0.0)


def test_claim_intervals_are_seeded_and_cover_the_mean():
    from g2p.report.claims import claim_rng

    x = np.random.default_rng(3).normal(1.0, 0.2, size=40)
    units = (np.zeros(40, int), np.arange(40))

    def ci(cid: str):
        ctx = Context(None, ck.Bootstrap(2000, 0.95), claim_rng(2019, cid))
        return ctx.estimate(bs.nanmean, *units, [x])

    a, b, other = ci("gantry_contact"), ci("gantry_contact"), ci("delay_robust")
    assert a == b and a.ci != other.ci and a.design == "one-level"
    assert a.ci[0] < x.mean() < a.ci[1]
    half = sps.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size)
    assert abs((a.ci[1] - a.ci[0]) / 2 - half) < 0.3 * half  # close to the t interval at n = 40


def test_robustness_aggregates_seeds(base_cfg, tmp_path):
    tables, paths = [], []
    for seed, flip in ((101, False), (102, True), (103, False)):
        cfg = copy.deepcopy(base_cfg)
        cfg["seed"] = seed
        rows = paper_like(cfg)
        if flip:
            _edit(rows, "delay", _closed("delay=20"), **{S.ERROR: 0.7})
        root = write_study(tmp_path / str(seed), cfg, rows)
        path = rb.write_seed_claims(root, seed, root / "claims.parquet", overrides=["preset=quick"])
        paths.append(path)
        tables.append(read_table(path))
        assert tables[-1].schema.remove_metadata().equals(S.CLAIMS_SCHEMA)
    agg = {a["claim_id"]: a for a in rb.aggregate(tables, 0.95)}
    assert agg["delay_robust"]["verdicts"] == [ck.HOLDS, ck.PARTLY, ck.HOLDS]
    assert agg["delay_robust"]["verdict"] == ck.PARTLY
    assert agg["closed_beats_open"]["verdict"] == ck.HOLDS
    v = np.asarray([t.filter(pa.compute.equal(t[S.CLAIM_ID], "gantry_contact"))[S.VALUE][0].as_py() for t in tables])
    g = agg["gantry_contact"]
    half = sps.t.ppf(0.975, 2) * v.std(ddof=1) / math.sqrt(3)
    assert g["mean"] == pytest.approx(v.mean()) and g["ci"] == pytest.approx((v.mean() - half, v.mean() + half))
    assert (g["min"], g["max"]) == (pytest.approx(v.min()), pytest.approx(v.max()))
    md = rb.render_robustness(rb.aggregate(tables, 0.95), 0.95, ["preset=quick"])
    lines = [ln for ln in md.splitlines() if ln.startswith("| ") and not ln.startswith(("| #", "| ---"))]
    assert len(lines) == len(load_settings(base_cfg).claims)
    assert "101: holds, 102: partly, 103: holds" in md
    with pytest.raises(ValueError, match="missing from the claims tables of seeds"):
        rb.aggregate([tables[0], tables[1].slice(0, 2)], 0.95)
    with pytest.raises(RuntimeError, match="has seed 101, expected 7"):
        rb.write_seed_claims(tmp_path / "101", 7, tmp_path / "x.parquet")
    out = rb.write_robustness(base_cfg, paths, tmp_path / "robustness.md", overrides=["preset=quick"])
    text = out.read_text()
    assert "## Provenance per seed" in text
    for seed, path in zip((101, 102, 103), paths):
        snap = yaml.safe_load((path.parent / "data" / "config.yaml").read_text())
        assert f"| {seed} | `{path}` | `{config_hash(snap)}` |" in text


def test_seed_modules_replace_the_seed_and_reuse_the_study_for_its_own_seed():
    ov = rb.seed_overrides(["preset=quick", "seed=7", "experiment.cyclical.trials=5"], 2020)
    assert ov == ["preset=quick", "experiment.cyclical.trials=5", "seed=2020"]
    conf = rb.module_config({"overrides": ["preset=quick", "seed=7"], "conf_dir": "/x"}, 2021)
    assert conf == {"overrides": ["preset=quick", "seed=2021"], "conf_dir": "/x", rb.MEMBER_KEY: True}
    cfg = load(["preset=quick"])
    assert rb.seed_root(cfg, cfg["seed"]) == "." and rb.seed_root(cfg, 2020) == "data/robustness/seed_2020"
    assert rb.module_seeds(cfg, [cfg["seed"], 2020, 2021]) == [2020, 2021]
    targets = rb.seed_targets(cfg)
    assert "data/stats/switched_maps.parquet" in targets and "data/config.yaml" in targets
    assert {f"data/metrics/{e}.parquet" for e in cfg["experiment"]} <= set(targets)


def _dry_run(workdir: Path, target: str) -> str:
    cmd = [sys.executable, "-m", "snakemake", "-s", str(REPO / "Snakefile"), "--directory", str(workdir), "-n",
           "--cores", "1", target, "--config", 'overrides=["preset=quick"]']
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-3000:]
    return res.stdout + res.stderr


def test_robustness_target_is_apart_from_all(tmp_path):
    """Each other seed's study is jobs of the same DAG (rules robustness_seed_<s>_*, no Snakemake
    inside a job); the configured seed's claims read the study itself."""
    out = _dry_run(tmp_path, "robustness")
    cfg = load(["preset=quick"])
    seeds = cfg["report"]["robustness"]["seeds"]
    others = [s for s in seeds if s != cfg["seed"]]
    assert len(others) == len(seeds) - 1, "the default config's seed is one of the robustness seeds"
    assert re.search(rf"seed_claims\s+{len(seeds)}\b", out), out[-2000:]
    assert re.search(r"summarize_robustness\s+1\b", out)
    n_eval = int(re.search(r"\n\s*evaluate\s+(\d+)\b", out).group(1))
    for s in others:
        assert re.search(rf"robustness_seed_{s}_evaluate\s+{n_eval}\b", out)
        assert re.search(rf"robustness_seed_{s}_statistics\s+1\b", out)
        assert f"data/robustness/seed_{s}/data/metrics/cyclical.parquet" in out
    assert f"robustness_seed_{cfg['seed']}_" not in out
    everything = _dry_run(tmp_path, "all")
    assert re.search(r"write_report\s+1\b", everything)
    assert "robustness_seed_" not in everything and "summarize_robustness" not in everything


def test_report_settings_need_only_the_sections_the_robustness_rules_pass(base_cfg):
    """summarize_robustness and seed_claims get the report and stats sections (rule params): enough."""
    settings = load_settings({k: copy.deepcopy(base_cfg[k]) for k in ("report", "stats")})
    assert list(settings.seeds) == list(base_cfg["report"]["robustness"]["seeds"])


def test_physics_floor_is_priced_at_the_calibration_and_at_the_runs_own_rollouts(tmp_path):
    # 1,000,000 steps at the calibration's 10 us, and at the study jobs' own rollouts: two job logs,
    # 1.5 s for 60,000 steps and 1.0 s for 40,000, i.e. 25 us per step summed over both.
    import os

    from g2p.pipeline import log_rollout
    from g2p.report.provenance import physics_floor

    (tmp_path / paths.CALIBRATION).parent.mkdir(parents=True, exist_ok=True)
    (tmp_path / paths.CALIBRATION).write_text('{"us_per_step": 10.0, "steps": 2000}')
    (tmp_path / paths.CONFIG_SNAPSHOT).write_text("seed: 1\n")
    for rule, (sec, n) in {"evaluate": (1.5, 60_000), "refine": (1.0, 40_000)}.items():
        log = tmp_path / "logs" / rule / "x_shard_000.log"
        log.parent.mkdir(parents=True, exist_ok=True)
        with open(log, "w") as fh, contextlib.redirect_stdout(fh):
            print(f"[{rule}] start", flush=True)
            log_rollout(sec, n)
            print(f"[{rule}] done in 3.00 s", flush=True)
    cores = len(os.sched_getaffinity(0))
    text = " ".join(physics_floor(tmp_path, 1_000_000))
    assert "1,000,000 steps × 10.00 µs per step" in text and f"**{10 / cores:.0f} s**" in text
    assert f"÷ {cores} cores (the CPUs this machine lets the run use" in text
    assert "100,000 open-loop steps in 2.5 s: 25.00 µs per step, 2.50 × the calibration's" in text
    assert f"the floor is **{25 / cores:.0f} s**" in text
    # without the jobs' own measurement (older logs), only the calibration's price
    for log in (tmp_path / "logs").rglob("*.log"):
        log.write_text("[evaluate] done in 3.00 s\n")
    text = " ".join(physics_floor(tmp_path, 1_000_000))
    assert "10.00 µs per step" in text and "open-loop steps" not in text
    (tmp_path / paths.CALIBRATION).unlink()
    assert "not computed" in physics_floor(tmp_path, 1_000_000)[0]


def test_a_run_smaller_than_the_default_says_so_at_the_top(base_cfg, baseline, tmp_path):
    from g2p import config
    from g2p.report.build import size_differences

    default = config.load()
    assert size_differences(default, default) == []
    quick = config.load(overrides=["preset=quick"])
    diff = size_differences(quick, default)
    assert f"`main_map.learners` {quick['main_map']['learners']} (default 10)" in diff
    assert any(d.startswith("`experiment.switched_maps.refinements`") for d in diff)
    root, _ = baseline
    md = write_report(base_cfg, root, tmp_path / "report.md").read_text()
    head = md.split("## Claims", 1)[0]
    assert ("**Not the default size.**" in head) == bool(size_differences(base_cfg, default))
    assert "**Not the default size.**" in head  # the test study is a small one
    # 3 learners: intervals over so few units are flagged as understating the uncertainty
    assert f"Some of its samples are as small as {LEARNERS} units" in head and "not as evidence" in head
    fewer = copy.deepcopy(base_cfg)  # report.bootstrap.small_sample sets what counts as too few
    fewer["report"]["bootstrap"]["small_sample"] = LEARNERS
    again = write_report(fewer, root, tmp_path / "report_fewer.md").read_text().split("## Claims", 1)[0]
    assert "**Not the default size.**" in again and "not as evidence" not in again
    claims = md.split("## Claims", 1)[1].split("| # |", 1)[0]
    assert re.search(r"^- claim 1, Closed loop beats open loop on every task: \*\*holds\*\* \(\d+ ✓\)$", claims,
                     re.M), claims


def test_no_claim_may_take_the_name_another_table_draws_its_bootstrap_under():
    """The side-by-side table bootstraps from the claims' stream as "side_by_side": a claim of that
    id would draw the same numbers, so registering one is refused (and the registry is unchanged)."""
    from g2p.report.claims import REGISTRY, SIDE_BY_SIDE, register

    before = dict(REGISTRY)
    with pytest.raises(ValueError, match=r"claim id 'side_by_side' is taken: the report's side_by_side table"):
        register(SIDE_BY_SIDE, [], lambda cfg, p: "")(lambda ctx, p: None)
    assert REGISTRY == before and SIDE_BY_SIDE not in REGISTRY
