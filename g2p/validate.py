"""Validation of the resolved config: the closed JSON schema, then what a schema cannot say.

`validate(cfg)` raises `g2p.config.ConfigError` for the first bad value, naming the key the
user wrote and what is allowed. It never builds a built-in task's reference (run lengths come
from the tasks' length functions, g2p.tasks.length) and counts jobs from the sizes alone, so
absurd values (a 1e-9 s timestep, a billion trials, a million learners) are refused at once: a
run longer than one job may hold (`pipeline.max_shard_steps`) or a study of more than
`pipeline.max_jobs` jobs.
"""

from __future__ import annotations

import functools
import inspect
import math
import re
import sys
import types
import typing
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import jsonschema
import numpy as np
import yaml

from g2p import tasks
from g2p.config import CONF_DIR, SCHEMA, ConfigError
from g2p.experiments.spec import closed_conditions, task_params, trial_length


def _finite_everywhere(node: Any, path: tuple = ()) -> None:
    """No NaN or infinity anywhere in the config (YAML and Hydra read .nan, 1e400; JSON schema's
    `number` takes them), checked before the schema so that a sweep's `oneOf` names the value."""
    if isinstance(node, float) and not math.isfinite(node):
        raise ConfigError(f"config key {_key(path)}: {node} is not allowed; allowed: a finite number")
    if isinstance(node, Mapping):
        # a mapping's own values first: `seed=nan` is named as seed, not as a key interpolating it
        for k, v in sorted(node.items(), key=lambda kv: isinstance(kv[1], (Mapping, list, tuple))):
            _finite_everywhere(v, (*path, k))
    elif isinstance(node, (list, tuple)):
        for i, v in enumerate(node):
            _finite_everywhere(v, (*path, i))


# The schema's "integer" is an int (jsonschema also counts 10.0, which would then reach range() and
# array shapes as a float, and give a different config snapshot than 10).
_VALIDATOR = jsonschema.validators.extend(
    jsonschema.Draft202012Validator,
    type_checker=jsonschema.Draft202012Validator.TYPE_CHECKER.redefine(
        "integer", lambda _, v: isinstance(v, int) and not isinstance(v, bool)))


@functools.cache
def schema() -> dict:
    return yaml.safe_load(SCHEMA.read_text())


def _key(path) -> str:
    return ".".join(str(p) for p in path) or "<root>"


def _schema_error(e: jsonschema.ValidationError) -> ConfigError:
    where = _key(e.absolute_path)
    if e.validator == "additionalProperties" and isinstance(e.instance, Mapping):
        allowed = sorted(e.schema.get("properties", {}))
        extra = sorted(set(e.instance) - set(allowed))
        return ConfigError(f"config key {_key([*e.absolute_path, extra[0]])} is not a known key; allowed keys of "
                           f"{where}: {allowed}")
    if e.validator == "required" and isinstance(e.instance, Mapping):  # name the missing key, not its parent
        missing = [k for k in e.validator_value if k not in e.instance][0]
        path = [*e.absolute_path, missing]
        what = _description(path)
        group = (f"; it is a config group: conf/{missing}/default.yaml, listed as `- {missing}: default` in "
                 f"conf/config.yaml's defaults, as the repository's conf/ has it") if not e.absolute_path and (
                     CONF_DIR / missing).is_dir() else ""
        return ConfigError(f"config key {_key(path)} is missing; allowed: a value for it"
                           + (f" ({_key(path)} is {what})" if what else "") + group)
    desc = e.schema.get("description") or _description(e.absolute_path)
    if desc and "registered task" in desc:  # a name that is not a string never reaches the registry's check
        desc += f" (registered: {sorted(tasks.names())}, or a task of your own: README, 'Adding a task')"
    hint = ""
    if (e.validator == "type" and "integer" in np.atleast_1d(e.validator_value) and isinstance(e.instance, float)
            and e.instance.is_integer()):  # 1e6 or 10.0: YAML reads a float
        hint = f"; write it as an integer ({int(e.instance)}), without a decimal point or an exponent"
    return ConfigError(f"config key {where}: {e.message} (schema: {e.validator} {e.validator_value!r})" + hint
                       + (f"; {where} is {desc}" if desc else ""))


def _resolved(node: dict) -> dict:
    """A schema node with its `$ref` followed, and of a null-or-object (trial_sweep, closed_sweep)
    its object."""
    while "$ref" in node:
        node = schema()["$defs"][node["$ref"].rsplit("/", 1)[1]]
    return next((b for b in node.get("oneOf", node.get("anyOf", [])) if "properties" in b), node)


def _schema_at(path: Sequence) -> Any:
    """The schema property at `path` as written (a `$ref` and the description beside it not yet
    followed), None where the schema has none."""
    node: Any = schema()
    for part in path:
        if not isinstance(node, dict):
            return None
        node = _resolved(node)
        props = node.get("properties", {})
        node = props.get(part) if part in props else node.get("additionalProperties")
    return node


def _description(path: Sequence) -> str | None:
    """The description of the schema property at `path`, written beside a `$ref` (an error raised
    inside the referenced definition carries that definition, not the property)."""
    node = _schema_at(path)
    return node.get("description") if isinstance(node, dict) else None


def allowed_keys(dotted: str) -> list[str] | None:
    """The keys the schema allows under `dotted` (e.g. "controller"), or None if it is open."""
    node = _schema_at(dotted.split(".") if dotted else [])
    if not isinstance(node, dict):
        return None
    node = _resolved(node)
    return sorted(node["properties"]) if node.get("additionalProperties") is False else None


def validate(cfg: dict, deleted: Iterable[str] = ()) -> None:
    """Raise ConfigError for the first bad value, naming its key and what is allowed. `deleted`:
    the experiments the overrides removed (`~experiment.NAME`), which other sections may still
    name (their figures, claims and tables are then left out)."""
    _schema_check(cfg, schema())
    _experiment_names(cfg, set(deleted))
    _semantic_checks(cfg)
    _section_checks(cfg)


def validate_section(cfg: dict, name: str) -> None:
    """Raise ConfigError for the first value of section `name` the schema refuses (that section
    alone, for a command that reads nothing else, e.g. `g2p compare` and `stats`)."""
    full = schema()
    _schema_check(cfg[name], {**full["properties"][name], "$defs": full["$defs"]}, (name,))


def _schema_check(node: Any, sub: dict, path: tuple = ()) -> None:
    """The first value of `node` (at `path` in the config) that is not finite or that schema
    `sub` refuses: the first error in the schema's section order (sources such as babbling before
    main_map, which interpolates them), narrowed to its most specific part."""
    _finite_everywhere(node, path)
    first = next(_VALIDATOR(sub).iter_errors(node), None)
    if first is not None:
        first = jsonschema.exceptions.best_match([first])
        first.path.extendleft(reversed(path))
        raise _schema_error(first)


def experiment_refs(cfg: Mapping[str, Any]) -> list[tuple[str, Any]]:
    """(config key, value) of every setting outside `experiment` that names an experiment: the
    figures', the report's claims and side-by-side tables, the statistics' and the recordings'."""
    refs: list[tuple[str, Any]] = []

    def listed(key: str, v: Any, first: bool = False) -> None:
        if isinstance(v, (list, tuple)):
            refs.extend((f"{key}.{i}.0", x[0]) if first and isinstance(x, (list, tuple)) and x else (f"{key}.{i}", x)
                        for i, x in enumerate(v))

    fig = cfg.get("figures") or {}
    refs += [(f"figures.experiments.{f}", n) for f, n in (fig.get("experiments") or {}).items()]
    refs += [(f"figures.sample_runs.{n}", n) for n in (fig.get("sample_runs") or {})]  # keyed by experiment
    for key in ("refinement_curves", "last_refinement_box"):
        listed(f"figures.{key}", fig.get(key))
    across = (fig.get("across_tasks") or {}).get("refinement") or {}
    if "experiment" in across:
        refs.append(("figures.across_tasks.refinement.experiment", across["experiment"]))
    for group in ("across_tasks", "learners"):
        listed(f"figures.{group}.experiments", (fig.get(group) or {}).get("experiments"), first=True)
    rep = cfg.get("report") or {}
    for cid, entry in (rep.get("claims") or {}).items():
        if isinstance(entry, Mapping):
            if "experiment" in entry:
                refs.append((f"report.claims.{cid}.experiment", entry["experiment"]))
            listed(f"report.claims.{cid}.experiments", entry.get("experiments"))
    side = rep.get("side_by_side") or {}
    listed("report.side_by_side.tasks", side.get("tasks"))
    if "cycle_period" in side:
        refs.append(("report.side_by_side.cycle_period", side["cycle_period"]))
    if "experiment" in (cfg.get("stats") or {}):
        refs.append(("stats.experiment", cfg["stats"]["experiment"]))
    sample = (cfg.get("record") or {}).get("sample") or {}
    for key in ("evaluation", "refinement", "summaries"):
        listed(f"record.sample.{key}", sample.get(key))
    return refs


def _experiment_names(cfg: dict, deleted: set[str]) -> None:
    """Every experiment another section names is one of this study's, or one the overrides deleted
    (whose figures, claims and tables are then left out): a misspelt name is refused here, not
    silently dropped from the report after the whole run."""
    exps = cfg["experiment"]
    for key, name in experiment_refs(cfg):
        if not isinstance(name, str) or (name not in exps and name not in deleted):
            gone = f", or one deleted by ~experiment.NAME ({sorted(deleted)})" if deleted else ""
            raise ConfigError(f"config key {key}: {name!r} is not an experiment of this study; allowed: "
                              f"{sorted(exps)}{gone}")


# ------------------------------------------------------------------ tasks and run lengths


def _signature(name: str) -> tuple[set[str], set[str], bool]:
    """(parameters, required parameters, takes **kwargs) of task `name`, rng and dt excluded."""
    sig = inspect.signature(tasks._REGISTRY[name])
    ps = {k: p for k, p in sig.parameters.items() if k not in ("rng", "dt")}
    var = any(p.kind is p.VAR_KEYWORD for p in ps.values())
    named = {k for k, p in ps.items() if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)}
    return named, {k for k in named if ps[k].default is inspect.Parameter.empty}, var


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


_PLURAL = {"a number": "numbers", "an integer": "integers", "a string": "strings", "a mapping": "mappings",
           "a list": "lists", "true or false": "booleans"}


def _kind(hint: Any) -> tuple[Any, str] | None:
    """(test, what it allows) for a task parameter's annotation; None where it says nothing checkable."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is bool:
        return (lambda v: isinstance(v, bool)), "true or false"
    if hint is int:  # as the schema's integers: 5, not 5.0 (a swept integer is made one: spec.task_params)
        return (lambda v: isinstance(v, int) and not isinstance(v, bool)), "an integer"
    if hint is float:
        return _number, "a number"
    if hint is str:
        return (lambda v: isinstance(v, str)), "a string"
    if origin is tuple and args and args[-1] is not Ellipsis:  # tuple[float, int]: that many, each its own
        kinds = [_kind(a) for a in args]
        said = ", ".join(k[1] if k else "any value" for k in kinds)
        return ((lambda v: isinstance(v, list) and len(v) == len(kinds)
                 and all(k is None or k[0](x) for k, x in zip(kinds, v))), f"a list of {len(kinds)} ({said})")
    if hint in (list, tuple) or origin in (list, tuple, Sequence):  # tuple[float, ...] as list[float]
        inner = _kind(args[0]) if args else None
        if inner is None:
            return (lambda v: isinstance(v, list)), "a list"
        return (lambda v: isinstance(v, list) and all(inner[0](x) for x in v)), f"a list of {_PLURAL.get(inner[1], inner[1])}"
    if origin is typing.Literal:
        return (lambda v: any(v == a and type(v) is type(a) for a in args)), f"one of {list(args)}"
    if hint is dict or origin in (dict, Mapping):
        return (lambda v: isinstance(v, dict)), "a mapping"
    if origin in (typing.Union, types.UnionType):
        kinds = [_kind(a) for a in args if a is not type(None)]
        if not kinds or any(k is None for k in kinds):
            return None
        none_ok = type(None) in args
        return ((lambda v: (none_ok and v is None) or any(k[0](v) for k in kinds)),
                " or ".join([k[1] for k in kinds] + (["null"] if none_ok else [])))
    return None


def check_param_types(task: str, params: Mapping[str, Any], key_of, defaults: Mapping[str, Any] | None = None) -> None:
    """Each parameter is what the task function declares (its annotation: `period: float`); an
    unannotated one given beside a numeric default (conf/task/<task>.yaml) must be a number too.
    `key_of(param)`: the config key the user wrote it under."""
    hints = tasks.hints(task)
    for param, value in params.items():
        kind = _kind(hints[param]) if param in hints else None
        if kind is not None:
            if not kind[0](value):
                raise ConfigError(f"config key {key_of(param)}: {value!r} is not {kind[1]} (task {task!r} declares "
                                  f"{param}: {_hint_text(hints[param])}); allowed: {kind[1]}")
        elif param not in hints and defaults and _number(defaults.get(param)) and not _number(value):
            raise ConfigError(f"config key {key_of(param)}: {value!r} is not a number, as its default "
                              f"task.{task}.{param}={defaults[param]!r} is; allowed: a number")


def _hint_text(hint: Any) -> str:
    return hint.__name__ if isinstance(hint, type) else str(hint).replace("typing.", "")


def task_parameters(task: str) -> set[str] | None:
    """The parameters task `task` takes, or None for a task this study lacks or one taking **kwargs."""
    if task not in tasks._REGISTRY:
        return None
    named, _, var = _signature(task)
    return None if var else named


def check_task_params(task: str, keys, where: str, sweep: bool = False) -> None:
    named = task_parameters(task)  # a registered task (checked first); None: it takes **kwargs
    unknown = sorted(set(keys) - named) if named is not None else []
    if unknown:
        key, value = (where, f": {unknown[0]!r}") if sweep else (f"{where}.{unknown[0]}", "")
        raise ConfigError(f"config key {key}{value} is not a parameter of task {task!r}; allowed: {sorted(named)}")


def _where(cfg: dict, name: str, param: str | None, trial: int) -> str:
    """The key a user wrote for `param` of experiment `name` (its sweep, its task_params or the task)."""
    exp = cfg["experiment"][name]
    sweep = exp.get("trial_sweep") or {}
    if param is None:
        return f"experiment.{name}"
    if sweep.get("param") == param:
        # the end of the sweep nearer the trial (the messages name the trial itself)
        return f"experiment.{name}.trial_sweep.{'start' if 2 * trial < int(exp['trials']) - 1 else 'stop'}"
    if param in (exp.get("task_params") or {}):
        return f"experiment.{name}.task_params.{param}"
    return f"task.{exp['task']}.{param}"


def _blame(exc: Exception, params: Mapping) -> str | None:
    """The parameter an error message is about (the first one it names), if any."""
    text = str(exc)
    found = {k: re.search(rf"(?<![\w.]){re.escape(k)}(?![\w])", text) for k in params}  # a whole name, not 'at' in 'that'
    hits = [(m.start(), k) for k, m in found.items() if m]
    if "cycle period" in text:
        hits.append((text.find("cycle period"), "period"))
    return min(hits)[1] if hits else None


def _checked_trials(cfg: dict, name: str) -> list[int]:
    """The trials whose references the config check builds and measures. A built-in task's run
    length and types are monotone along a linear sweep, so its two ends bound every trial; a task of
    one's own promises nothing of the kind (an inner trial may leave the joint range, or fail), so
    every trial."""
    exp = cfg["experiment"][name]
    n = int(exp["trials"])
    return sorted({0, n - 1}) if tasks.builtin(exp["task"]) else list(range(n))


def _draws(cfg: dict, name: str) -> list[int]:
    """The reference draws each trial runs: a new task per refinement draws 1..R (refine.py), else 0."""
    exp = cfg["experiment"][name]
    if exp.get("kind") == "refinement" and exp.get("new_task_each_refinement"):
        return list(range(1, int(exp["refinements"]) + 1))
    return [0]


def _check_sweep_type(cfg: dict, name: str) -> None:
    """A swept integer parameter (e.g. cycles) is an integer on every trial, not only at the ends."""
    exp = cfg["experiment"][name]
    sweep = exp["trial_sweep"]
    hint = tasks.hints(exp["task"]).get(sweep["param"])
    kind = _kind(hint) if hint is not None else None
    if kind is None:
        return
    for trial in range(int(exp["trials"])):
        value = task_params(cfg, name, trial)[sweep["param"]]
        if not kind[0](value):
            raise ConfigError(f"config key experiment.{name}.trial_sweep: trial {trial}'s {sweep['param']} is {value!r}, "
                              f"not {kind[1]} (task {exp['task']!r} declares {sweep['param']}: {_hint_text(hint)}); "
                              f"allowed: start, stop and trials whose every value is {kind[1]}")


def _failure(task: str, trial: int, params: Mapping[str, Any], exc: Exception) -> str:
    """What a task's failure says: a built-in task's own message (it names the parameter), else the
    task, the trial and its parameters with the exception."""
    if tasks.builtin(task) and isinstance(exc, (ValueError, TypeError, KeyError, OverflowError)):
        return str(exc)
    return f"task {task!r} failed on trial {trial} with {dict(params)}: {type(exc).__name__}: {exc}"


def run_length(cfg: dict, name: str, trial: int) -> int:
    """Samples of trial `trial` of experiment `name`; ConfigError names the key at fault."""
    params = task_params(cfg, name, trial)
    try:
        n = trial_length(cfg, name, trial)
    except Exception as exc:  # a task module's code may raise anything: the user's error, not a crash
        raise ConfigError(f"config key {_where(cfg, name, _blame(exc, params), trial)}: "
                          f"{_failure(cfg['experiment'][name]['task'], trial, params, exc)}") from exc
    if n < 2:
        raise ConfigError(f"config key {_where(cfg, name, None, trial)}: trial {trial} has {n} samples; allowed: "
                          f"task parameters giving a run of at least 2 samples")
    return n


# ------------------------------------------------------------------ semantic checks


def _registered_task(cfg: dict, task: Any, registered, where: str, note: str = "") -> None:
    """`task` is registered; else the error says that a task of one's own registers when its module
    is imported (README, "Adding a task")."""
    _one_of(task, registered, where, f"a registered task ({note}a task of your own needs its module in task_modules, "
                                     f"now {list(cfg.get('task_modules') or [])})")


def _one_of(value: Any, allowed, where: str, what: str) -> None:
    if value not in allowed:
        raise ConfigError(f"config key {where}: {value!r} is not {what}; allowed: {sorted(allowed)}")


def _babbling_steps(duration: float, cfg: dict, where: str) -> None:
    dt, drop = float(cfg["plant"]["timestep"]), int(cfg["babbling"]["drop_samples"])
    if round(duration / dt) <= drop + 2:
        raise ConfigError(f"config key {where}: {duration} s is too short to keep any sample after dropping "
                          f"babbling.drop_samples={drop} at dt={dt} (allowed: more than {(drop + 2) * dt:g} s)")
    _run_steps(round(duration / dt), cfg, where, f"{duration:g} s of babbling at dt={dt:g}")


def _run_steps(n: int, cfg: dict, where: str, what: str) -> None:
    """One run (a babbling or a trial) must fit one job: at most pipeline.max_shard_steps steps."""
    cap = int(cfg["pipeline"]["max_shard_steps"])
    if n > cap:
        raise ConfigError(f"config key {where}: {what} is {n:,} physics steps, more than one job holds "
                          f"(pipeline.max_shard_steps={cap:,}, which bounds a job's memory); allowed: a run of at "
                          f"most {cap:,} steps, or a bigger pipeline.max_shard_steps")


def _job_count(cfg: dict) -> None:
    """The study's jobs, counted from the sizes alone (a lower bound: long trials split further),
    before anything enumerates trials or learners: a billion trials answers here, at once."""
    pipe, learners = cfg["pipeline"], int(cfg["main_map"]["learners"])
    cap = int(pipe["max_jobs"])
    ceil = lambda a, b: -(-int(a) // int(b))  # noqa: E731
    groups = ceil(learners, pipe["shard_learners"])
    total = 2 * ceil(learners, pipe["maps_per_job"])  # a babble and a train_map job per group (spec.map_jobs) and inertia
    if total > cap:
        raise ConfigError(f"config key main_map.learners: {learners:,} learners make at least {total:,} babble and train_map jobs "
                          f"(pipeline.maps_per_job={pipe['maps_per_job']}), more than pipeline.max_jobs={cap:,}; "
                          "allowed: fewer learners, a bigger pipeline.maps_per_job, or a bigger pipeline.max_jobs")
    for name, exp in sorted(cfg["experiment"].items()):
        if exp["kind"] == "refinement":
            n = ceil(exp["trials"], pipe["refine_shard_size"])
        else:
            n = groups * ceil(exp["trials"], pipe["shard_size"])
        total += n
        if total > cap:
            key, value = (("main_map.learners", f"{learners:,} learners") if groups > cap else
                          (f"experiment.{name}.trials", f"{exp['trials']:,} trials") if n > cap else
                          ("pipeline.max_jobs", f"{cap:,}"))
            raise ConfigError(f"config key {key}: {value} make the study at least {total:,} jobs (experiment {name} "
                              f"alone {n:,}, with main_map.learners={learners:,}), more than pipeline.max_jobs={cap:,}; "
                              f"allowed: fewer trials or learners, bigger shards (pipeline.shard_size, shard_learners, "
                              f"refine_shard_size, maps_per_job), or a bigger pipeline.max_jobs")


def _semantic_checks(cfg: dict) -> None:
    _job_count(cfg)
    mm = cfg["main_map"]
    top = int(schema()["$defs"]["seed_word"]["maximum"])  # seed keys are SeedSequence words
    if int(mm["seed_key"]) + int(mm["learners"]) - 1 > top:
        raise ConfigError(f"config key main_map.seed_key: {mm['seed_key']} + main_map.learners={mm['learners']} "
                          f"reaches past {top} (learner m's seed key is seed_key + m); allowed: "
                          f"0..{top - int(mm['learners']) + 1}")
    fig = cfg.get("figures") or {}
    if "sample_learner" in fig and int(fig["sample_learner"]) >= int(mm["learners"]):
        raise ConfigError(f"config key figures.sample_learner: {fig['sample_learner']} is not a learner of "
                          f"main_map.learners={mm['learners']}; allowed: 0..{int(mm['learners']) - 1}")
    variants = list(cfg["plant"]["variants"])
    registered = tasks.names()
    for where, plant in (("babbling.plant", cfg["babbling"]["plant"]), ("demo.plant", cfg.get("demo", {}).get("plant")),
                         ("calibration.plant", cfg.get("calibration", {}).get("plant"))):
        if plant is not None:
            _one_of(plant, variants, where, "a plant variant")
    _babbling_steps(float(cfg["babbling"]["duration"]), cfg, "babbling.duration")
    for section in ("demo", "bench"):
        if section in cfg:
            task = cfg[section]["task"]
            _registered_task(cfg, task, registered, f"{section}.task")
            missing = sorted(_signature(task)[1] - set(cfg["task"].get(task) or {}))
            if missing:
                raise ConfigError(f"config key {section}.task: task {task!r} has no defaults for {missing}; "
                                  f"allowed: a task whose conf/task/{task}.yaml sets every parameter")
            _babbling_steps(float(cfg[section]["babbling_duration"]), cfg, f"{section}.babbling_duration")
    for task, defaults in cfg["task"].items():
        _registered_task(cfg, task, registered, f"task.{task}", "conf/task/<name>.yaml names one; ")
        check_task_params(task, defaults, f"task.{task}")
        check_param_types(task, defaults or {}, lambda p, t=task: f"task.{t}.{p}")
    _babbling_steps(float(mm["babbling_duration"]), cfg, "main_map.babbling_duration")
    _plant_checks(cfg)
    _reference_checks(cfg)
    _range_checks(cfg)
    _kernel_check(cfg)
    numbered: dict[int, str] = {}
    taken = sorted({int(e["number"]) for e in cfg["experiment"].values()})
    for name, exp in sorted(cfg["experiment"].items()):
        _check_experiment(cfg, name, exp, variants, registered)
        other = numbered.setdefault(int(exp["number"]), name)
        if other != name:  # the number names the experiment in the report, summary and figure titles
            free = next(n for n in range(1, len(taken) + 2) if n not in taken)
            raise ConfigError(f"config key experiment.{name}.number (and experiment.{other}.number): both are "
                              f"{exp['number']}; allowed: a number no other experiment has (taken: {taken}; "
                              f"{free} is free)")
    _figure_checks(cfg)  # after the experiments': a figure's complaint about one assumes the experiment is sound


def _plant_checks(cfg: dict) -> None:
    """What MuJoCo would refuse in a job: unknown warning names, link inertias no body can have."""
    import mujoco

    plant = cfg["plant"]
    warnings = [w for w in mujoco.mjtWarning.__members__ if w != "mjNWARNING"]
    for i, w in enumerate(plant["divergence_warnings"]):
        _one_of(w, warnings, f"plant.divergence_warnings.{i}", "a MuJoCo warning (mujoco.mjtWarning)")
    for link, spec in (plant.get("published_inertia") or {}).items():
        if not any(float(v) for v in spec["iquat"]):
            raise ConfigError(f"config key plant.published_inertia.{link}.iquat: {spec['iquat']} is no rotation; "
                              f"allowed: a non-zero quaternion (w, x, y, z), e.g. [1, 0, 0, 0]")
        d = sorted(float(v) for v in spec["inertia"])
        if d[0] + d[1] < d[2]:  # the principal moments of a real body satisfy the triangle inequality
            raise ConfigError(f"config key plant.published_inertia.{link}.inertia: {spec['inertia']} has "
                              f"{d[0]:g} + {d[1]:g} < {d[2]:g}; allowed: principal moments A, B, C with A + B >= C "
                              f"for each ordering (MuJoCo refuses others)")
    # Every variant compiled here, as each job will: what MuJoCo refuses is named now, not in a job.
    from g2p.plant.model import build_model

    for variant in plant["variants"]:
        try:
            build_model(variant, plant)
        except ValueError as e:
            raise ConfigError(f"config key plant: MuJoCo cannot compile the leg's {variant!r} variant with this "
                              f"config ({' '.join(str(e).split())}); allowed: values MuJoCo accepts, e.g. conf/plant/leg.yaml's "
                              f"(check the plant keys overridden: masses, inertias, solver_tolerance, variants.*)") from None


def _reference_checks(cfg: dict) -> None:
    """The published per-period curves: one open and one closed value per period, periods rising."""
    for name, curve in ((cfg.get("reference") or {}).get("physical") or {}).items():
        if not (isinstance(curve, dict) and "period" in curve):
            continue
        where = f"reference.physical.{name}"
        periods = [float(v) for v in curve["period"]]
        if not periods or any(b <= a for a, b in zip(periods, periods[1:])):
            raise ConfigError(f"config key {where}.period: {curve['period']}; allowed: a non-empty list of rising periods (s)")
        for loop in ("open", "closed"):
            if loop in curve and len(curve[loop]) != len(periods):
                raise ConfigError(f"config key {where}.{loop}: {len(curve[loop])} values for the {len(periods)} periods "
                                  f"of {where}.period; allowed: one value per period")


def _kernel_check(cfg: dict) -> None:
    """map.kernel fused: the kernel builds here (once per machine; later a cached load)."""
    if cfg["map"]["kernel"] == "fused":
        from g2p import kernel

        try:
            kernel.load(str(cfg["map"]["dtype"]))
        except kernel.KernelUnavailable as e:
            raise ConfigError(f"config key {e}") from None


def _range_checks(cfg: dict) -> None:
    """Every [low, high] task range in a task's defaults or an experiment's task_params: low <= high."""
    places = [(f"task.{t}", p or {}) for t, p in cfg["task"].items()]
    places += [(f"experiment.{n}.task_params", e.get("task_params") or {}) for n, e in cfg["experiment"].items()]
    for where, params in places:
        for key, v in params.items():
            if key.endswith("_range") and isinstance(v, (list, tuple)) and len(v) == 2 and float(v[0]) > float(v[1]):
                raise ConfigError(f"config key {where}.{key}: {list(v)}; allowed: a [low, high] range with "
                                  f"low <= high")


def _figure_checks(cfg: dict) -> None:
    """The figures' settings that only a figure job would trip over: colours and colormaps, the
    experiments each figure draws, the chassis signals of a sample run, the p-value test."""
    from matplotlib import colormaps
    from matplotlib.colors import is_color_like

    from g2p.artifacts import schema as S

    fig = cfg.get("figures")
    if not fig:
        return
    exps = cfg["experiment"]
    for key, c in (fig.get("colors") or {}).items():
        if key.endswith("_cmap"):
            _one_of(c, sorted(colormaps), f"figures.colors.{key}", "a matplotlib colormap name")
        elif not is_color_like(c):
            raise ConfigError(f"config key figures.colors.{key}: {c!r} is not a colour; allowed: any matplotlib "
                              f"colour ('#1f77b4', 'black', '0.3', ...)")
    kinds = {"refinement": sorted(n for n, e in exps.items() if e["kind"] == "refinement"),
             "evaluation": sorted(n for n, e in exps.items() if e["kind"] == "evaluation")}
    need = {"error_vs_period": ("trial_sweep", "period"), "error_vs_delay": ("closed_sweep", "delay"),
            "pi_sensitivity": ("closed_sweep", "gain_exponent")}
    for figure, name in (fig.get("experiments") or {}).items():
        if name not in exps:
            continue  # that experiment is not in this study (deleted): the figure is not made
        if figure in need:
            sweep, param = need[figure]
            if (exps[name].get(sweep) or {}).get("param") != param:
                raise ConfigError(f"config key figures.experiments.{figure}: experiment {name!r} has {sweep} "
                                  f"{exps[name].get(sweep)!r}; allowed: an experiment whose {sweep}.param is {param!r}")
        if figure == "babbling_duration":
            _one_of(name, kinds["refinement"], f"figures.experiments.{figure}", "a refinement experiment")
    for key in ("refinement_curves", "last_refinement_box"):
        for i, name in enumerate(fig.get(key) or []):
            if name in exps:
                _one_of(name, kinds["refinement"], f"figures.{key}.{i}", "a refinement experiment")
    ref = ((fig.get("across_tasks") or {}).get("refinement") or {}).get("experiment")
    if ref in exps:
        _one_of(ref, kinds["refinement"], "figures.across_tasks.refinement.experiment", "a refinement experiment")
    for group in ("across_tasks", "learners"):
        for i, (name, _) in enumerate((fig.get(group) or {}).get("experiments") or []):
            if name in exps:
                _one_of(name, kinds["evaluation"], f"figures.{group}.experiments.{i}", "an evaluation experiment")
    for name, spec in (fig.get("sample_runs") or {}).items():
        for i, c in enumerate(spec.get("chassis") or []):
            _one_of(c, list(S.CHASSIS), f"figures.sample_runs.{name}.chassis.{i}", "a chassis signal")


# The keys only a refinement study reads: on an evaluation experiment they would be ignored.
REFINEMENT_KEYS = ("babbling_durations", "refinements", "new_task_each_refinement", "rows")


def _check_experiment(cfg: dict, name: str, exp: dict, variants, registered) -> None:
    where = f"experiment.{name}"
    if exp.get("kind") == "evaluation":
        extra = [k for k in REFINEMENT_KEYS if k in exp]
        if extra:
            raise ConfigError(f"config key {where}.{extra[0]}: an evaluation experiment reads no {extra}; allowed: "
                              f"those keys on a refinement experiment (kind: refinement) only")
    elif exp.get("kind") == "refinement":
        missing = [k for k in REFINEMENT_KEYS if k not in exp]
        if missing:
            raise ConfigError(f"config key {where}.{missing[0]}: a refinement experiment needs {missing}")
    _one_of(exp["plant"], variants, f"{where}.plant", "a plant variant")
    _registered_task(cfg, exp["task"], registered, f"{where}.task")
    if exp["sample_trial"] >= exp["trials"]:
        raise ConfigError(f"config key {where}.sample_trial: {exp['sample_trial']} must be below "
                          f"{where}.trials={exp['trials']} (allowed: 0..{exp['trials'] - 1})")
    for i, d in enumerate(exp.get("babbling_durations") or []):
        _babbling_steps(float(d), cfg, f"{where}.babbling_durations.{i}")
    check_task_params(exp["task"], exp["task_params"] or {}, f"{where}.task_params")
    sweep = exp["trial_sweep"]
    if sweep:
        check_task_params(exp["task"], [sweep["param"]], f"{where}.trial_sweep.param", sweep=True)
    _, required, _ = _signature(exp["task"])
    missing = sorted(required - set(task_params(cfg, name, 0)))
    if missing:
        raise ConfigError(f"config key {where}.task_params: task {exp['task']!r} needs {missing} (allowed: set them in "
                          f"task.{exp['task']} or {where}.task_params)")
    if sweep:  # first: it names the trial whose swept value is of the wrong kind
        _check_sweep_type(cfg, name)
    for trial in _checked_trials(cfg, name):  # a built-in task's sweep: its ends; its inner values just below
        check_param_types(exp["task"], task_params(cfg, name, trial), lambda p, t=trial: _where(cfg, name, p, t),
                          cfg["task"].get(exp["task"]))
    sw = exp["closed_sweep"]
    swept = f"{where}.closed_sweep.values" if sw else None
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            conds = closed_conditions(cfg, name)
            gains = np.concatenate([np.concatenate([P, I]) for _, _, P, I, _ in conds])
    except OverflowError:
        gains = np.array([np.inf])
    if not np.all(np.isfinite(gains)):
        c = cfg["controller"]
        raise ConfigError(f"config key {swept}: {sw['values']} scales the gains controller.P={c['P']}, "
                          f"controller.I={c['I']} by 2**value beyond the floating-point range; allowed: exponents "
                          f"and gains whose scaled gains stay finite")
    if exp.get("kind") == "refinement" and exp.get("rows") is not None:
        from g2p.experiments.spec import refinement_rows_error

        bad = refinement_rows_error(name, exp["rows"])
        if bad:
            raise ConfigError(bad)
    delay = max(d for *_, d in conds)
    # A built-in task's run lengths are monotone along a linear sweep: its two ends bound every trial.
    for trial in _checked_trials(cfg, name):
        n = run_length(cfg, name, trial)
        _run_steps(n, cfg, where, f"trial {trial}'s run (task {exp['task']}, {task_params(cfg, name, trial)})")
        window = exp.get("hold_window")
        if window is not None and float(window) > n * float(cfg["plant"]["timestep"]):
            raise ConfigError(f"config key {where}.hold_window: {window} s is longer than trial {trial}'s run of "
                              f"{n * float(cfg['plant']['timestep']):g} s; allowed: 0 < hold_window <= the run")
        if delay >= n - 1:
            key = swept if sw and sw["param"] == "delay" else "controller.delay"
            raise ConfigError(f"config key {key}: delay {delay} steps is beyond the run of {n} steps of {where} "
                              f"trial {trial} (allowed: 0..{n - 2})")
    _check_extent(cfg, name)


def _check_extent(cfg: dict, name: str) -> None:
    """The desired angles of every trial lie within the joint ranges of the experiment's plant: a
    reference the leg cannot reach measures the joint stop, not the controller. From the task's
    `extent` for each trial (trials differ only by the sweep); a task that registered none has
    the reference of every trial built and measured, and of every draw of a study that draws a new
    task per refinement (a task of one's own may leave the range on any trial)."""
    from g2p.experiments.spec import reference
    from g2p.plant import Leg
    from g2p.plant.model import JOINTS

    exp = cfg["experiment"][name]
    limits = Leg.load(exp["plant"], cfg["plant"]).joint_limits
    arithmetic = tasks.has_extent(exp["task"])
    if arithmetic:  # every trial (they differ only by the sweep)
        trials = range(int(exp["trials"])) if exp["trial_sweep"] else [0]
    else:  # built: every trial, every draw
        trials = _checked_trials(cfg, name)
    draws = [0] if arithmetic else _draws(cfg, name)
    built = []
    for trial, draw in ((t, d) for t in trials for d in draws):
        params = task_params(cfg, name, trial)
        drawn = f" (the task drawn for refinement {draw})" if draw else ""
        try:
            if arithmetic:
                bounds = tasks.extent(exp["task"], **params)
            else:  # measured on the built reference: blamed on the experiment
                q = reference(cfg, name, trial, draw)[0][:, [0, 3]]
        except Exception as exc:  # as in run_length
            raise ConfigError(f"config key {_where(cfg, name, _blame(exc, params), trial)}: "
                              f"{_failure(exp['task'], trial, params, exc)}{drawn}") from exc
        if not arithmetic:
            if draw == draws[0] and trial in (trials[0], trials[-1]):  # the rng check below
                built.append(q)
            if draw:  # draw 0's length is the trial's own, checked with run_length
                _run_steps(len(q), cfg, f"experiment.{name}", f"trial {trial}{drawn}'s run (task {exp['task']}, {params})")
            bounds = [(None, j, float(q[:, j].min()), float(q[:, j].max())) for j in range(len(JOINTS))]
        for param, j, low, high in bounds:
            lo, hi = limits[j]
            if low < lo or high > hi:
                head = None if param is None else param.split(".")[0]
                key = _where(cfg, name, head, trial) + ("" if param is None else param[len(head):])
                raise ConfigError(f"config key {key}: experiment {name} trial {trial}{drawn} asks the {JOINTS[j]} for "
                                  f"desired angles in [{low + 0.0:.6g}, {high + 0.0:.6g}] rad, beyond its joint range "
                                  f"[{lo:.6g}, {hi:.6g}] rad on plant {exp['plant']}; allowed: task parameters whose "
                                  f"desired angles stay within [{lo:.6g}, {hi:.6g}]")
    if len(built) == 2 and not exp["trial_sweep"] and not tasks.builtin(exp["task"]) and np.array_equal(*built):
        n = int(exp["trials"])
        _warn(f"experiment {name}: task {exp['task']!r} gave trials 0 and {n - 1} the same reference, so it draws "
              f"nothing from its rng and the {n} trials repeat one task (their interval counts it {n} times); draw "
              f"each trial's task from rng, or set experiment.{name}.trials=1 (README, \"Adding a task\")")


_WARNED: set[str] = set()  # a config is validated more than once per process (Snakefile, report): say it once


def _warn(text: str) -> None:
    if text not in _WARNED:
        _WARNED.add(text)
        print(f"g2p warning: {text}", file=sys.stderr)


def _section_checks(cfg: dict) -> None:
    """Each section's own settings (their modules own those rules; imported here lazily)."""
    if "stats" in cfg:  # first: the report's claims name its pairs and tests
        _stats_checks(cfg)
    if "report" in cfg:
        from g2p.report.settings import load_settings

        load_settings(cfg)
    if "record" in cfg:
        from g2p.record.settings import RecordError, region, sample_set

        try:
            sample_set(cfg)
            region(cfg)
        except RecordError as exc:
            raise ConfigError(str(exc)) from exc


def _stats_checks(cfg: dict) -> None:
    from g2p.analysis.stats_settings import load_settings as stats_settings

    st = stats_settings(cfg)
    fig = cfg.get("figures") or {}
    if "p_value_test" in fig:  # here, once stats.tests itself is known sound (a bad test is that key's error)
        _one_of(fig["p_value_test"], cfg["stats"]["tests"], "figures.p_value_test", "one of stats.tests")
    if st.experiment in cfg["experiment"]:  # else deleted by ~experiment.NAME (_experiment_names): no statistics
        # The statistics compare (controller, map) rows at each refinement: a refinement study's.
        studies = sorted(n for n, e in cfg["experiment"].items() if e.get("kind") == "refinement")
        _one_of(st.experiment, studies, "stats.experiment", "a refinement experiment (the pairs compare its rows)")
        rows = {tuple(r) for r in cfg["experiment"][st.experiment]["rows"]}
        for i, pair in enumerate(st.pairs):
            for side, arm in (("a", pair.a), ("b", pair.b)):
                if (arm.controller, arm.map) not in rows:
                    raise ConfigError(f"config key stats.pairs[{i}].{side}: ({arm.controller}, {arm.map}) is not a row of "
                                      f"experiment {st.experiment}; allowed: {sorted(rows)}")
