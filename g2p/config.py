"""Compose and validate the configuration in conf/ (Hydra compose API + a JSON schema).

`load(overrides)` is the one entry point: the Snakefile, the CLI and the tests call it.
Experiments (conf/experiment/*.yaml) and tasks (conf/task/*.yaml) are discovered, so a new
task is one registered trajectory function plus one config file. A bad value fails here,
naming the key and what is allowed, before any simulation starts.
"""

from __future__ import annotations

import copy
import hashlib
import json
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from omegaconf import DictConfig

# Hydra and OmegaConf are imported where a config is composed, not here: a pipeline job gets its
# config as a plain dict, and importing Hydra costs it a third of a second.

ROOT = Path(__file__).resolve().parents[1]
CONF_DIR = ROOT / "conf"
SCHEMA = ROOT / "workflow" / "schemas" / "config.schema.yaml"


class ConfigError(ValueError):
    """A config value is not allowed; the message names the key and the allowed values."""


def _override_list(overrides: Any) -> list[str]:
    """The overrides as a list of strings (Snakemake passes `--config overrides=...` through as parsed)."""
    if isinstance(overrides, (str, bytes)) or not isinstance(overrides, Iterable) or isinstance(overrides, Mapping):
        # Snakemake hands over text it could not parse as YAML/JSON as it is: a missing quote or bracket
        why = ("is not a readable list (a quote or a bracket missing?)" if isinstance(overrides, str)
               and overrides.lstrip().startswith("[") else "is not a list")
        raise ConfigError(f"config key overrides: {overrides!r} {why}; allowed: a JSON list of Hydra "
                          f"overrides, e.g. --config overrides='[\"preset=quick\", \"seed=7\"]'")
    out = list(overrides)
    bad = [o for o in out if not isinstance(o, str)]
    if bad:
        raise ConfigError(f"config key overrides: {bad[0]!r} is not a string; allowed: strings such as \"seed=7\"")
    first: dict[str, str] = {}
    for o in out:  # Hydra would let the last of two silently win
        key = o.split("=", 1)[0].lstrip("+~")
        if key in first:
            raise ConfigError(f"config key overrides: {key!r} is given twice ({first[key]!r}, then {o!r}); "
                              "allowed: each key once")
        first[key] = o
        twice = _key_given_twice(o)
        if twice is not None:
            raise ConfigError(f"config key {key}: the override {o!r} gives the mapping key {twice!r} twice; "
                              "allowed: each key once in a mapping (Hydra would keep the last)")
    return out


def _key_given_twice(override: str) -> Any:
    """A key given twice in one `{...}` mapping of `override`'s value (which Hydra's parser would
    merge, the last winning), read from Hydra's own parse tree; None if none is, or if the override
    does not parse (Hydra's own error then says why)."""
    if "{" not in override:
        return None
    from antlr4 import CommonTokenStream, InputStream
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.core.override_parser.overrides_visitor import HydraErrorListener, HydraOverrideVisitor
    from hydra.errors import HydraException
    from hydra.grammar.gen.OverrideLexer import OverrideLexer
    from hydra.grammar.gen.OverrideParser import OverrideParser

    listener = HydraErrorListener()
    lexer = OverrideLexer(InputStream(override))
    parser = OverrideParser(CommonTokenStream(lexer))
    for part in (lexer, parser):
        part.removeErrorListeners()
        part.addErrorListener(listener)
    try:
        stack = [parser.override()]
    except HydraException:
        return None
    visitor = HydraOverrideVisitor(OverridesParser.create().functions)
    while stack:
        node = stack.pop()
        if isinstance(node, OverrideParser.DictContainerContext):
            keys = [visitor.visitDictKey(pair.getChild(0)) for pair in node.getChildren()
                    if isinstance(pair, OverrideParser.DictKeyValuePairContext)]
            twice = [k for k in keys if keys.count(k) > 1]
            if twice:
                return twice[0]
        stack.extend(getattr(node, "children", None) or [])
    return None


# The keys of Snakemake's own config (`--config KEY=VALUE`) the workflow reads; every parameter
# is a Hydra override in `overrides`. MEMBER_KEY marks a seed's module (g2p.report.robustness).
MEMBER_KEY = "robustness_member"
SNAKEMAKE_KEYS = ("overrides", "conf_dir", MEMBER_KEY)


def check_snakemake_config(config: Mapping[str, Any], argv: Sequence[str] = ()) -> None:
    """Refuse a Snakemake config key the workflow does not read (a typo or a parameter given as
    `--config seed=7` would otherwise be ignored without a word), and one given twice on the
    command line `argv` (Snakemake keeps the last: `overrides=[...]` twice would drop the first list)."""
    for key in SNAKEMAKE_KEYS:
        given = [a for a in argv if isinstance(a, str) and a.startswith(f"{key}=")]
        if len(given) > 1:
            raise ConfigError(f"snakemake --config key {key} is given {len(given)} times ({', '.join(given)}); "
                              f"Snakemake keeps only the last. Allowed: one {key}=..., e.g. "
                              f"--config overrides='[\"preset=quick\", \"seed=3\"]'")
    unknown = sorted(str(k) for k in config if k not in SNAKEMAKE_KEYS)
    if unknown:
        hint = "; ".join(f"{k}={config[k]!r}" for k in unknown)
        raise ConfigError(f"snakemake --config key(s) {hint} are not read by this workflow; allowed keys: "
                          f"{list(SNAKEMAKE_KEYS[:2])}. Parameters are Hydra overrides, e.g. "
                          f"--config overrides='[\"seed=7\", \"preset=quick\"]'")


TASK_PARAMS = re.compile(r"experiment\.([A-Za-z0-9_]+)\.task_params|task\.([A-Za-z0-9_]+)")  # keys holding a task's parameters


def _unknown_key(exc: Exception, task_of: Callable[[str], str | None]) -> ConfigError | None:
    """Hydra's error for an override of a key that is not in the composed config, restated.
    `task_of(experiment)`: the task an experiment runs, to tell a misspelt task parameter (refused
    with the task's parameters) from one that conf/ leaves at the task's default (set it with +)."""
    m = re.search(r"full_key: (\S+)", str(exc.__cause__)) if "To append to your config" in str(exc) else None
    if not m:
        return None
    from g2p.validate import allowed_keys, check_task_params, task_parameters

    key = m.group(1)
    parent, _, leaf = key.rpartition(".")
    allowed = allowed_keys(parent)
    if allowed is not None and leaf not in allowed:
        return ConfigError(f"config key {key} is not a known key; allowed keys of {parent or '<root>'}: {allowed}")
    if allowed is not None:  # a known key under a null (e.g. a sweep left out): set the whole of it
        whole = ", ".join(f"{k}: ..." for k in allowed)
        return ConfigError(f"config key {key}: {parent} is null in conf/, so it has no {leaf}; allowed: set {parent} "
                           f"whole ({parent}={{{whole}}}; the schema says which keys it needs)")
    params = TASK_PARAMS.fullmatch(parent)
    task = params and (params.group(2) or task_of(params.group(1)))
    named = task_parameters(task) if task else None
    if named is not None:
        try:
            check_task_params(task, [leaf], parent)  # a misspelt parameter: the check validation runs
        except ConfigError as exc:
            return exc
    why = f" (a parameter of task {task!r}, left at the task's default)" if named is not None else ""
    return ConfigError(f"config key {key} is not set in conf/{why}; to add it, prefix the override with + (+{key}=...)")


def _discover(group: str, conf_dir: Path) -> list[str]:
    return sorted(p.stem for p in (conf_dir / group).glob("*.yaml"))


# Compositions of this process, by overrides and conf/'s files (path, mtime, size): Hydra takes
# seconds per composition, and a Snakemake invocation loads the config once per seed module.
_COMPOSED: dict[tuple, DictConfig] = {}
_SEED = re.compile(r"seed=(-?(?:0|[1-9][0-9]*))")


# A file of a mounted group (conf/experiment/NAME.yaml, task/, preset/) becomes config key NAME.
_GROUP_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
MOUNTED_GROUPS = ("experiment", "task", "preset")


def check_conf_files(conf_dir: Path) -> None:
    """Every file of `conf_dir` that Hydra would read, or a user meant it to, is readable: a `.yml`
    file (Hydra reads `.yaml` only, so it would be ignored without a word), a name a mounted
    group cannot take as a key, a file that is not UTF-8 or cannot be read (a symlink loop,
    permissions) are refused naming the file, before Hydra composes anything."""
    for p in sorted(Path(conf_dir).rglob("*")):
        rel = p.relative_to(conf_dir)
        if p.suffix == ".yml":
            raise ConfigError(f"conf file {p}: Hydra reads .yaml files only, so this one would be ignored; allowed: "
                              f"rename it {rel.with_suffix('.yaml')}")
        if p.suffix != ".yaml":
            continue
        group = rel.parts[0] if len(rel.parts) > 1 else None
        if group in MOUNTED_GROUPS and not _GROUP_NAME.fullmatch(p.stem):
            raise ConfigError(f"conf file {p}: {p.stem!r} becomes the config key {group}.{p.stem}, which must be a "
                              f"name; allowed: letters, digits and _ (not first a digit), e.g. "
                              f"{re.sub(r'[^A-Za-z0-9_]', '_', p.stem)}.yaml")
        try:
            raw = p.read_bytes()
        except OSError as exc:
            raise ConfigError(f"conf file {p}: cannot be read ({exc.strerror or exc}); allowed: a readable "
                              f"YAML file") from None
        try:
            raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ConfigError(f"conf file {p}: byte {exc.start} is not UTF-8 ({raw[max(exc.start - 10, 0):exc.start + 10]!r}); "
                              f"allowed: YAML in UTF-8") from None
        if group == "preset":  # merged at the root: anything but a mapping reads as a key named preset
            import yaml

            try:
                body = yaml.safe_load(raw)
            except yaml.YAMLError as exc:
                raise ConfigError(f"conf file {p}: not readable YAML ({str(exc).splitlines()[0]})") from None
            if body is not None and not isinstance(body, dict):
                raise ConfigError(f"conf file {p}: a preset holds a {type(body).__name__}; allowed: a mapping of the "
                                  f"config keys it sets (as conf/preset/quick.yaml)")


def _conf_signature(conf_dir: Path) -> tuple:
    return tuple((str(p), p.stat().st_mtime_ns, p.stat().st_size) for p in sorted(Path(conf_dir).rglob("*.yaml")))


def compose_config(overrides: Iterable[str] = (), conf_dir: Path = CONF_DIR) -> DictConfig:
    """Compose conf/ with every experiment and task mounted, then the preset, then overrides.

    A last override `seed=<integer>` (how each robustness seed's module differs from the study)
    is applied to the composition of the others, which is composed once per process."""
    from omegaconf import OmegaConf

    overrides = _override_list(overrides)
    seed = _SEED.fullmatch(overrides[-1]) if overrides else None
    key = (tuple(overrides[:-1] if seed else overrides), str(Path(conf_dir).resolve()), _conf_signature(conf_dir))
    if key not in _COMPOSED:
        _COMPOSED[key] = _compose(list(key[0]), conf_dir)
    cfg = copy.deepcopy(_COMPOSED[key])
    if seed:  # as Hydra applies a value override: onto the composed config, before interpolation
        OmegaConf.update(cfg, "seed", int(seed.group(1)))
    return cfg


def _compose(overrides: list[str], conf_dir: Path) -> DictConfig:
    from hydra import compose, initialize_config_dir

    presets = [o.split("=", 1)[1] for o in overrides if o.split("=", 1)[0].lstrip("+") == "preset"]
    rest = [o for o in overrides if o.split("=", 1)[0].lstrip("+") != "preset"]
    known = _discover("preset", conf_dir)
    for p in presets:
        if p not in known:
            raise ConfigError(f"preset={p!r} is unknown; allowed presets: {known}")
    experiments = _discover("experiment", conf_dir)
    for o in rest:
        parts = o.lstrip("+~").split("=", 1)[0].split(".")
        if parts[0] == "experiment" and len(parts) > 1 and parts[1] not in experiments:
            raise ConfigError(f"override {o!r}: experiment {parts[1]!r} is unknown; allowed: {experiments}")
    mounts = [f"+task@task.{n}={n}" for n in _discover("task", conf_dir)]
    mounts += [f"+experiment@experiment.{n}={n}" for n in _discover("experiment", conf_dir)]
    mounts += [f"+preset={p}" for p in presets]
    with initialize_config_dir(config_dir=str(Path(conf_dir).resolve()), version_base="1.3"):
        try:
            cfg = compose("config", overrides=mounts + rest)
        except Exception as exc:  # hydra's own errors name the override
            def task_of(name: str) -> str | None:  # the experiment's task, as the overrides that can set it do
                keep = [o for o in rest if o.lstrip("+~").split("=", 1)[0] in (f"experiment.{name}",
                                                                              f"experiment.{name}.task")]
                try:
                    return str(compose("config", overrides=mounts + keep).experiment[name].task)
                except Exception:
                    return None

            said = " ".join(str(exc).split())  # one line: Hydra's parse errors add a line of its docs' address
            raise _unknown_key(exc, task_of) or ConfigError(f"cannot apply overrides {rest}: {said}") from exc
    return cfg


# What `~KEY` may delete: a whole experiment (the study without it). Every other key is read by
# some stage; deleting it would fail there, long after the config was accepted.
DELETABLE = re.compile(r"experiment\.[A-Za-z0-9_]+")


def _check_deletions(overrides: list[str]) -> None:
    for o in overrides:
        if o.startswith("~"):
            key = o[1:].split("=", 1)[0]
            if not DELETABLE.fullmatch(key):
                raise ConfigError(f"config key {key}: cannot be deleted ({o!r}): the workflow reads it; allowed: set "
                                  f"it ({key}=...), or delete a whole experiment (~experiment.NAME)")


def to_dict(cfg: Any) -> dict:
    if isinstance(cfg, dict):
        return cfg
    from omegaconf import OmegaConf

    return OmegaConf.to_container(cfg, resolve=True) if OmegaConf.is_config(cfg) else cfg


def resolved(overrides: Iterable[str] = (), conf_dir: Path | str | None = None) -> dict:
    """conf/ (or `conf_dir`) composed with the overrides and resolved to a plain dict, not yet
    validated (`load` validates it whole; a command reading one section checks only that)."""
    if conf_dir is not None and not str(conf_dir).strip():
        raise ConfigError(f"conf_dir {str(conf_dir)!r} is empty; allowed: a directory holding a config.yaml (a copy "
                          f"of conf/), or no conf_dir for the repository's conf/")
    conf_dir = Path(conf_dir) if conf_dir else CONF_DIR
    if not (conf_dir / "config.yaml").is_file():
        raise ConfigError(f"conf_dir {str(conf_dir)!r} has no config.yaml")
    check_conf_files(conf_dir)
    from omegaconf.errors import OmegaConfBaseException

    _check_deletions(_override_list(overrides))
    try:
        return to_dict(compose_config(overrides, conf_dir))
    except OmegaConfBaseException as exc:  # e.g. an interpolation that cannot be resolved
        key = getattr(exc, "full_key", None) or "?"
        culprits = [o for o in _override_list(overrides) if "${" in o]
        raise ConfigError(f"config key {key}: cannot be resolved ({type(exc).__name__}: "
                          f"{str(exc).splitlines()[0]})" + (f", after the overrides {culprits}" if culprits else "")
                          + "; allowed: a value, or an interpolation of an existing key such as ${seed}") from exc


def load(overrides: Iterable[str] = (), conf_dir: Path | str | None = None) -> dict:
    """The resolved, validated configuration as a plain dict.

    `conf_dir` replaces conf/ (a project of your own with extra experiments); the modules in
    `task_modules` are imported first, so tasks they register are known to the validation. From
    here on the process builds each reference of a task of one's own once (`tasks.keep_built`).
    """
    from g2p import tasks

    cfg = resolved(overrides, conf_dir)
    import_task_modules(cfg)
    tasks.keep_built()
    validate(cfg, deleted=[o.split("=", 1)[0][len("~experiment."):] for o in _override_list(overrides)
                           if o.startswith("~experiment.")])
    return cfg


def import_task_modules(cfg: dict) -> None:
    """Import the modules named in `task_modules` (they register tasks with g2p.tasks.register)."""
    import importlib

    mods = cfg.get("task_modules") or []
    if not isinstance(mods, list) or not all(isinstance(m, str) for m in mods):
        raise ConfigError(f"config key task_modules: {mods!r} is not a list of module names; allowed: a list such as "
                          f"task_modules=[my_tasks]")
    for mod in mods:
        try:
            importlib.import_module(mod)
        except ImportError as exc:
            raise ConfigError(f"config key task_modules: cannot import {mod!r} ({exc}); allowed: importable "
                              f"modules (on PYTHONPATH) that register tasks") from exc
        except Exception as exc:  # the module's own code failed (a name taken twice, a bug): it is the user's
            raise ConfigError(f"config key task_modules: importing {mod!r} failed: {type(exc).__name__}: {exc}") from exc


def config_hash(cfg: Any) -> str:
    """Short stable hash of a (sub)config, for artifact metadata."""
    blob = json.dumps(to_dict(cfg), sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def validate(cfg: dict, deleted: Iterable[str] = ()) -> None:
    """Raise ConfigError for the first bad value (g2p.validate: the closed schema, then semantics);
    `deleted`: the experiments the overrides removed (`~experiment.NAME`)."""
    from g2p import validate as checks

    checks.validate(cfg, deleted)
