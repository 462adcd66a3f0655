"""Every bad value is refused before any work, naming the key the user wrote; the config snapshot
is written only by a run that holds the lock; the library refuses bad arguments by name."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import typing
from pathlib import Path

import numpy as np
import pytest
import yaml

import g2p.config
import g2p.validate
from g2p import tasks
from g2p.babbling import babble, babbling_activations
from g2p.cli import main as cli_main
from g2p.config import ConfigError
from g2p.control import pi_row
from g2p.experiments import spec
from g2p.kinematics import kinematics

REPO = Path(__file__).resolve().parents[1]

# (override, the key the message must name). Each is applied on top of the quick preset.
BAD = [
    # typos are errors whatever the prefix
    ("+experiment.cyclical.trails=5", "experiment.cyclical.trails"),
    ("+controller.Pgain=[1,2]", "controller.Pgain"),
    ("controller.Pgain=[1,2]", "controller.Pgain"),
    ("colour=3", "colour"),
    ("+bench.trails=3", "bench.trails"),
    ("+plant.variants.in_air.mass=3", "plant.variants.in_air.mass"),
    ("+task.cyclical.perod=3", "task.cyclical.perod"),
    ("+experiment.cyclical.task_params.perod=3", "experiment.cyclical.task_params.perod"),
    ("+record.style.colour=3", "record.style.colour"),
    ("+figures.sizes.x=[1,2,3]", "figures.sizes.x"),
    ("+report.bootstrap.nboot=3", "report.bootstrap.nboot"),
    ("+stats.wilcoxon.mode=x", "stats.wilcoxon.mode"),
    ("numerics.isa=avx9", "numerics.isa"),
    ("+numerics.threads=2", "numerics.threads"),
    ("+palette.purple='#800080'", "palette.purple"),
    ("+reference.simulation.mean.open.walk=0.1", None),  # open mapping: accepted (see test below)
    # non-finite numbers
    ("controller.P=[nan,15]", "controller.P"),
    ("controller.I=[inf,6]", "controller.I"),
    ("controller.P=[1e400,15]", "controller.P"),
    ("plant.timestep=nan", "plant.timestep"),
    ("babbling.duration=inf", "babbling.duration"),
    ("plant.solver_tolerance=-inf", "plant.solver_tolerance"),
    ("task.cyclical.hip_amplitude=nan", "task.cyclical.hip_amplitude"),
    ("experiment.cycle_period.trial_sweep.stop=inf", "experiment.cycle_period.trial_sweep.stop"),
    ("map.learning_rate=nan", "map.learning_rate"),
    # task parameters, named where they were written
    ("task.cyclical.period=-1", "task.cyclical.period"),
    ("task.cyclical.period=0", "task.cyclical.period"),
    ("task.cyclical.period=0.05", "task.cyclical.period"),
    ("task.cyclical.cycles=0", "task.cyclical.cycles"),
    ("task.cyclical.features=[1,2]", "task.cyclical.features"),
    ("task.cyclical.features=spiral", "task.cyclical.features"),
    ("task.point_to_point.hold=0.001", "task.point_to_point.hold"),
    ("task.point_to_point.n_targets=0", "task.point_to_point.n_targets"),
    ("task.posture.phases=[]", "task.posture.phases"),
    ("experiment.cycle_period.trial_sweep.start=0.05", "experiment.cycle_period.trial_sweep.start"),
    ("experiment.cycle_period.trial_sweep.param=speed", "experiment.cycle_period.trial_sweep.param"),
    ("+experiment.cyclical.task_params.period=0.01", "experiment.cyclical.task_params.period"),
    # sweeps, delays, gains
    ("experiment.delay.closed_sweep.values=[]", "experiment.delay.closed_sweep.values"),
    ("experiment.delay.closed_sweep.values=[0,5000]", "experiment.delay.closed_sweep.values"),
    ("experiment.delay.closed_sweep.values=[1.5]", "experiment.delay.closed_sweep.values"),
    ("experiment.pi_sensitivity.closed_sweep.values=[2000]", "experiment.pi_sensitivity.closed_sweep.values"),
    ("experiment.pi_sensitivity.closed_sweep.param=wobble", "experiment.pi_sensitivity.closed_sweep.param"),
    ("controller.delay=990", "controller.delay"),
    ("controller.delay=-1", "controller.delay"),
    ("controller.P=[10,15,20]", "controller.P"),
    # experiments
    ("experiment.cyclical.trials=0", "experiment.cyclical.trials"),
    ("experiment.cyclical.trials=abc", "experiment.cyclical.trials"),
    ("experiment.cyclical.sample_trial=3", "experiment.cyclical.sample_trial"),
    ("experiment.cyclical.task=walk", "experiment.cyclical.task"),
    ("experiment.gantry.plant=moon", "experiment.gantry.plant"),
    ("experiment.cyclical.kind=dance", "experiment.cyclical.kind"),
    ("experiment.cyclical.task_stream=[1]", "experiment.cyclical.task_stream"),
    ("experiment.switched_maps.rows=[[open,bad_map]]", "experiment.switched_maps.rows"),
    ("experiment.switched_maps.refinements=0", "experiment.switched_maps.refinements"),
    ("experiment.delay.closed_sweep.values=[0,2,2]", "experiment.delay.closed_sweep.values"),
    ("experiment.pi_sensitivity.closed_sweep.values=[0,-0.0,1]", "experiment.pi_sensitivity.closed_sweep.values"),
    ("+experiment.walking.trials=3", "walking"),
    # the statistics compare rows of a refinement study
    ("stats.experiment=cyclical", "stats.experiment"),
    ("stats.experiment=refine_same_task", "stats.pairs[0].b"),
    ("experiment.switched_maps.rows=[[open,ol_map],[closed,cl_map]]", "stats.pairs[0].b"),
    # pipeline, babbling, map, plant, population
    ("pipeline.check_every=0", "pipeline.check_every"),
    ("pipeline.lockstep_group=0", "pipeline.lockstep_group"),
    ("pipeline.shard_size=0", "pipeline.shard_size"),
    ("babbling.duration=4", "babbling.duration"),
    ("babbling.plant=moon", "babbling.plant"),
    ("babbling.switch_probability=1.5", "babbling.switch_probability"),
    ("babbling.initial_level=5", "babbling.initial_level"),
    ("map.dtype=float16", "map.dtype"),
    ("map.hidden=0", "map.hidden"),
    ("refinement.drop_fraction=1", "refinement.drop_fraction"),
    ("plant.timestep=0", "plant.timestep"),
    ("plant.link_inertia=wrong", "plant.link_inertia"),
    ("plant.hinges.damping=-1", "plant.hinges.damping"),
    ("plant.hinges.frictionloss=abc", "plant.hinges.frictionloss"),
    ("+plant.hinges.stiffness=3", "plant.hinges.stiffness"),
    ("plant.muscle_force=0", "plant.muscle_force"),
    ("plant.published_inertia.thigh.mass=0", "plant.published_inertia.thigh.mass"),
    ("plant.published_inertia.shank.inertia=[1,2]", "plant.published_inertia.shank.inertia"),
    ("plant.divergence_warnings=[BADQPOS]", "plant.divergence_warnings"),
    ("main_map.learners=0", "main_map.learners"),
    ("main_map.seed_key=-1", "main_map.seed_key"),
    ("pipeline.shard_learners=0", "pipeline.shard_learners"),
    ("pipeline.maps_per_job=0", "pipeline.maps_per_job"),
    ("pipeline.maps_per_job=1.5", "pipeline.maps_per_job"),
    ("pipeline.malloc_mmap_threshold=-1", "pipeline.malloc_mmap_threshold"),
    ("pipeline.malloc_mmap_threshold=67108864", "pipeline.malloc_mmap_threshold"),
    ("pipeline.malloc_mmap_threshold=1048576.5", "pipeline.malloc_mmap_threshold"),
    ("resources.evaluate.mem_mb=0", "resources.evaluate.mem_mb"),
    ("resources.evaluate.mem_mb_per_million_steps=lots", "resources.evaluate.mem_mb_per_million_steps"),
    ("~resources.evaluate.mem_mb", "resources.evaluate"),
    ("resources.evaluate.mem_mb=1e12", "resources.evaluate.mem_mb"),
    ("resources.evaluate.mem_mb_per_million_steps=inf", "resources.evaluate.mem_mb_per_million_steps"),
    ("resources.refine.mem_mb=-100", "resources.refine.mem_mb"),
    ("resources.refine.runtime=0", "resources.refine.runtime"),
    ("resources.train_map.runtime_per_learner=soon", "resources.train_map.runtime_per_learner"),
    ("~resources.plot_figure", "resources"),
    ("+resources.refine.threads=4", "resources.refine.threads"),
    ("+resources.refine_fast.mem_mb=100", "resources.refine_fast"),
    ("~resources", "resources"),
    ("seed=-1", "seed"),
    # a whole number written as a float (or a boolean) is not an integer: it would reach range()
    ("main_map.learners=10.0", "main_map.learners"),
    ("main_map.learners=true", "main_map.learners"),
    ("map.hidden=15.0", "map.hidden"),
    ("experiment.cyclical.trials=5.0", "experiment.cyclical.trials"),
    ("seed=2019.0", "seed"),
    ("task_modules=[no_such_module]", "task_modules"),
    # demo and bench sections
    ("demo.task=circle", "demo.task"),
    ("demo.tasks=abc", "demo.tasks"),
    ("demo.tasks=0", "demo.tasks"),
    ("demo.seed_key=-1", "demo.seed_key"),
    ("demo.babbling_duration=-1", "demo.babbling_duration"),
    ("demo.babbling_duration=abc", "demo.babbling_duration"),
    ("demo.babbling_duration=2", "demo.babbling_duration"),
    ("demo.plant=moon", "demo.plant"),
    ("bench.trials=0", "bench.trials"),
    ("bench.task=circle", "bench.task"),
    ("bench.train_maps=[]", "bench.train_maps"),
    ("bench.babbling_duration=nan", "bench.babbling_duration"),
    # presentation and report sections
    ("palette.open=blue", "palette.open"),
    ("palette.muscles=['#000000']", "palette.muscles"),
    ("figures.dpi=0", "figures.dpi"),
    ("record.sample.diverged=maybe", "record.sample.diverged"),
    ("record.sample.trial=99", "record.sample.trial"),
    ("reference.simulation.approximate=maybe", "reference.simulation.approximate"),
    ("report.bootstrap.ci_level=1.5", "report.bootstrap.ci_level"),
    ("report.order=[closed_beats_open]", "report.order"),
    ("experiment.posture.number=2", "experiment.posture.number"),  # cyclical's number
    # deleting a key the workflow reads (only a whole experiment may go), an interpolation that cannot resolve
    ("~seed", "seed"),
    ("~main_map.learners", "main_map.learners"),
    ("~plant.joint_range_margin", "plant.joint_range_margin"),
    ("~figures.sizes.sample_run", "figures.sizes.sample_run"),
    ("~report", "report"),
    ("seed=${oc.env:G2P_NO_SUCH_VARIABLE}", "stats.bootstrap_seed"),
    # what a figure job, the metrics stage or MuJoCo would refuse only once running
    ("figures.colors.median=notacolor", "figures.colors.median"),
    ("figures.colors.babbling_cmap=notacmap", "figures.colors.babbling_cmap"),
    ("figures.dpi=100000", "figures.dpi"),
    ("figures.experiments.error_vs_period=cyclical", "figures.experiments.error_vs_period"),
    ("figures.p_value_test=nope", "figures.p_value_test"),
    ("figures.sample_runs.gantry.chassis=[nope]", "figures.sample_runs.gantry.chassis.0"),
    ("figures.refinement_curves=[cyclical]", "figures.refinement_curves.0"),
    ("figures.across_tasks.refinement.experiment=cyclical", "figures.across_tasks.refinement.experiment"),
    ("experiment.refine_same_task.rows=[[closed,ol_map]]", "experiment.refine_same_task.rows"),
    ("plant.divergence_warnings=[mjWARN_FOO]", "plant.divergence_warnings.0"),
    ("plant.published_inertia.thigh.inertia=[1,1,100]", "plant.published_inertia.thigh.inertia"),
    ("main_map.babbling_duration=1e12", "main_map.babbling_duration"),
    ("main_map.babbling_duration=3", "main_map.babbling_duration"),
    ("task.point_to_point.hip_range=[1,-1]", "task.point_to_point.hip_range"),
    ("experiment.posture.hold_window=100", "experiment.posture.hold_window"),
    ("+experiment.cyclical.refinements=3", "experiment.cyclical.refinements"),
    ("demo.tasks=1000000000", "demo.tasks"),
    ("bench.trials=1000000000", "bench.trials"),
    ("bench.train_samples=1000000000000", "bench.train_samples"),
    ("stats.n_boot=100000000", "stats.n_boot"),
    ("report.bootstrap.n_boot=1000000000", "report.bootstrap.n_boot"),
    ("report.claims.error_vs_period.plateau_band=[0.25,0.05]", "report.claims.error_vs_period.plateau_band"),
    ("report.claims.gantry_contact.fail_ratio=twice", "report.claims.gantry_contact.fail_ratio"),
    ("report.claims.cl_map_better.sd_controllers=[sideways]", "report.claims.cl_map_better.sd_controllers"),
    ("stats.alpha=2", "stats.alpha"),
    ("stats.experiment=nothing", "stats.experiment"),
    ("figures.sample_learner=99", "figures.sample_learner"),   # quick: 2 learners
    # a misspelt experiment, map or task name elsewhere would drop a figure, claim or outline silently
    ("figures.experiments.error_vs_delay=dealy", "figures.experiments.error_vs_delay"),
    ("figures.learners.experiments=[[cyclcal,label]]", "figures.learners.experiments.0.0"),
    ("report.side_by_side.tasks=[cyclical,gantri]", "report.side_by_side.tasks.1"),
    ("report.claims.delay_robust.experiment=delays", "report.claims.delay_robust.experiment"),
    ("report.claims.closed_beats_open.experiments=[cyclical,p2p]", "report.claims.closed_beats_open.experiments.1"),
    ("report.claims.cl_map_better.cl_map=closed_map", "report.claims.cl_map_better.cl_map"),
    ("record.sample.summaries=[cyclical,delai]", "record.sample.summaries.1"),
    ("record.babbling.region_task=cyclical", "record.babbling.region_task"),
    ("babbling.switch_probability=0", "babbling.switch_probability"),
    # gains, amplitudes, seeds: the physically or numerically allowed ranges
    ("controller.P=[-1,1]", "controller.P.0"),
    ("controller.I=[2,-6]", "controller.I.1"),
    ("controller.P=[1e308,1e308]", "experiment.pi_sensitivity.closed_sweep.values"),
    ("task.cyclical.hip_amplitude=-1", "task.cyclical.hip_amplitude"),
    ("task.cyclical.knee_amplitude=1e300", "task.cyclical.knee_amplitude"),
    ("seed=4294967296", "seed"),
    ("main_map.seed_key=4294967295", "main_map.seed_key"),    # learner 1 would be 2**32
    ("experiment.delay.closed_sweep.values=[1e400]", "experiment.delay.closed_sweep.values.0"),
    ("experiment.babbling_duration.babbling_durations=[1.0,60.0]", "experiment.babbling_duration.babbling_durations.0"),
    ("task_modules=nosuch", "task_modules"),
    # sizes no job can hold, refused from the sizes alone (see test_absurd_sizes_are_refused_at_once)
    ("experiment.cyclical.trials=1000000000", "experiment.cyclical.trials"),
    ("main_map.learners=1000000", "main_map.learners"),
    ("babbling.duration=1e12", "babbling.duration"),
    ("map.hidden=100000000000", "map.hidden"),
    ("task.cyclical.cycles=100000", "experiment.babbling_duration"),  # the first experiment of that task
    ("pipeline.max_jobs=0", "pipeline.max_jobs"),
    # a key given twice in one mapping: Hydra would keep the last without a word
    ("experiment.delay.closed_sweep={param:delay,values:[0,1],param:gain_exponent}", "experiment.delay.closed_sweep"),
    ("+experiment.cyclical.task_params={period:2.0,period:3.0}", "experiment.cyclical.task_params"),
    ("figures.sample_runs={cyclical:{paper_figure:null,chassis:[],chassis:[hip]}}", "figures.sample_runs"),
]
REFUSED = [(o, k) for o, k in BAD if k is not None]


@pytest.mark.parametrize("override, key", REFUSED, ids=[o for o, _ in REFUSED])
def test_bad_value_is_refused_naming_its_key(override, key, in_tmp_dir):
    with pytest.raises(ConfigError) as err:
        g2p.config.load(["preset=quick", override])
    msg = str(err.value)
    assert f"config key {key}" in msg or (key == "walking" and "'walking' is unknown" in msg), msg
    assert any(w in msg for w in ("allowed", "(schema:", "need")), msg  # and what is allowed
    assert not (in_tmp_dir / "data").exists() and not (in_tmp_dir / "reports").exists()


def test_every_key_naming_an_experiment_refuses_a_misspelt_name_and_tolerates_a_deleted_one(in_tmp_dir):
    """The whole class: each setting outside `experiment` that names an experiment (figures, claims,
    side-by-side tables, statistics, recordings) refuses a name the study does not have, and accepts
    the name of an experiment the overrides deleted (its figure, claim or table is left out)."""
    cfg = g2p.config.load(["preset=quick"])
    refs = g2p.validate.experiment_refs(cfg)
    # every kind of such setting the config has (list positions as #, claim ids and figure names as *)
    kinds = {re.sub(r"\.\d+", ".#", re.sub(r"^(report\.claims|figures\.experiments|figures\.sample_runs)\.[a-z_]+",
                                           r"\1.*", k)) for k, _ in refs}
    assert kinds == {"figures.experiments.*", "figures.sample_runs.*", "figures.refinement_curves.#",
                     "figures.last_refinement_box.#", "figures.across_tasks.refinement.experiment",
                     "figures.across_tasks.experiments.#.#", "figures.learners.experiments.#.#",
                     "report.claims.*.experiment", "report.claims.*.experiments.#", "report.side_by_side.tasks.#",
                     "report.side_by_side.cycle_period", "stats.experiment", "record.sample.refinement.#"}, kinds
    for key, _ in refs:
        bad = json.loads(json.dumps(cfg))
        node, parts = bad, key.split(".")
        for part in parts[:-1]:
            node = node[int(part)] if isinstance(node, list) else node[part]
        last = int(parts[-1]) if isinstance(node, list) else parts[-1]
        if key.startswith("figures.sample_runs."):  # keyed by the experiment's name
            node["no_such_experiment"] = node.pop(last)
            key = "figures.sample_runs.no_such_experiment"
        else:
            node[last] = "no_such_experiment"
        with pytest.raises(ConfigError, match=rf"config key {key}: 'no_such_experiment' is not an experiment"):
            g2p.validate.validate(bad)
    deleted = g2p.config.load(["preset=quick", "~experiment.delay"])
    assert "delay" not in deleted["experiment"]
    assert ("figures.experiments.error_vs_delay", "delay") in g2p.validate.experiment_refs(deleted)
    with pytest.raises(ConfigError, match=r"or one deleted by ~experiment.NAME \(\['delay'\]\)"):
        g2p.config.load(["preset=quick", "~experiment.delay", "figures.experiments.error_vs_delay=dealy"])
    # the statistics' own experiment deleted: no statistics (the workflow skips them), no error
    assert "switched_maps" not in g2p.config.load(["preset=quick", "~experiment.switched_maps"])["experiment"]
    # a deleted experiment in the recordings' lists is left out of the recordings
    from g2p.record.settings import sample_set

    kept = g2p.config.load(["preset=quick", "~experiment.delay", "record.sample.evaluation=[cyclical,delay]",
                            "record.sample.summaries=[delay,gantry]"])
    sample = sample_set(kept)
    assert [n for n, _, _ in sample.runs if n in ("cyclical", "delay")] == ["cyclical"]
    assert sample.summaries == ("gantry",)


def test_there_are_at_least_60_refused_configurations():
    assert len(REFUSED) >= 60


def test_open_mappings_take_new_entries(in_tmp_dir):
    """Where a section is a mapping of names (published means per experiment), a new name is data."""
    cfg = g2p.config.load(["preset=quick", "+reference.simulation.mean.open.walk=0.1"])
    assert cfg["reference"]["simulation"]["mean"]["open"]["walk"] == 0.1


def test_malformed_overrides_are_refused_as_a_whole():
    with pytest.raises(ConfigError, match=r"config key overrides: 'not-json' is not a list; allowed: a JSON list"):
        g2p.config.load("not-json")
    with pytest.raises(ConfigError, match=r"config key overrides: 3 is not a string"):
        g2p.config.load(["preset=quick", 3])


def test_absurd_sizes_are_refused_at_once(cfg, in_tmp_dir):
    """A 1 ns step or a billion trials would need terabytes of references and a billion jobs;
    run lengths and job counts are arithmetic, so these are refused from the sizes alone."""
    with pytest.raises(ConfigError, match=r"config key babbling.duration: 60 s of babbling at dt=1e-09 is "
                                          r"60,000,000,000 physics steps, more than one job holds"):
        g2p.config.load(["preset=quick", "plant.timestep=1e-9"])
    with pytest.raises(ConfigError, match=r"config key experiment.cycle_period.trials: 1,000,000,000 trials make the "
                                          r"study at least [0-9,]+ jobs .* more than pipeline.max_jobs=20,000"):
        g2p.config.load(["preset=quick", "experiment.cycle_period.trials=1000000000",
                         "experiment.cyclical.trials=1000000000"])
    # a rule per group of learners (their babbling, their maps): counted before the DAG defines them
    with pytest.raises(ConfigError, match=r"config key main_map.learners: 20,000 learners make at least 40,000 babble "
                                          r"and train_map jobs \(pipeline.maps_per_job=1\), more than pipeline.max_jobs"):
        g2p.config.load(["preset=quick", "main_map.learners=20000", "pipeline.maps_per_job=1",
                         "pipeline.shard_learners=100"])
    # the lengths themselves, without building a reference
    cfg["plant"]["timestep"] = 1e-9
    assert g2p.validate.run_length(cfg, "cyclical", 0) == (10 * 250_000_000 - 1) * 10


@pytest.mark.parametrize("name, trials", [("cyclical", [0, 2]), ("cycle_period", [0, 1, 3]), ("point_to_point", [0, 1]),
                                          ("posture", [0])])
def test_arithmetic_run_lengths_equal_the_built_references(quick_cfg, name, trials):
    from g2p.experiments.spec import reference

    for trial in trials:
        assert g2p.validate.run_length(quick_cfg, name, trial) == reference(quick_cfg, name, trial)[0].shape[0]


@pytest.mark.parametrize("task, params", [
    ("cyclical", {}), ("cyclical", {"features": "ones"}), ("cyclical", {"features": [0.2, 0.9, 0.0, 0.5]}),
    ("cyclical", {"hip_amplitude": 0.3, "knee_amplitude": 1.0, "period": 1.0}),
    ("point_to_point", {}), ("point_to_point", {"hip_range": [-0.2, 0.4], "knee_range": [-1.0, -0.5]}),
    ("posture", {})])
def test_task_extents_bound_the_built_references(cfg, task, params):
    """Each built-in task's `extent` (what the validation compares with the joint ranges) holds
    every reference the task builds, on many generators, and is attained up to the cycle's spokes."""
    p = {**cfg["task"][task], **params}
    bounds = tasks.extent(task, **p)
    assert {j for _, j, _, _ in bounds} == {0, 1}
    spans = {j: (min(b[2] for b in bounds if b[1] == j), max(b[3] for b in bounds if b[1] == j)) for j in (0, 1)}
    for seed in range(20):
        q = tasks.load(task, rng=np.random.default_rng(seed), dt=cfg["plant"]["timestep"], **p)
        for j, (low, high) in spans.items():
            assert low - 1e-12 <= q[:, j].min() and q[:, j].max() <= high + 1e-12, (task, j, low, high)
    if task != "cyclical" or params.get("features") == "ones":  # random spokes reach their bound only as f -> 1
        for j, (low, high) in spans.items():
            reached = max(q[:, j].max() - q[:, j].min(), 1e-12) / max(high - low, 1e-12)
            assert reached > 0.8 or task == "point_to_point", (task, j, reached)


@pytest.mark.parametrize("override, key, joint", [
    ("task.cyclical.hip_amplitude=1.2", "task.cyclical.hip_amplitude", "hip"),
    ("task.cyclical.knee_amplitude=1.6", "task.cyclical.knee_amplitude", "knee"),
    ("task.point_to_point.hip_range=[-1.0,1.1]", "task.point_to_point.hip_range", "hip"),
    ("+experiment.point_to_point.task_params.knee_range=[-1.0,0.2]", "experiment.point_to_point.task_params.knee_range", "knee"),
    ("task.posture.phases=[{duration:1.0,angles:[0.5,0.3]}]", "task.posture.phases.0.angles.1", "knee"),
    ("experiment.cycle_period.trial_sweep={param:hip_amplitude,start:0.5,stop:1.5}", "experiment.cycle_period.trial_sweep.stop", "hip"),
])
def test_desired_angles_beyond_the_joint_range_are_refused(override, key, joint, in_tmp_dir):
    with pytest.raises(ConfigError) as err:
        g2p.config.load(["preset=quick", override])
    msg = str(err.value)
    assert msg.startswith(f"config key {key}"), msg
    assert f"asks the {joint} for desired angles" in msg and "beyond its joint range" in msg, msg


def test_user_task_parameters_are_checked_against_its_signature(cfg):
    name = "toy_line_for_validation"
    if name not in tasks.names():
        @tasks.register(name)
        def toy(*, rng, dt, duration, slope=0.25):
            t = np.arange(int(round(duration / dt))) * dt
            return np.stack([slope * t, -0.5 * t], axis=1)

    exp = dict(cfg["experiment"]["cyclical"], task=name, task_params={"duration": 2.0}, task_stream=None)
    cfg["experiment"] = {"toy": exp}
    cfg["record"]["sample"].update(evaluation=[], refinement=[], summaries=[])
    cfg["stats"]["experiment"] = "toy"
    cfg["task"][name] = {}
    g2p.validate._semantic_checks(cfg)  # the toy task is built (trial 0 and the last) and fits
    assert g2p.validate.run_length(cfg, "toy", 0) == 400
    # A task without an `extent` has its references built and measured against the joint range.
    exp["task_params"] = {"duration": 2.0, "slope": 1.0}
    with pytest.raises(ConfigError, match=r"config key experiment\.toy: experiment toy trial 0 asks the hip for desired "
                                          r"angles in \[0, 1\.995\] rad, beyond its joint range"):
        g2p.validate._semantic_checks(cfg)
    exp["task_params"] = {"duration": 2.0, "slop": 3}
    with pytest.raises(ConfigError, match=r"config key experiment\.toy\.task_params\.slop is not a parameter of task "
                                          r"'toy_line_for_validation'; allowed: \['duration', 'slope'\]"):
        g2p.validate._semantic_checks(cfg)
    exp["task_params"] = {}
    with pytest.raises(ConfigError, match=r"config key experiment\.toy\.task_params: task 'toy_line_for_validation' "
                                          r"needs \['duration'\]"):
        g2p.validate._semantic_checks(cfg)
    exp["task_params"] = {"duration": 0.004}
    with pytest.raises(ConfigError, match=r"config key experiment\.toy: trial 0 has 1 samples; allowed: task parameters giving a run of at least "
                                          r"2 samples"):
        g2p.validate._semantic_checks(cfg)


def _toy_experiment(cfg: dict, task: str, params: dict, trials: int = 3) -> dict:
    exp = dict(cfg["experiment"]["cyclical"], task=task, task_params=params, task_stream=None, trials=trials)
    cfg["experiment"] = {"toy": exp}
    cfg["record"]["sample"].update(evaluation=[], refinement=[], summaries=[])
    cfg["stats"]["experiment"] = "toy"
    cfg["task"].setdefault(task, {})
    return exp


def test_a_user_tasks_parameter_of_the_wrong_type_is_named_with_what_it_declares(cfg):
    """A task module's parameters are checked against the function's annotations (or, without one,
    against a numeric default) before the task runs: the key, the value and the type allowed."""
    name = "toy_typed_for_validation"
    if name not in tasks.names():
        @tasks.register(name)
        def toy(*, rng, dt, period: float, cycles: int, shape: str | list[float] = "flat", gain=0.1,
                mode: typing.Literal["sine", "square"] = "sine", phase: float | None = None,
                centre: tuple[float, float] = (0.0, -0.5), weights: tuple[float, ...] = ()):
            t = np.arange(int(round(period * cycles / dt))) * dt
            return np.stack([gain * np.sin(t) * rng.uniform(0.5, 1.0), -0.5 + 0 * t], axis=1)

    exp = _toy_experiment(cfg, name, {"period": 1.0, "cycles": 2})
    cfg["task"][name] = {"gain": 0.1}
    g2p.validate._semantic_checks(cfg)  # sound: builds and fits
    exp["task_params"] = {"period": 1.0, "cycles": 2, "mode": "square", "phase": None, "centre": [0.1, -0.4],
                          "weights": [1, 2.5]}
    g2p.validate._semantic_checks(cfg)  # a Literal's value, an optional left null
    for params, key, said in [
        ({"period": "fast", "cycles": 2}, "experiment.toy.task_params.period", "'fast' is not a number (task "
         f"'{name}' declares period: float); allowed: a number"),
        ({"period": 1.0, "cycles": 2.5}, "experiment.toy.task_params.cycles", "2.5 is not an integer"),
        ({"period": 1.0, "cycles": 2.0}, "experiment.toy.task_params.cycles", "2.0 is not an integer"),
        ({"period": 1.0, "cycles": 2, "shape": 3}, "experiment.toy.task_params.shape",
         "3 is not a string or a list of numbers"),
        ({"period": 1.0, "cycles": 2, "mode": "saw"}, "experiment.toy.task_params.mode",
         "'saw' is not one of ['sine', 'square']"),
        ({"period": 1.0, "cycles": 2, "phase": "late"}, "experiment.toy.task_params.phase",
         "'late' is not a number or null"),
        ({"period": 1.0, "cycles": 2, "centre": [0.1]}, "experiment.toy.task_params.centre",
         "[0.1] is not a list of 2 (a number, a number)"),
        ({"period": 1.0, "cycles": 2, "centre": [0.1, "low"]}, "experiment.toy.task_params.centre",
         "[0.1, 'low'] is not a list of 2 (a number, a number)"),
        ({"period": 1.0, "cycles": 2, "weights": [1, "x"]}, "experiment.toy.task_params.weights",
         "[1, 'x'] is not a list of numbers"),
        ({"period": 1.0, "cycles": 2, "gain": "two"}, "experiment.toy.task_params.gain",
         f"'two' is not a number, as its default task.{name}.gain=0.1 is; allowed: a number"),
    ]:
        exp["task_params"] = params
        with pytest.raises(ConfigError) as err:
            g2p.validate._semantic_checks(cfg)
        assert str(err.value).startswith(f"config key {key}: {said}"), str(err.value)
    exp["task_params"] = {"period": 1.0, "cycles": 2}
    cfg["task"][name] = {"period": [1, 2]}  # a default of the wrong type is that default's key
    with pytest.raises(ConfigError, match=rf"^config key task\.{name}\.period: \[1, 2\] is not a number"):
        g2p.validate._semantic_checks(cfg)
    cfg["task"][name] = {}
    # a swept integer must be one on every trial, not only at the sweep's ends
    exp.update(trial_sweep={"param": "cycles", "start": 1, "stop": 2}, trials=3)
    with pytest.raises(ConfigError, match=r"^config key experiment\.toy\.trial_sweep: trial 1's cycles is 1\.5, not an "
                                          r"integer"):
        g2p.validate._semantic_checks(cfg)
    # ...and one that is reaches the task as an int (linspace gives 1.0, 2.0, 3.0)
    exp.update(trial_sweep={"param": "cycles", "start": 1, "stop": 3}, trials=3)
    g2p.validate._semantic_checks(cfg)
    got = [spec.task_params(cfg, "toy", t)["cycles"] for t in range(3)]
    assert got == [1, 2, 3] and all(type(c) is int for c in got)


def test_a_swept_builtin_integer_reaches_the_task_as_an_int(cfg):
    """point_to_point's n_targets swept over the trials: each trial's reference builds (random
    draws of n_targets postures need an int)."""
    exp = cfg["experiment"]["point_to_point"]
    exp.update(trial_sweep={"param": "n_targets", "start": 2, "stop": 4}, trials=3, task_stream=None)
    g2p.validate._semantic_checks(cfg)
    for t, n in enumerate([2, 3, 4]):
        assert spec.task_params(cfg, "point_to_point", t)["n_targets"] == n
        ref, _ = spec.reference(cfg, "point_to_point", t)
        assert ref.shape[0] == spec.trial_length(cfg, "point_to_point", t)
    exp.update(trials=4)  # 2, 2.67, ...: not an integer on every trial
    with pytest.raises(ConfigError, match=r"trial 1's n_targets is 2\.66+5, not an integer"):
        g2p.validate._semantic_checks(cfg)


def test_a_failing_or_non_finite_user_task_is_named_with_its_trial(cfg):
    name = "toy_failing_for_validation"
    if name not in tasks.names():
        @tasks.register(name)
        def toy(*, rng, dt, duration, mode="ok"):
            n = int(round(duration / dt))
            if mode == "boom":
                raise RuntimeError("boom")
            q = np.stack([np.full(n, 0.1), np.full(n, -0.5)], axis=1)
            if mode == "nan":
                q[n // 2 :, 1] = np.nan
            return q

    exp = _toy_experiment(cfg, name, {"duration": 1.0})
    g2p.validate._semantic_checks(cfg)
    exp["task_params"] = {"duration": 1.0, "mode": "boom"}
    with pytest.raises(ConfigError) as err:
        g2p.validate._semantic_checks(cfg)
    assert str(err.value) == (f"config key experiment.toy: task '{name}' failed on trial 0 with "
                              f"{{'duration': 1.0, 'mode': 'boom'}}: RuntimeError: boom"), str(err.value)
    exp["task_params"] = {"duration": 1.0, "mode": "nan"}
    with pytest.raises(ConfigError) as err:
        g2p.validate._semantic_checks(cfg)
    assert f"task '{name}' failed on trial 0" in str(err.value), str(err.value)
    assert "returned non-finite angles: 100 of its 200 samples, the first nan at sample 100 (knee)" in str(err.value)


def test_a_task_failing_on_a_trial_the_check_did_not_build_is_named_in_the_job(cfg):
    """A task that fails on some trial fails its job (one run without the config check, by hand),
    and the message names the experiment and trial (and the refinement's draw)."""
    from g2p.experiments.spec import experiment_runs, job_reference

    name = "toy_middle_nan_for_validation"
    if name not in tasks.names():
        @tasks.register(name)
        def toy(*, rng, dt, duration):
            n = int(round(duration / dt))
            a = rng.uniform(0.0, 1.0)
            return np.stack([np.full(n, 0.1 if a > 0.05 else np.nan), np.full(n, -0.5)], axis=1)

    _toy_experiment(cfg, name, {"duration": 0.5}, trials=200)
    bad = []
    for t in range(200):
        try:
            job_reference(cfg, "toy", t)
        except ValueError as exc:
            bad.append((t, str(exc)))
    assert bad and all(msg.startswith(f"experiment toy trial {t}: task '{name}' returned non-finite angles")
                       for t, msg in bad), bad[:2]
    with pytest.raises(ValueError, match=rf"^experiment toy trial {bad[0][0]}: task"):
        list(experiment_runs(cfg, "toy", [bad[0][0]]))
    # a refinement's new task (draw r) is named with its draw
    draws = [d for d in range(1, 200) if not _builds(lambda d=d: job_reference(cfg, "toy", 0, draw=d))]
    assert draws
    with pytest.raises(ValueError, match=rf"^experiment toy trial 0 \(refinement draw {draws[0]}\): task '{name}' "
                                         r"returned non-finite angles"):
        job_reference(cfg, "toy", 0, draw=draws[0])


def test_a_user_task_is_checked_on_every_trial_and_every_refinements_draw(cfg):
    """A task of one's own promises no monotone sweep: an inner trial whose desired angles leave the
    joint range, that returns a NaN or that raises is refused before any job, naming the trial; in a
    refinement study that draws a new task per refinement, every draw is built and named too."""
    name = "toy_inner_trials_for_validation"
    if name not in tasks.names():
        @tasks.register(name)
        def toy(*, rng, dt, duration: float, bad: str = "none", at_duration: float = -1.0):
            n = int(round(duration / dt))
            u = rng.uniform(0.0, 1.0)
            q = np.stack([np.full(n, 0.1 + 0.2 * u), np.full(n, -0.5)], axis=1)
            if bad == "draw" and u > 0.9:
                q[:, 0] += 10.0
            if abs(duration - at_duration) < 1e-9:
                if bad == "range":
                    q[:, 0] += 10.0
                elif bad == "nan":
                    q[3, 1] = np.nan
                elif bad == "raise":
                    raise RuntimeError("inner trial")
            return q

    exp = _toy_experiment(cfg, name, {"duration": 1.0}, trials=5)
    exp["trial_sweep"] = {"param": "duration", "start": 0.5, "stop": 1.5}  # trial 2: duration 1.0
    g2p.validate._semantic_checks(cfg)  # fits as it is
    for bad, said in (("range", r"experiment toy trial 2 asks the hip for desired angles in \[10\."),
                      ("nan", r"failed on trial 2 .*non-finite angles"), ("raise", r"failed on trial 2 .*inner trial")):
        exp["task_params"] = {"duration": 1.0, "bad": bad, "at_duration": 1.0}
        with pytest.raises(ConfigError, match=r"^config key experiment\.toy(\.trial_sweep\.stop|\.task_params\.at_duration)?: .*" + said):
            g2p.validate._semantic_checks(cfg)
    # a refinement study drawing a new task per refinement: the draw of refinement r is its own reference
    ref = dict(cfg_refine := g2p.config.load(["preset=quick"]))["experiment"]["refine_new_task"]
    assert ref["new_task_each_refinement"], "refine_new_task draws a new task each refinement"
    cfg_refine["experiment"] = {"toy": dict(ref, task=name, task_params={"duration": 1.0}, task_stream=None)}
    cfg_refine["record"]["sample"].update(evaluation=[], refinement=[], summaries=[])
    cfg_refine["stats"]["experiment"] = "toy"
    cfg_refine["task"].setdefault(name, {})
    g2p.validate._semantic_checks(cfg_refine)  # fits as it is
    import g2p.experiments.spec as spec

    toy = cfg_refine["experiment"]["toy"]
    toy["task_params"] = {"duration": 1.0, "bad": "draw"}  # out of range on the draws whose first number > 0.9
    first = next((t, d) for t in range(int(toy["trials"])) for d in range(1, int(toy["refinements"]) + 1)
                 if spec.reference(cfg_refine, "toy", t, d)[0][0, 0] > 5)
    assert first[1] > 1, first  # not the first draw: only building every draw finds it
    with pytest.raises(ConfigError, match=rf"^config key experiment\.toy: experiment toy trial {first[0]} \(the task "
                                          rf"drawn for refinement {first[1]}\) asks the hip for desired angles"):
        g2p.validate._semantic_checks(cfg_refine)


BUILDS: list[tuple[float, float]] = []


def test_a_user_tasks_reference_is_built_once_per_process_and_the_same_as_a_fresh_build(cfg):
    """The config check (range, run length) and the job sizing ask for every trial's reference; a
    task of one's own is built once per trial in a process that loaded a config (tasks.keep_built),
    and what the later calls get equals a fresh build, generator state after it included."""
    name = "toy_counted_for_validation"
    if name not in tasks.names():
        @tasks.register(name)
        def toy(*, rng, dt, duration: float):
            u = float(rng.uniform(0.0, 1.0))
            BUILDS.append((duration, u))
            return np.stack([np.full(int(round(duration / dt)), 0.1 + 0.2 * u), np.full(int(round(duration / dt)), -0.5)], 1)

    exp = _toy_experiment(cfg, name, {"duration": 1.0}, trials=4)
    exp["trial_sweep"] = {"param": "duration", "start": 0.5, "stop": 1.25}
    BUILDS.clear()
    g2p.validate._semantic_checks(cfg)
    steps = spec.trial_steps(cfg, "toy")
    assert sorted(d for d, _ in BUILDS) == [0.5, 0.75, 1.0, 1.25], BUILDS  # each trial once, not once per question
    assert len(steps) == 4 and steps[0] < steps[1] < steps[2] < steps[3], steps
    g2p.validate._semantic_checks(cfg)
    assert len(BUILDS) == 4, BUILDS
    dt = float(cfg["plant"]["timestep"])
    for trial in range(4):
        params = spec.task_params(cfg, "toy", trial)
        kept_rng, fresh_rng = spec.trial_rng(cfg, "toy", trial), spec.trial_rng(cfg, "toy", trial)
        kept = tasks.load(name, rng=kept_rng, dt=dt, **params)
        fresh = tasks._REGISTRY[name](rng=fresh_rng, dt=dt, **params)  # the task itself, no cache
        assert np.array_equal(kept, fresh)
        assert kept_rng.uniform() == fresh_rng.uniform()  # the generator left as the build leaves it
        kept[:] = 99.0  # a caller's change to its copy is not another's
        assert np.array_equal(tasks.load(name, rng=spec.trial_rng(cfg, "toy", trial), dt=dt, **params), fresh)
    assert len(BUILDS) == 8  # the fresh builds above; the kept ones built nothing


def _builds(build) -> bool:
    try:
        build()
    except ValueError:
        return False
    return True


def test_a_user_task_that_ignores_its_rng_is_warned_about(cfg, capsys):
    name = "toy_fixed_for_validation"
    if name not in tasks.names():
        @tasks.register(name)
        def toy(*, rng, dt, duration, draw=False):
            n = int(round(duration / dt))
            a = rng.uniform(0.1, 0.3) if draw else 0.2
            return np.stack([np.full(n, a), np.full(n, -0.5)], axis=1)

    exp = _toy_experiment(cfg, name, {"duration": 1.0}, trials=4)
    g2p.validate._WARNED.clear()
    g2p.validate._semantic_checks(cfg)
    g2p.validate._semantic_checks(cfg)  # validated twice in one process (the Snakefile does): said once
    err = capsys.readouterr().err
    assert err.count("g2p warning") == 1 and (
        f"g2p warning: experiment toy: task '{name}' gave trials 0 and 3 the same reference, so it draws nothing "
        f"from its rng and the 4 trials repeat one task") in err, err
    exp["task_params"] = {"duration": 1.0, "draw": True}
    g2p.validate._semantic_checks(cfg)
    assert "g2p warning" not in capsys.readouterr().err
    exp.update(task_params={"duration": 1.0}, trials=1)  # one trial: nothing repeated
    g2p.validate._semantic_checks(cfg)
    assert "g2p warning" not in capsys.readouterr().err


def test_a_task_module_whose_import_fails_is_a_config_error(tmp_path, monkeypatch):
    (tmp_path / "clash_tasks_for_validation.py").write_text(
        "from g2p.tasks import register\n\n@register('cyclical')\ndef cyclical(*, rng, dt):\n    return None\n")
    (tmp_path / "broken_tasks_for_validation.py").write_text("x = 1 / 0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ConfigError) as err:
        g2p.config.import_task_modules({"task_modules": ["clash_tasks_for_validation"]})
    assert str(err.value).startswith(
        "config key task_modules: importing 'clash_tasks_for_validation' failed: ValueError: task 'cyclical' "
        "(clash_tasks_for_validation.cyclical) is already registered, by g2p.tasks.cyclical; allowed: a name no other "
        "task has (taken: ["), str(err.value)
    assert tasks.builtin("cyclical")  # the built-in task is still the one registered
    with pytest.raises(ConfigError, match=r"^config key task_modules: importing 'broken_tasks_for_validation' failed: "
                                          r"ZeroDivisionError: division by zero$"):
        g2p.config.import_task_modules({"task_modules": ["broken_tasks_for_validation"]})


# ---------------------------------------------------------------- through the command lines


def _smk(workdir: Path, *args: str, overrides) -> subprocess.CompletedProcess:
    cfg = overrides if isinstance(overrides, str) else json.dumps(list(overrides))
    cmd = [sys.executable, "-m", "snakemake", "-s", str(REPO / "Snakefile"), "--directory", str(workdir),
           "--cores", "1", *args, "--config", f"overrides={cfg}"]
    return subprocess.run(cmd, capture_output=True, text=True)


def _no_frames(text: str) -> None:
    assert "Traceback" not in text and 'File "' not in text, text


def test_snakemake_refuses_a_config_key_it_does_not_read(tmp_path):
    # `--config seed=7` (a parameter outside `overrides`) and a misspelt `override` would be
    # ignored by Snakemake; the workflow refuses them, naming each, before any job.
    cmd = [sys.executable, "-m", "snakemake", "-s", str(REPO / "Snakefile"), "--directory", str(tmp_path), "--cores", "1",
           "-n", "all", "--config", "seed=7", 'override=["seed=7"]', 'overrides=["preset=quick"]']
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode != 0
    err = res.stdout + res.stderr
    assert "snakemake --config key(s) override=['seed=7']; seed=7 are not read by this workflow" in err, err
    assert "allowed keys: ['overrides', 'conf_dir']" in err
    _no_frames(err)
    assert not (tmp_path / "data").exists()


def test_snakemake_refuses_overrides_given_twice(tmp_path):
    # Snakemake keeps the last `overrides=`: the quick preset would be dropped and the default study run.
    cmd = [sys.executable, "-m", "snakemake", "-s", str(REPO / "Snakefile"), "--directory", str(tmp_path), "--cores", "1",
           "-n", "all", "--config", 'overrides=["preset=quick"]', 'overrides=["seed=3"]']
    res = subprocess.run(cmd, capture_output=True, text=True)
    err = res.stdout + res.stderr
    assert res.returncode == 2 and "snakemake --config key overrides is given 2 times" in err, err
    assert 'overrides=["preset=quick"], overrides=["seed=3"]' in err
    _no_frames(err)
    assert not (tmp_path / "data").exists()


SNAKEMAKE_BAD = [
    ('["preset=quick","controller.P=[nan,15]"]', "config key controller.P.0: nan is not allowed"),
    ('["preset=quick","+experiment.cyclical.trails=5"]', "config key experiment.cyclical.trails is not a known key"),
    ('["preset=quick","task.cyclical.period=-1"]', "config key task.cyclical.period: -1"),
    ('["preset=quick","pipeline.check_every=0"]', "config key pipeline.check_every: 0"),
    ("not-json", "config key overrides: 'not-json' is not a list"),
    ('["preset=quick","seed=7","seed=8"]', "config key overrides: 'seed' is given twice ('seed=7', then 'seed=8')"),
    ('["preset=quick","preset=quick"]', "config key overrides: 'preset' is given twice"),
    ('["preset=quick","experiment.cyclical.trials=2","+experiment.cyclical.trials=5"]',
     "config key overrides: 'experiment.cyclical.trials' is given twice"),
    ('["preset=quick","experiment.delay.closed_sweep={param:delay,values:[0,1],param:gain_exponent}"]',
     "config key experiment.delay.closed_sweep: the override 'experiment.delay.closed_sweep={param:delay,"
     "values:[0,1],param:gain_exponent}' gives the mapping key 'param' twice"),
]


@pytest.mark.parametrize("overrides, message", SNAKEMAKE_BAD, ids=[m for _, m in SNAKEMAKE_BAD])
def test_snakemake_refuses_before_any_job_with_only_the_message(tmp_path, overrides, message):
    proc = _smk(tmp_path, "all", overrides=overrides)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr
    _no_frames(proc.stdout + proc.stderr)
    assert not (tmp_path / "data").exists() and not (tmp_path / "reports").exists()
    assert not (tmp_path / "logs").exists()


@pytest.mark.parametrize("argv, message", [
    (["demo", "demo.task=circle"], "config key demo.task: 'circle' is not a registered task"),
    (["demo", "demo.tasks=abc"], "config key demo.tasks: 'abc' is not of type 'integer'"),
    (["demo", "demo.seed_key=-1"], "config key demo.seed_key: -1 is less than the minimum of 0"),
    (["demo", "demo.babbling_duration=-1"], "config key demo.babbling_duration: -1"),
    (["demo", "demo.babbling_duration=abc"], "config key demo.babbling_duration: 'abc' is not of type 'number'"),
    (["demo", "demo.babbling_duration=2"], "config key demo.babbling_duration: 2.0 s is too short"),
    (["demo", "demo.plant=moon"], "config key demo.plant: 'moon' is not a plant variant"),
    (["demo", "+demo.colour=3"], "config key demo.colour is not a known key"),
    (["bench", "bench.trials=0"], "config key bench.trials: 0 is less than the minimum of 1"),
    (["bench", "bench.task=circle"], "config key bench.task: 'circle' is not a registered task"),
    (["bench", "bench.repeats=nan"], "config key bench.repeats"),
    (["bench", "bench.train_maps=[0]"], "config key bench.train_maps.0: 0 is less than the minimum of 1"),
])
def test_cli_refuses_bad_demo_and_bench_values(argv, message, capsys, in_tmp_dir):
    assert cli_main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"g2p {argv[0]}: ") and message in err, err
    assert list(in_tmp_dir.iterdir()) == []


@pytest.mark.parametrize("argv", [["demo", "demo.task=circle"], ["bench", "bench.trials=0"]])
def test_cli_prints_no_traceback(argv, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "g2p.cli", *argv], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2 and "config key" in proc.stderr
    _no_frames(proc.stdout + proc.stderr)


# ---------------------------------------------------------------- the config snapshot


def test_only_a_run_holding_the_lock_writes_the_snapshot(tmp_path):
    quick = ["preset=quick"]
    first = _smk(tmp_path, "data/config.yaml", overrides=quick)
    assert first.returncode == 0, first.stderr
    snap = tmp_path / "data" / "config.yaml"
    before = snap.read_bytes()
    assert yaml.safe_load(before) == g2p.config.load(quick)
    other = [*quick, "seed=7"]
    dry = _smk(tmp_path, "-n", "data/config.yaml", overrides=other)
    assert dry.returncode == 0 and "config_snapshot" in dry.stdout, dry.stdout
    assert snap.read_bytes() == before
    # Another run holds the lock on the snapshot (Snakemake's file lock: one path per line).
    locks = tmp_path / ".snakemake" / "locks"
    locks.mkdir(parents=True, exist_ok=True)
    (locks / "0.output.lock").write_text("data/config.yaml\n")
    refused = _smk(tmp_path, "data/config.yaml", overrides=other)
    assert refused.returncode != 0 and "cannot be locked" in refused.stdout + refused.stderr
    assert snap.read_bytes() == before
    unlock = _smk(tmp_path, "--unlock", overrides=other)
    assert unlock.returncode == 0 and not locks.exists()
    assert snap.read_bytes() == before
    # The run that holds the lock rewrites it; a second run has nothing to do.
    rerun = _smk(tmp_path, "data/config.yaml", overrides=other)
    assert rerun.returncode == 0, rerun.stderr
    assert yaml.safe_load(snap.read_text())["seed"] == 7
    again = _smk(tmp_path, "-n", "data/config.yaml", overrides=other)
    assert again.returncode == 0 and "Nothing to be done" in again.stdout + again.stderr


# ---------------------------------------------------------------- the library's own inputs


def test_kinematics_refuses_non_finite_angles_and_bad_steps():
    q = np.zeros((5, 2))
    for dt in (0.0, -0.005, np.nan):
        with pytest.raises(ValueError, match=r"kinematics: dt must be a finite step > 0"):
            kinematics(q, dt)
    q[3, 1] = np.nan
    with pytest.raises(ValueError, match=r"kinematics: q has non-finite angles at rows \[3\]"):
        kinematics(q, 0.005)


def test_pi_row_refuses_non_finite_inputs():
    ref, sensed, integ, gains = np.zeros(6), np.array([np.nan, 0.0]), np.zeros(2), np.ones(2)
    with pytest.raises(ValueError, match=r"pi_row: q_sensed must be finite"):
        pi_row(ref, ref, sensed, integ, gains, gains, 0.005)
    with pytest.raises(ValueError, match=r"pi_row: P must be finite"):
        pi_row(ref, ref, np.zeros(2), integ, np.array([np.inf, 1.0]), gains, 0.005)
    with pytest.raises(ValueError, match=r"pi_row: dt must be a positive step in s"):
        pi_row(ref, ref, np.zeros(2), integ, gains, gains, np.inf)


def test_babbling_refuses_levels_outside_0_1_and_non_finite_durations(legs):
    rng = np.random.default_rng(0)
    for level in (5.0, -0.1, np.nan):
        with pytest.raises(ValueError, match=r"initial_level must be an activation in \[0, 1\]"):
            babbling_activations(rng, 10, 3, 0.1, level)
    for duration in (np.nan, np.inf, -1.0):
        with pytest.raises(ValueError, match=r"babble: duration must be a finite number of s > 0"):
            babble(legs["in_air"], rng, duration=duration, switch_probability=0.1, initial_level=0.0, drop_samples=0)
