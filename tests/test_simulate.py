"""Babbling, the PI law and the lockstep simulator: determinism, independence, the law as logged,
bad input, and divergence reported per trial."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from g2p import tasks
from g2p.babbling import babble, babbling_activations, play_open_loop
from g2p.control import pi_row
from g2p.inverse_map import MapBank, init_maps
from g2p.kinematics import kinematics
from g2p.metrics import rmse_per_joint, run_error
from g2p.plant import Leg
from g2p.plant.model import build_spec
from g2p.simulate import SimulationDiverged, Trial, simulate

DT = 0.005
GAINS = {"P": (10.0, 15.0), "I": (2.0, 6.0)}
LOGS = ("desired", "actual", "activations", "commanded_velocity", "chassis")


def reference(cfg: dict, task: str = "cyclical", seed: int = 0, n: int | None = None) -> np.ndarray:
    """Desired kinematics (n, 6) of a real task from the config, cut to n rows."""
    q = tasks.load(task, rng=np.random.default_rng(seed), dt=DT, **cfg["task"][task])
    return kinematics(q, DT)[:n]


def assert_same_logs(a, i: int, b, j: int) -> None:
    for name in LOGS:
        np.testing.assert_array_equal(getattr(a, name)[i], getattr(b, name)[j], err_msg=name)
    assert a.diverged[i] == b.diverged[j]


def law_by_hand(ref: np.ndarray, actual: np.ndarray, p_gain, i_gain, delay: int, lag: int = 1):
    """Equations 2-6 written out: map rows and commanded velocities (N, 2) from logged angles.
    `lag` is the sensing lag beyond the delay (1 in the paper: angle n-1-d at step n)."""
    p_gain, i_gain = np.asarray(p_gain), np.asarray(i_gain)
    rows, qd = ref.copy(), ref[:, [1, 4]].copy()
    total = np.zeros(2)
    for n in range(delay + 1, len(ref)):
        e = ref[n, [0, 3]] - actual[n - lag - delay]
        total = total + e
        qd[n] = ref[n, [1, 4]] + p_gain * e + i_gain * (DT * total)
        rows[n, [1, 4]] = qd[n]
        rows[n, [2, 5]] = (ref[n, [1, 4]] - ref[n - 1, [1, 4]]) / DT
    return rows, qd


# --- motor babbling ---------------------------------------------------------------------------

def test_babbling_activations_are_piecewise_constant_jumps(cfg):
    b = cfg["babbling"]
    n, p = 60000, b["switch_probability"]  # 5 minutes of 5 ms steps
    acts = babbling_activations(np.random.default_rng(12), n, 3, p, b["initial_level"])
    assert acts.shape == (n, 3) and np.all((acts >= 0) & (acts <= 1))
    changes = np.diff(acts, axis=0) != 0
    for m in range(3):
        count = changes[:, m].sum()
        # Binomial(n, p): mean 300, sd 17; a fresh U(0, 1) level always differs from the last.
        assert abs(count - n * p) < 5 * np.sqrt(n * p * (1 - p)), count
        first = np.flatnonzero(changes[:, m])[0]
        assert b["initial_level"] == 0.0 and np.all(acts[: first + 1, m] == 0.0)
        levels = acts[np.flatnonzero(changes[:, m]) + 1, m]
        assert 0.4 < levels.mean() < 0.6 and levels.min() < 0.05 and levels.max() > 0.95
    np.testing.assert_array_equal(acts, babbling_activations(np.random.default_rng(12), n, 3, p, 0.0))
    assert np.any(acts != babbling_activations(np.random.default_rng(13), n, 3, p, 0.0))


def test_babbling_activation_edge_cases():
    rng = np.random.default_rng(0)
    np.testing.assert_array_equal(babbling_activations(rng, 50, 3, 0.0, 0.25), 0.25)
    every = babbling_activations(rng, 50, 3, 1.0, 0.0)
    assert np.all(np.diff(every, axis=0) != 0)
    with pytest.raises(ValueError, match="n_steps must be >= 1, got 0"):
        babbling_activations(rng, 0, 3, 0.5, 0.0)
    with pytest.raises(ValueError, match=r"switch_probability must be in \[0, 1\], got 1.5"):
        babbling_activations(rng, 10, 3, 1.5, 0.0)


def test_babble_records_the_open_loop_run(cfg, legs):
    b = cfg["babbling"]
    leg = legs["in_air"]
    data = babble(leg, np.random.default_rng(5), duration=10.0, switch_probability=b["switch_probability"],
                  initial_level=b["initial_level"], drop_samples=b["drop_samples"])
    n = 2000
    acts = babbling_activations(np.random.default_rng(5), n, 3, b["switch_probability"], b["initial_level"])
    q = play_open_loop(leg, acts[None])[0]
    drop = b["drop_samples"]
    assert data.kinematics.shape == (n - drop, 6)
    np.testing.assert_array_equal(data.activations, acts[drop:])
    np.testing.assert_array_equal(data.angles, q[drop:])
    # Derivatives come from the whole run, so the first kept row uses a central difference.
    np.testing.assert_array_equal(data.kinematics, kinematics(q, DT)[drop:])
    assert np.ptp(data.angles, axis=0).max() > 0.3
    with pytest.raises(ValueError, match=r"babbling duration 5.0 s gives 1000 steps; must exceed drop_samples=1000"):
        babble(leg, np.random.default_rng(5), duration=5.0, switch_probability=0.005, initial_level=0.0,
               drop_samples=drop)


@pytest.mark.parametrize("variant", ["in_air", "gantry", "heavy"])
def test_open_loop_through_simulate_equals_mujoco_rollout(cfg, legs, trained_maps, variant):
    ref = reference(cfg, seed=3, n=600)
    res = simulate([Trial(ref, legs[variant], "open", map_index=1)], trained_maps).check_finite()
    acts = np.clip(trained_maps.predict(ref, np.ones(len(ref), int)), 0.0, 1.0)
    np.testing.assert_array_equal(res.activations[0], acts)
    np.testing.assert_array_equal(res.actual[0], play_open_loop(legs[variant], acts[None])[0])
    np.testing.assert_array_equal(res.commanded_velocity[0], ref[:, [1, 4]])
    np.testing.assert_array_equal(res.desired[0], ref[:, [0, 3]])


def step_by_hand(leg: Leg, acts: np.ndarray) -> np.ndarray:
    """Hinge angles (N, 2) of one fresh MjData stepped with mj_step, one control row per step
    (MuJoCo keeps going after it resets diverged data)."""
    d = mujoco.MjData(leg.model)
    mujoco.mj_forward(leg.model, d)
    q = np.empty((len(acts), 2))
    for n, a in enumerate(acts):
        d.ctrl[:] = a
        mujoco.mj_step(leg.model, d)
        q[n] = d.qpos[leg.hinge_qpos]
    return q


@pytest.mark.parametrize("variant", ["in_air", "gantry"])
def test_open_loop_rollout_equals_stepping_mj_step_one_call_at_a_time(cfg, legs, trained_maps, variant):
    # Open-loop runs go through one mujoco.rollout call each; it must be the same mj_step sequence
    # as stepping the trial's own MjData, bit for bit, beside closed-loop trials in the same batch.
    ref = reference(cfg, seed=4, n=700)
    trials = [Trial(ref, legs[variant], "closed", map_index=0, **GAINS), Trial(ref, legs[variant], "open", map_index=0)]
    res = simulate(trials, trained_maps).check_finite()
    acts = trained_maps.predict(ref, np.zeros(len(ref), int))
    np.testing.assert_array_equal(res.actual[1], step_by_hand(legs[variant], acts))
    # The run's own rollout speed (the report's floor) is measured on the open loop alone.
    assert res.timing["rollout_steps"] == len(ref) and 0 < res.timing["rollout"] <= res.timing["physics"]
    assert simulate(trials[:1], trained_maps).timing["rollout_steps"] == 0


def test_open_loop_run_with_another_warning_is_stepped_as_before(cfg, in_tmp_dir):
    # rollout freezes a run at the first MuJoCo warning of any kind; a warning that is not a
    # divergence (here BADQACC, left out of divergence_warnings) must not freeze it: the run is
    # stepped like any other, MuJoCo resetting the data and going on.
    unstable = unstable_leg(cfg)
    maps = switch_on_map()
    ref = switching_reference(600, 300)
    res = simulate([Trial(ref, unstable, "open")], maps, divergence_warnings=["mjWARN_BADQPOS"], check_every=200)
    acts = maps.predict(ref, np.zeros(len(ref), int))
    by_hand = step_by_hand(unstable, acts)
    assert res.diverged == [None]
    np.testing.assert_array_equal(res.actual[0], by_hand)
    assert res.timing["rollout_steps"] == 0  # not played by rollout: no measurement of its speed
    assert np.ptp(by_hand[300:], axis=0).max() > 0  # it kept moving after the reset (not a frozen tail)


# --- the PI law -----------------------------------------------------------------------------

def test_pi_row_by_hand():
    ref_n = np.array([0.5, 1.0, 9.0, -0.8, -2.0, 7.0])
    ref_prev = np.array([0.49, 0.9, 8.0, -0.79, -2.1, 6.0])
    sensed = np.array([0.45, -0.7])
    # e = (0.05, -0.1); the error sum becomes (0.2 + 0.05, -0.1 - 0.1) = (0.25, -0.2);
    # qd_in = (1 + 10 * 0.05 + 2 * 0.005 * 0.25, -2 + 15 * -0.1 + 6 * 0.005 * -0.2) = (1.5025, -3.506);
    # qdd_in = ((1 - 0.9) / 0.005, (-2 + 2.1) / 0.005) = (20, 20); q_in = q_d.
    row, qd_in, total = pi_row(ref_n, ref_prev, sensed, np.array([0.2, -0.1]), np.array(GAINS["P"]),
                               np.array(GAINS["I"]), DT)
    np.testing.assert_allclose(total, [0.25, -0.2], atol=1e-15)
    np.testing.assert_allclose(qd_in, [1.5025, -3.506], atol=1e-12)
    np.testing.assert_allclose(row, [0.5, 1.5025, 20.0, -0.8, -3.506, 20.0], atol=1e-10)
    # Many trials at once give the per-trial answers.
    many = pi_row(np.stack([ref_n, 2 * ref_n]), np.stack([ref_prev, ref_prev]), np.stack([sensed, sensed]),
                  np.zeros((2, 2)), np.array([GAINS["P"], (1.0, 1.0)]), np.array([GAINS["I"], (0.0, 0.0)]), DT)
    one = pi_row(2 * ref_n, ref_prev, sensed, np.zeros(2), np.array([1.0, 1.0]), np.zeros(2), DT)
    for a, b in zip(many, one):
        np.testing.assert_array_equal(a[1], b)


@pytest.mark.parametrize("which, value, message", [
    ("P", np.array([10.0]), r"P must end in 2 values, \(hip, knee\); got shape \(1,\)"),
    ("I", np.array([1.0, 2.0, 3.0]), r"I must end in 2 values, \(hip, knee\); got shape \(3,\)"),
    ("ref_n", np.zeros(5), r"ref_n must end in 6 values, a kinematics row; got shape \(5,\)"),
    ("q_sensed", np.zeros((4, 3)), r"q_sensed must end in 2 values, \(hip, knee\); got shape \(4, 3\)"),
    ("dt", 0.0, r"dt must be a positive step in s, got 0.0"),
])
def test_pi_row_rejects_bad_shapes(which, value, message):
    args = {"ref_n": np.zeros(6), "ref_prev": np.zeros(6), "q_sensed": np.zeros(2), "integral": np.zeros(2),
            "P": np.ones(2), "I": np.ones(2), "dt": DT} | {which: value}
    with pytest.raises(ValueError, match=message):
        pi_row(**args)


@pytest.mark.parametrize("delay", [0, 4])
def test_closed_loop_log_follows_the_law(cfg, legs, trained_maps, delay):
    """Rebuild every commanded velocity and activation from the logged angles: the first
    delay + 1 rows are the reference itself, then e[n] uses the angle after step n-1-d."""
    ref = reference(cfg, seed=6, n=500)
    res = simulate([Trial(ref, legs["in_air"], "closed", **GAINS, delay=delay)], trained_maps).check_finite()
    actual, cmd, acts = res.actual[0], res.commanded_velocity[0], res.activations[0]
    np.testing.assert_array_equal(cmd[: delay + 1], ref[: delay + 1, [1, 4]])
    rows, qd = law_by_hand(ref, actual, GAINS["P"], GAINS["I"], delay)
    np.testing.assert_allclose(cmd, qd, rtol=0, atol=1e-10)
    np.testing.assert_allclose(acts, np.clip(trained_maps.predict(rows, np.zeros(len(ref), int)), 0, 1),
                               rtol=0, atol=1e-10)
    # The feedback matters and the lag is exactly one step: sensing one step later is visibly wrong.
    _, wrong = law_by_hand(ref, actual, GAINS["P"], GAINS["I"], delay, lag=0)
    assert np.abs(wrong - cmd)[delay + 1 :].max() > 1e-3
    assert np.abs(cmd - ref[:, [1, 4]]).max() > 0.1


# --- the lockstep simulator -----------------------------------------------------------------

def mixed_batch(cfg, legs) -> list[Trial]:
    """Trials that differ in everything a batch may mix: plant, controller, map, gains, delay, length."""
    return [
        Trial(reference(cfg, seed=1, n=700), legs["in_air"], "open", map_index=0, label="air-open"),
        Trial(reference(cfg, seed=2, n=900), legs["in_air"], "closed", map_index=1, **GAINS, label="air-closed"),
        Trial(reference(cfg, seed=3, n=1000), legs["gantry"], "closed", map_index=0, **GAINS, delay=3, label="gantry"),
        Trial(reference(cfg, "posture", n=600), legs["heavy"], "open", map_index=1, label="heavy-open"),
        Trial(reference(cfg, "point_to_point", seed=4, n=800), legs["in_air"], "closed", map_index=0,
              P=(20.0, 30.0), I=(4.0, 12.0), delay=10, label="p2p-delay10"),
        Trial(reference(cfg, "posture", n=450), legs["heavy"], "closed", map_index=1, **GAINS, delay=1,
              label="heavy-closed"),
    ]


def test_simulation_is_deterministic_and_trials_are_independent(cfg, legs, trained_maps):
    trials = mixed_batch(cfg, legs)
    together = simulate(trials, trained_maps).check_finite()
    again = simulate(trials, trained_maps)
    for i in range(len(trials)):
        assert_same_logs(together, i, again, i)
        alone = simulate([trials[i]], trained_maps)
        assert_same_logs(together, i, alone, 0)
        assert together.actual[i].shape == (trials[i].reference.shape[0], 2)
    assert together.labels == [t.label for t in trials]
    assert together.steps == sum(t.reference.shape[0] for t in trials)
    # Every trial really moves its leg, so the equalities above compare runs, not rest states.
    assert all(np.ptp(a, axis=0).min() > 0.05 for a in together.actual)
    gantry_x = together.chassis[2][:, 0]
    assert np.ptp(gantry_x) > 0 and np.all(together.chassis[0] == together.chassis[0][0])


def test_lockstep_groups_change_no_number(cfg, legs, trained_maps):
    # Closed loops run in lockstep groups (one model, at most group_size, any delays); however a
    # batch is cut into groups, every run is what it is alone: here groups of 1, 2 and all, lengths
    # and delays differing (in one group some trials still feed their desired row while others sense).
    trials = [Trial(reference(cfg, seed=10 + k, n=500 + 60 * k), legs["in_air"], "closed", map_index=k % 2,
                    **GAINS, delay=2 * k, label=f"c{k}") for k in range(5)] + mixed_batch(cfg, legs)
    whole = simulate(trials, trained_maps, group_size=64).check_finite()
    for g in (1, 2):
        cut = simulate(trials, trained_maps, group_size=g)
        for i in range(len(trials)):
            assert_same_logs(whole, i, cut, i)
    assert_same_logs(whole, 3, simulate([trials[3]], trained_maps), 0)
    assert whole.labels == [t.label for t in trials]
    with pytest.raises(ValueError, match=r"group_size must be an integer number of trials >= 1, got 0"):
        simulate(trials, trained_maps, group_size=0)


def test_progress_ends_at_its_total(cfg, legs, trained_maps):
    # Progress counts the closed loops' lockstep steps over all groups; its last call is the total,
    # also when a group's length is not a multiple of the reporting interval.
    trials = [Trial(reference(cfg, seed=30 + k, n=700 + 130 * k), legs["in_air"], "closed", map_index=k % 2,
                    **GAINS, delay=k % 2, label=f"c{k}") for k in range(3)]
    calls = []
    simulate(trials, trained_maps, group_size=1, progress=lambda done, total: calls.append((done, total)))
    total = sum(t.reference.shape[0] for t in trials)
    assert calls[-1] == (total, total), calls
    assert all(t == total for _, t in calls) and [d for d, _ in calls] == sorted(d for d, _ in calls)


def test_closed_loop_uses_its_own_timestep_in_a_mixed_batch(cfg, legs, trained_maps):
    spec = build_spec("in_air", cfg["plant"])
    spec.option.timestep = 2 * DT
    coarse = Leg(spec.compile(), "in_air_coarse")
    ref = reference(cfg, seed=7, n=400)
    closed = Trial(ref, legs["in_air"], "closed", **GAINS, delay=2)
    mixed = simulate([Trial(ref, coarse, "open"), closed], trained_maps)
    assert_same_logs(mixed, 1, simulate([closed], trained_maps), 0)
    with pytest.raises(ValueError, match="closed-loop trials in one batch must share the timestep"):
        simulate([Trial(ref, coarse, "closed", **GAINS), closed], trained_maps)


@pytest.mark.parametrize("change, message", [
    ({"reference": np.zeros((50, 5))}, r"reference must have shape \(N >= 2, 6\), got \(50, 5\)"),
    ({"reference": np.zeros((1, 6))}, r"reference must have shape \(N >= 2, 6\), got \(1, 6\)"),
    ({"nan_at": (7, 3)}, r"reference holds a non-finite value at row 7, column 3"),
    ({"controller": "pid"}, r"controller 'pid' unknown; allowed: \['open', 'closed'\]"),
    ({"P": (10.0, 15.0, 1.0)}, r"gain P must be 2 finite values \(hip, knee\), got \(10.0, 15.0, 1.0\)"),
    ({"I": (2.0,)}, r"gain I must be 2 finite values \(hip, knee\), got \(2.0,\)"),
    ({"P": (np.nan, 1.0)}, r"gain P must be 2 finite values"),
    ({"delay": -1}, r"delay -1 must be an integer number of steps in \[0, 48\] for a run of 50 steps"),
    ({"delay": 49}, r"delay 49 must be an integer number of steps in \[0, 48\] for a run of 50 steps"),
    ({"delay": 2.5}, r"delay 2.5 must be an integer"),
    ({"map_index": 2}, r"map_index 2 out of range for 2 maps"),
])
def test_bad_trials_are_refused_naming_the_value(cfg, legs, trained_maps, change, message):
    ref = reference(cfg, n=50)
    change = dict(change)  # the parameter is shared; do not edit it in place
    if "nan_at" in change:
        ref = ref.copy()
        ref[change.pop("nan_at")] = np.nan
    kwargs = {"reference": ref, "leg": legs["in_air"], "controller": "closed", **GAINS, "label": "bad"} | change
    with pytest.raises(ValueError, match="trial 'bad': " + message):
        simulate([Trial(**kwargs)], trained_maps)


def test_empty_batches_and_non_finite_maps_are_refused(cfg, legs, trained_maps):
    with pytest.raises(ValueError, match="no trials to simulate"):
        simulate([], trained_maps)
    broken = MapBank.concat([trained_maps.select([0]), init_maps(1, [np.random.default_rng(0)], trained_maps.hidden)])
    broken.W2[1, 3, 0] = np.nan
    ref = reference(cfg, n=50)
    simulate([Trial(ref, legs["in_air"], "open", map_index=0)], broken)  # map 1 is unused: fine
    with pytest.raises(ValueError, match=r"maps \[1\] hold non-finite weights"):
        simulate([Trial(ref, legs["in_air"], "open", map_index=1)], broken)


# --- divergence -------------------------------------------------------------------------------

def switch_on_map() -> MapBank:
    """A hand-made map: all three activations 0 while the desired hip angle is negative, 1 once
    it is positive (a steep logistic unit on q_hip), so a run can be made to blow up on cue."""
    bank = init_maps(1, [np.random.default_rng(0)], 15)
    for a in ("W1", "b1", "W2", "b2"):
        getattr(bank, a)[:] = 0.0
    bank.W1[0, 0, 0] = 200.0
    bank.b1[0, 1:] = -50.0  # the other units stay off
    bank.W2[0, 0, :] = 1.0
    return bank


def unstable_leg(cfg: dict) -> Leg:
    """The in-air leg with an active force of 1e12 N instead of 6000: harmless at zero
    activation, explosive otherwise (with `switch_on_map`, a run blows up on cue)."""
    spec = build_spec("in_air", cfg["plant"])
    for act in spec.actuators:
        act.gainprm[2] = 1e12
    return Leg(spec.compile(), "in_air_unstable")


def switching_reference(n: int, switch: int, knee: float = -0.5) -> np.ndarray:
    """Kinematics of n steps: the hip at -0.5 rad, +0.5 from step `switch` on (`switch_on_map`'s
    cue), the knee held at `knee`."""
    return kinematics(np.column_stack([np.where(np.arange(n) < switch, -0.5, 0.5), np.full(n, knee)]), DT)


def test_divergence_is_reported_per_trial_as_nan(cfg, legs, in_tmp_dir):
    unstable = unstable_leg(cfg)
    maps = switch_on_map()
    ref = switching_reference(900, 450)
    early = switching_reference(150, 100)
    trials = [Trial(ref, legs["in_air"], "open", label="healthy"),
              Trial(ref, unstable, "open", label="late"),
              Trial(early, unstable, "closed", **GAINS, label="short")]
    res = simulate(trials, maps, divergence_warnings=cfg["plant"]["divergence_warnings"], check_every=200)
    assert res.diverged[0] is None
    assert res.diverged[1] == "MuJoCo warning mjWARN_BADQACC in steps 400..599"
    # A run shorter than one check window is still checked, at its own last step.
    assert res.diverged[2] == "MuJoCo warning mjWARN_BADQACC in steps 0..149"
    for name in ("actual", "activations", "commanded_velocity", "chassis"):
        late = getattr(res, name)[1]
        assert np.all(np.isfinite(late[:400])) and np.all(np.isnan(late[400:])), name
        assert np.all(np.isnan(getattr(res, name)[2])), name
    assert np.isnan(run_error(res.desired[1], res.actual[1]))
    assert res.timing["rollout_steps"] == len(ref)  # the healthy open loop only: a frozen run is no measurement
    assert_same_logs(res, 0, simulate(trials[:1], maps), 0)
    with pytest.raises(SimulationDiverged, match=r"2 trial\(s\) diverged: late: MuJoCo warning .*; short: MuJoCo") as info:
        res.check_finite()
    assert [i for i, _ in info.value.trials] == [1, 2]
    assert simulate(trials[:1], maps).check_finite().diverged == [None]


def test_a_run_diverging_in_a_lockstep_group_stays_nan_and_leaves_the_others_alone(cfg, in_tmp_dir):
    # Closed loops in one lockstep group (one plant, one delay): one blows up mid-run, the others
    # (one of them longer) keep going. The law keeps running on every row of the group, so the
    # diverged run's activations and commands must stay NaN after its divergence was seen, also
    # while its delayed angles (a delay longer than the check window) are still the finite ones.
    unstable = unstable_leg(cfg)
    maps = switch_on_map()
    trials = [Trial(switching_reference(900, 450), unstable, "closed", **GAINS, delay=250, label="blows"),
              Trial(switching_reference(900, 900, knee=-0.4), unstable, "closed", **GAINS, delay=250, label="calm"),
              Trial(switching_reference(1300, 1300, knee=-0.3), unstable, "closed", **GAINS, delay=250,
                    label="calm-longer")]
    res = simulate(trials, maps, divergence_warnings=cfg["plant"]["divergence_warnings"], check_every=200)
    assert res.diverged == ["MuJoCo warning mjWARN_BADQACC in steps 400..599", None, None]
    for name in ("actual", "activations", "commanded_velocity", "chassis"):
        blown = getattr(res, name)[0]
        assert np.all(np.isfinite(blown[:400])) and np.all(np.isnan(blown[400:])), name
    for i in (1, 2):
        assert_same_logs(res, i, simulate([trials[i]], maps), 0)
        assert res.actual[i].shape == (trials[i].reference.shape[0], 2)
    assert np.ptp(res.actual[1][:, 1]) > 0.01  # the calm runs move (to their knee target), so the equality compares runs


def test_run_error_by_hand():
    desired = np.array([[0.0, 0.0], [1.0, -1.0], [2.0, 0.5], [0.0, 0.0]])
    actual = desired + np.array([[0.3, 0.0], [-0.3, 0.4], [0.3, 0.0], [-0.3, 0.0]])
    np.testing.assert_allclose(rmse_per_joint(desired, actual), [0.3, 0.2], rtol=1e-12)
    assert run_error(desired, actual) == pytest.approx(0.25, rel=1e-12)
    with pytest.raises(ValueError, match=r"equal \(N, J\) arrays; got \(4, 2\), \(3, 2\)"):
        run_error(desired, actual[:3])


def test_commanded_velocity_outside_the_maps_training_range_is_flagged(cfg, legs, trained_maps, babbling_data):
    """The map records the range of each input in its fit; a step whose commanded velocity leaves
    that range on either joint is flagged (here: the range narrowed to a band around zero)."""
    kin = babbling_data.kinematics
    np.testing.assert_array_equal(trained_maps.x_min[0], kin.min(0))
    np.testing.assert_array_equal(trained_maps.x_max[0], kin.max(0))
    ref = reference(cfg, seed=4, n=400)
    bank = trained_maps.select([0, 1])
    lim = 0.5 * np.abs(ref[:, 1]).max()  # half the task's peak hip velocity
    bank.x_min[1, 1], bank.x_max[1, 1] = -lim, lim
    trials = [Trial(ref, legs["in_air"], ctrl, map_index=m) for ctrl in ("open", "closed") for m in (0, 1)]
    res = simulate(trials, bank).check_finite()
    vmin, vmax = trained_maps.x_min[0, [1, 4]], trained_maps.x_max[0, [1, 4]]
    for b, tr in enumerate(trials):
        v = res.commanded_velocity[b]
        lo = np.where([True, False], [-lim, vmin[1]], vmin) if tr.map_index == 1 else vmin
        hi = np.where([True, False], [lim, vmax[1]], vmax) if tr.map_index == 1 else vmax
        np.testing.assert_array_equal(res.outside_training[b], np.any((v < lo) | (v > hi), axis=1))
    assert not res.outside_training[0].any()  # the open loop plays the reference, inside the babbled range
    open_narrow = res.outside_training[1]
    assert 0.05 < open_narrow.mean() < 0.95  # the narrowed map sees the task's fast phases as new
    np.testing.assert_array_equal(open_narrow, np.abs(ref[:, 1]) > lim)


def test_a_commanded_velocity_the_raw_log_cannot_hold_flags_the_run(cfg, legs, trained_maps):
    """Gains of 1e300 give commands of ~1e299 rad/s: finite in float64, the map saturates and the leg
    moves plausibly, but the float32 raw log would hold inf. Such a run is flagged, NaN from the
    first such step, never averaged; a run with the published gains beside it is untouched."""
    ref = reference(cfg, seed=2, n=300)
    huge, usual = (1e300, 1e300), tuple(cfg["controller"]["P"])
    trials = [Trial(ref, legs["in_air"], "closed", P=huge, I=huge), Trial(ref, legs["in_air"], "closed", P=usual,
                                                                          I=tuple(cfg["controller"]["I"]))]
    res = simulate(trials, trained_maps)
    why = res.diverged[0]
    assert why is not None and "velocity" in why and "beyond what the raw log's float32 holds (|v| <= 3.4e+38)" in why
    n = int(why.split(" at step ")[1].split()[0])
    assert np.all(np.isnan(res.actual[0][n:])) and np.all(np.isfinite(res.actual[0][:n]))
    assert res.diverged[1] is None and np.all(np.isfinite(res.commanded_velocity[1]))
    with pytest.raises(SimulationDiverged, match="beyond what the raw log"):
        res.check_finite()
