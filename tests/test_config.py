"""The composed configuration: the published protocol as values, presets, and refusals of bad values."""

from __future__ import annotations

import numpy as np
import pytest

import g2p.config
from g2p.config import ConfigError, config_hash

PI = np.pi


@pytest.fixture(scope="module")
def full_cfg() -> dict:
    """The configuration the paper's figures come from (no preset)."""
    return g2p.config.load([])


def test_defaults_hold_the_published_protocol(full_cfg):
    c = full_cfg
    assert c["plant"]["timestep"] == 0.005 and c["plant"]["solver_tolerance"] == 1e-10
    assert sorted(c["plant"]["variants"]) == ["gantry", "heavy", "in_air"]
    assert c["controller"] == {"P": [10.0, 15.0], "I": [2.0, 6.0], "delay": 0}
    b = c["babbling"]
    assert (b["duration"], b["switch_probability"], b["initial_level"], b["drop_samples"], b["plant"]) == (
        300.0, 0.005, 0.0, 1000, "in_air")
    m = c["map"]
    assert (m["hidden"], m["activation"], m["learning_rate"], m["batch_size"], m["alpha"], m["max_epochs"],
            m["tol"], m["n_iter_no_change"], m["standardize"]) == (15, "logistic", 1e-3, 200, 1e-4, 200, 1e-4, 10, False)
    assert (m["beta1"], m["beta2"], m["epsilon"]) == (0.9, 0.999, 1e-8)  # scikit-learn's Adam defaults
    cyc = c["task"]["cyclical"]
    assert (cyc["period"], cyc["cycles"], cyc["n_features"], cyc["features"]) == (2.5, 10, 10, "random")
    assert cyc["hip_amplitude"] == pytest.approx(PI / 3) and cyc["knee_amplitude"] == pytest.approx(PI / 2)
    p2p = c["task"]["point_to_point"]
    assert (p2p["n_targets"], p2p["hold"]) == (10, 2.5)
    np.testing.assert_allclose(p2p["hip_range"], [-PI / 3, PI / 3])
    np.testing.assert_allclose(p2p["knee_range"], [-PI / 2, 0.0])
    phases = c["task"]["posture"]["phases"]
    assert [p["duration"] for p in phases] == [1.0, 6.0]
    np.testing.assert_allclose([p["angles"] for p in phases], [[PI / 3, -PI / 2], [0.0, 0.0]])
    assert c["refinement"]["drop_fraction"] == 0.2 and c["refinement"]["warm_start"] is True


def test_experiments_match_the_table(full_cfg):
    exp = full_cfg["experiment"]
    table = {  # name: (number, plant, task, trials) from shared/spec/experiments.md
        "cycle_period": (1, "in_air", "cyclical", 50), "cyclical": (2, "in_air", "cyclical", 50),
        "point_to_point": (3, "in_air", "point_to_point", 50), "posture": (4, "heavy", "posture", 1),
        "gantry": (5, "gantry", "cyclical", 50), "delay": (8, "in_air", "cyclical", 50),
        "pi_sensitivity": (11, "in_air", "cyclical", 50), "switched_maps": (10, "in_air", "cyclical", 50),
        "cyclical_exact_inertia": (12, "in_air", "cyclical", 50),
    }
    for name, (number, plant, task, trials) in table.items():
        assert (exp[name]["number"], exp[name]["plant"], exp[name]["task"], exp[name]["trials"]) == (
            number, plant, task, trials), name
    assert sorted(e["number"] for e in exp.values()) == list(range(1, 13))
    # Experiment 1: T = linspace(0.5, 10, 50) with all-ones features.
    sweep = exp["cycle_period"]["trial_sweep"]
    assert (sweep["param"], sweep["start"], sweep["stop"]) == ("period", 0.5, 10.0)
    assert exp["cycle_period"]["task_params"] == {"features": "ones"}
    assert exp["delay"]["closed_sweep"] == {"param": "delay", "values": list(range(0, 21, 2))}
    assert exp["pi_sensitivity"]["closed_sweep"] == {"param": "gain_exponent", "values": list(range(-6, 7))}
    refinements = {"refine_same_task": (6, 50, [60.0], False), "refine_new_task": (7, 50, [60.0], True),
                   "babbling_duration": (9, 25, [60.0, 150.0, 300.0], False), "switched_maps": (10, 25, [60.0], False)}
    for name, (number, n_ref, durations, new_task) in refinements.items():
        e = exp[name]
        assert (e["number"], e["kind"], e["refinements"], e["babbling_durations"], e["new_task_each_refinement"]) == (
            number, "refinement", n_ref, durations, new_task), name
    assert exp["switched_maps"]["rows"] == [["open", "ol_map"], ["closed", "cl_map"], ["open", "cl_map"],
                                            ["closed", "ol_map"]]


def test_cycle_period_sample_run_is_the_trial_nearest_2_5_s(full_cfg):
    """Fig. 7 shows the run at T = 2.5 s. linspace(0.5, 10, 50) has no 2.5 (its step is
    9.5/49 s), so the sample must be the trial whose period is nearest: trial 10, 2.439 s."""
    exp = full_cfg["experiment"]["cycle_period"]
    sweep = exp["trial_sweep"]
    periods = np.linspace(sweep["start"], sweep["stop"], exp["trials"])
    nearest = int(np.argmin(np.abs(periods - 2.5)))
    assert exp["sample_trial"] == nearest, (
        f"sample_trial {exp['sample_trial']} runs T = {periods[exp['sample_trial']]:.3f} s; "
        f"trial {nearest} runs T = {periods[nearest]:.3f} s")


def test_quick_preset_shrinks_only_the_sizes(full_cfg, quick_cfg):
    assert quick_cfg["babbling"]["duration"] == 60.0 and quick_cfg["map"]["max_epochs"] == 30
    for name, exp in quick_cfg["experiment"].items():
        assert exp["trials"] <= full_cfg["experiment"][name]["trials"], name
    assert quick_cfg["experiment"]["cyclical"]["trials"] == 3
    for key in ("plant", "controller", "task"):
        assert quick_cfg[key] == full_cfg[key], key
    same = {k: v for k, v in quick_cfg["map"].items() if k != "max_epochs"}
    assert same == {k: v for k, v in full_cfg["map"].items() if k != "max_epochs"}


def test_composition_is_reproducible_and_overrides_apply(quick_cfg):
    again = g2p.config.load(["preset=quick"])
    assert again == quick_cfg and config_hash(again) == config_hash(quick_cfg)
    changed = g2p.config.load(["preset=quick", "experiment.cyclical.trials=7", "controller.P=[1.0,2.0]"])
    assert changed["experiment"]["cyclical"]["trials"] == 7 and changed["controller"]["P"] == [1.0, 2.0]
    assert config_hash(changed) != config_hash(quick_cfg)
    assert config_hash(changed["plant"]) == config_hash(quick_cfg["plant"])


BAD_VALUES = [
    ("experiment.cyclical.trials=0", r"config key experiment\.cyclical\.trials: 0 is less than the minimum of 1"),
    ("experiment.gantry.plant=moon",
     r"config key experiment\.gantry\.plant: 'moon' is not a plant variant; allowed: \['gantry', 'heavy', 'in_air'\]"),
    ("babbling.plant=moon",
     r"config key babbling\.plant: 'moon' is not a plant variant; allowed: \['gantry', 'heavy', 'in_air'\]"),
    ("controller.P=[10,15,20]", r"config key controller\.P: \[10, 15, 20\] is too long \(schema: maxItems 2\)"),
    ("controller.I=[2]", r"config key controller\.I: \[2\] is too short \(schema: minItems 2\)"),
    ("controller.delay=-1", r"config key controller\.delay: -1 is less than the minimum of 0"),
    ("experiment.delay.closed_sweep.values=[0,5000]",
     r"config key experiment\.delay\.closed_sweep\.values: delay 5000 steps is beyond the run of 4990 steps of "
     r"experiment\.delay trial 0 \(allowed: 0\.\.4988\)"),
    # controller.delay reaches every experiment; the shortest run (T = 0.5 s: 990 steps) refuses it.
    ("controller.delay=990", r"config key controller\.delay: delay 990 steps is beyond the run of \d+ steps of "
     r"experiment\.\w+ trial \d+ \(allowed: 0\.\.\d+\)"),
    ("task.cyclical.period=0.05",
     r"config key task\.cyclical\.period: cycle period 0\.05 s is too short to sample.*need a period of at least 0\.1 s"),
    ("experiment.cycle_period.trial_sweep.start=0.05",
     r"config key experiment\.cycle_period\.trial_sweep\.start: cycle period 0\.05 s is too short"),
    ("experiment.cyclical.task=walk", r"config key experiment\.cyclical\.task: 'walk' is not a registered task \(a task of your own needs its "
                                  r"module in task_modules, now \[\]\); allowed: \["),
    ("experiment.cyclical.kind=dance", r"config key experiment\.cyclical\.kind: 'dance' is not one of \['evaluation', 'refinement'\]"),
    ("controller.P=[nan,15]", r"config key controller\.P\.0: nan is not allowed; allowed: a finite number"),
    ("experiment.cyclical.sample_trial=3",
     r"config key experiment\.cyclical\.sample_trial: 3 must be below experiment\.cyclical\.trials=3"),
    ("experiment.pi_sensitivity.closed_sweep.param=wobble",
     r"config key experiment\.pi_sensitivity\.closed_sweep\.param: 'wobble' is not one of \['delay', 'gain_exponent'\]"),
    ("map.dtype=float16", r"config key map\.dtype: 'float16' is not one of \['float32', 'float64'\]"),
    ("plant.timestep=0", r"config key plant\.timestep: 0 is less than or equal to the minimum of 0"),
    ("babbling.duration=4", r"config key babbling\.duration: 4\.0 s is too short to keep any sample after dropping "
                            r"babbling\.drop_samples=1000"),
    ("+experiment.walking.trials=3", r"experiment 'walking' is unknown; allowed: \['babbling_duration', 'cycle_period'"),
    # one floor for the resamples, whatever the value below it: the level's
    ("stats.n_boot=-5", r"config key stats\.n_boot: -5; allowed: an integer >= 40 \(a 0\.95 percentile interval"),
    ("report.bootstrap.n_boot=0", r"config key report\.bootstrap\.n_boot: 0; allowed: an integer >= 40"),
    # what MuJoCo would refuse (or never finish compiling) is named before any job
    ("plant.solver_tolerance=1e100", r"config key plant\.solver_tolerance: 1e\+100 is greater than the maximum of 0\.01"),
    ("plant.published_inertia.thigh.mass=1e-300", r"config key plant: MuJoCo cannot compile the leg's 'in_air' variant .*"
                                                  r"mass and inertia of moving bodies"),
    ("plant.published_inertia.thigh.mass=1e300", r"config key plant: MuJoCo cannot compile .*Lengthrange"),
    ("plant.variants.gantry.slide_z.springdamper=[0,1e300]", r"config key plant: MuJoCo cannot compile the leg's 'gantry'"),
    ("plant.published_inertia.thigh.iquat=[0,0,0,0]", r"config key plant\.published_inertia\.thigh\.iquat: \[0, 0, 0, 0\] is no "
                                                      r"rotation; allowed: a non-zero quaternion"),
    ("experiment.refine_same_task.babbling_durations=[30,30]",
     r"config key experiment\.refine_same_task\.babbling_durations: \[30, 30\] has non-unique elements"),
    # the key at fault, not the figure key that reads it, nor one of two equal numbers
    ("stats.tests=[ttest]", r"config key stats\.tests: \['ttest'\]; allowed: a non-empty list"),
    ("experiment.cyclical.number=3", r"config key experiment\.point_to_point\.number \(and experiment\.cyclical\.number\): "
                                     r"both are 3"),
    # the published curves the report and figure place beside the run
    ("reference.physical.cycle_period.period=[1,2]", r"config key reference\.physical\.cycle_period\.open: 10 values for "
                                                     r"the 2 periods"),
    ("reference.physical.cycle_period.closed=[]", r"config key reference\.physical\.cycle_period\.closed: 0 values for "
                                                  r"the 10 periods"),
    ("reference.physical.cycle_period.period=[2,1,3,4,5,6,7,8,9,10]", r"period: \[2, 1, 3.*rising periods"),
    ("record.view.grpc_port=9090", r"config key record\.view\.grpc_port: 9090 is record\.view\.web_viewer_port too"),
]


@pytest.mark.parametrize("override, message", BAD_VALUES, ids=[o for o, _ in BAD_VALUES])
def test_bad_values_name_the_key_and_what_is_allowed(override, message):
    with pytest.raises(ConfigError, match=message):
        g2p.config.load(["preset=quick", override])


def test_unknown_preset_and_unknown_keys_are_refused():
    with pytest.raises(ConfigError, match=r"preset='huge' is unknown; allowed presets: \[.*'quick'"):
        g2p.config.load(["preset=huge"])
    with pytest.raises(ConfigError, match=r"config key colour is not a known key; allowed keys of <root>: \['babbling', "):
        g2p.config.load(["preset=quick", "colour=3"])
    with pytest.raises(ConfigError, match=r"conf_dir '/nonexistent/conf' has no config\.yaml"):
        g2p.config.load([], conf_dir="/nonexistent/conf")


@pytest.mark.parametrize("overrides, message", [
    # a misspelt task parameter is named with the task's parameters, not sent to add it with +
    (["experiment.cyclical.task_params.perod=2"], r"config key experiment\.cyclical\.task_params\.perod is not a "
     r"parameter of task 'cyclical'; allowed: \['cycles', 'features', 'hip_amplitude', 'knee_amplitude', 'n_features', 'period'\]"),
    (["task.point_to_point.holdd=2"], r"config key task\.point_to_point\.holdd is not a parameter of task 'point_to_point'"),
    # the experiment's task as the other overrides set it
    (["experiment.cyclical.task=point_to_point", "experiment.cyclical.task_params.period=2"],
     r"task_params\.period is not a parameter of task 'point_to_point'"),
    # a real parameter conf/ leaves at the task's default: + adds it
    (["experiment.cyclical.task_params.period=2"], r"experiment\.cyclical\.task_params\.period is not set in conf/ \(a "
     r"parameter of task 'cyclical', left at the task's default\); to add it, prefix the override with \+"),
    # a sweep (null or an object) lists its keys
    (["experiment.cycle_period.trial_sweep.strat=2"], r"config key experiment\.cycle_period\.trial_sweep\.strat is not a "
     r"known key; allowed keys of experiment\.cycle_period\.trial_sweep: \['param', 'start', 'stop'\]"),
    # a sweep conf/ leaves null is set whole
    (["experiment.cyclical.trial_sweep.param=period"], r"experiment\.cyclical\.trial_sweep is null in conf/, so it has no "
     r"param; allowed: set experiment\.cyclical\.trial_sweep whole \(experiment\.cyclical\.trial_sweep=\{param: \.\.\., "),
    # the typo found whatever else is wrong, and in a whole mapping
    (["experiment.cyclical.task_params.perod=2", "stats.nboot=3"], r"task_params\.perod is not a parameter of task 'cyclical'"),
    (["experiment.cyclical.task_params={perod: 2}"], r"task_params\.perod is not a parameter of task 'cyclical'"),
    (["experiment.cyclical={task: posture}", "experiment.cyclical.task_params.perod=2"],
     r"task_params\.perod is not a parameter of task 'posture'; allowed: \['phases'\]"),
])
def test_a_key_conf_does_not_have_is_told_from_a_typo(overrides, message):
    with pytest.raises(ConfigError, match=message):
        g2p.config.load(["preset=quick", *overrides])


@pytest.mark.parametrize("overrides", [["seed=7"], ["preset=quick", "seed=-3"], ["preset=quick", "map.hidden=8", "seed=0"],
                                       ["seed=5", "preset=quick"], ["seed=007"]])
def test_a_seed_applied_to_a_cached_composition_equals_hydras(overrides):
    # A last `seed=<int>` is applied to the others' composition (composed once per process);
    # it must be exactly what Hydra composes, interpolations of ${seed} included.
    fast = g2p.config.to_dict(g2p.config.compose_config(overrides))
    assert fast == g2p.config.to_dict(g2p.config._compose(list(overrides), g2p.config.CONF_DIR))
    if overrides[-1] == "seed=-3":
        assert fast["seed"] == -3 and fast["stats"]["bootstrap_seed"] == -3 and fast["report"]["bootstrap"]["seed"] == -3


def test_a_changed_conf_file_is_composed_again(tmp_path):
    import shutil

    conf = tmp_path / "conf"
    shutil.copytree(g2p.config.CONF_DIR, conf)
    assert g2p.config.load(["seed=3"], conf_dir=conf)["map"]["hidden"] == 15
    mlp = conf / "map" / "mlp.yaml"
    mlp.write_text(mlp.read_text().replace("hidden: 15", "hidden: 9"))
    assert g2p.config.load(["seed=3"], conf_dir=conf)["map"]["hidden"] == 9


def test_conf_files_hydra_would_ignore_or_misread_are_refused_by_name(tmp_path):
    """A conf_dir is read as Hydra reads it: a .yml file (ignored by Hydra), a file name a mounted
    group cannot take as a key, a file that is not UTF-8 or that cannot be read are refused
    naming the file, before composing; an empty conf_dir is refused, not taken for conf/."""
    import shutil

    conf = tmp_path / "conf"
    shutil.copytree(g2p.config.CONF_DIR, conf)
    exp = conf / "experiment"
    src = (exp / "cyclical.yaml").read_bytes()
    cases = [("other.yml", src, r"other\.yml: Hydra reads \.yaml files only.*rename it experiment/other\.yaml"),
             ("my exp.yaml", src, r"'my exp' becomes the config key experiment\.my exp.*e\.g\. my_exp\.yaml"),
             ("a.b.yaml", src, r"'a\.b' becomes the config key experiment\.a\.b"),
             ("latin.yaml", b"title: caf\xe9\n", r"latin\.yaml: byte 10 is not UTF-8.*allowed: YAML in UTF-8")]
    for name, body, message in cases:
        (exp / name).write_bytes(body)
        try:
            with pytest.raises(ConfigError, match=r"^conf file .*" + message):
                g2p.config.load([], conf_dir=conf)
        finally:
            (exp / name).unlink()
    (conf / "preset" / "listy.yaml").write_text("- a\n- b\n")
    with pytest.raises(ConfigError, match=r"^conf file .*listy\.yaml: a preset holds a list; allowed: a mapping"):
        g2p.config.load(["preset=listy"], conf_dir=conf)
    (conf / "preset" / "listy.yaml").unlink()
    (exp / "loop.yaml").symlink_to("loop.yaml")
    with pytest.raises(ConfigError, match=r"^conf file .*loop\.yaml: cannot be read \(Too many levels of symbolic links\)"):
        g2p.config.load([], conf_dir=conf)
    (exp / "loop.yaml").unlink()
    assert sorted(g2p.config.load(["preset=quick"], conf_dir=conf)["experiment"]) == sorted(
        g2p.config.load(["preset=quick"])["experiment"])  # the copy itself is fine
    for empty in ("", "  "):
        with pytest.raises(ConfigError, match=r"^conf_dir '\s*' is empty; allowed: a directory holding a config\.yaml"):
            g2p.config.load([], conf_dir=empty)


@pytest.mark.parametrize("override, message", [
    ("seed=nan", r"^config key seed: nan is not allowed"),  # not the stats key that interpolates it
    ("seed=1e400", r"^config key seed: inf is not allowed"),
])
def test_a_non_finite_value_is_named_where_it_was_written(override, message):
    with pytest.raises(ConfigError, match=message):
        g2p.config.load(["preset=quick", override])


def test_an_overrides_list_snakemake_could_not_parse_is_told_apart():
    with pytest.raises(ConfigError, match=r"'\[\"preset=quick' is not a readable list \(a quote or a bracket missing\?\)"):
        g2p.config.load('["preset=quick')
    with pytest.raises(ConfigError, match=r"'preset=quick' is not a list; allowed: a JSON list"):
        g2p.config.load("preset=quick")


def test_a_task_key_of_the_wrong_type_lists_the_registered_tasks():
    with pytest.raises(ConfigError, match=r"^config key demo\.task: 10 is not of type 'string' .*demo\.task is a "
                                          r"registered task \(registered: \['cyclical', 'point_to_point', 'posture'"):
        g2p.config.load(["preset=quick", "demo.task=10"])


def test_a_conf_dir_without_a_group_names_it_and_where_it_goes(tmp_path):
    """A conf/ of one's own copied before a group existed (conf/resources, say): the missing key is
    named, with what it is and where the repository's conf/ has it, not the root's description."""
    import shutil

    conf = tmp_path / "conf"
    shutil.copytree(g2p.config.CONF_DIR, conf)
    shutil.rmtree(conf / "resources")
    (conf / "config.yaml").write_text("\n".join(ln for ln in (conf / "config.yaml").read_text().splitlines()
                                                if not ln.strip().startswith("- resources:")) + "\n")
    with pytest.raises(ConfigError) as err:
        g2p.config.load([], conf_dir=conf)
    assert str(err.value).startswith("config key resources is missing; allowed: a value for it (resources is what each "
                                     "rule's jobs ask their executor for"), err.value
    assert "it is a config group: conf/resources/default.yaml, listed as `- resources: default`" in str(err.value)
