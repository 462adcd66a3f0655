"""Compose and validate the configuration in conf/ (Hydra compose API + a JSON schema).

`load(overrides)` is the one entry point: the Snakefile, the CLI and the tests call it.
Experiments (conf/experiment/*.yaml) and tasks (conf/task/*.yaml) are discovered, so a new
task is one registered trajectory function plus one config file. A bad value fails here,
naming the key and what is allowed, before any simulation starts.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import yaml
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig, OmegaConf

ROOT = Path(__file__).resolve().parents[1]
CONF_DIR = ROOT / "conf"
SCHEMA = ROOT / "workflow" / "schemas" / "config.schema.yaml"


class ConfigError(ValueError):
    """A config value is not allowed; the message names the key and the allowed values."""


def _discover(group: str, conf_dir: Path) -> list[str]:
    return sorted(p.stem for p in (conf_dir / group).glob("*.yaml"))


def compose_config(overrides: Iterable[str] = (), conf_dir: Path = CONF_DIR) -> DictConfig:
    """Compose conf/ with every experiment and task mounted, then the preset, then overrides."""
    overrides = list(overrides)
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
            raise ConfigError(f"cannot apply overrides {rest}: {exc}") from exc
    return cfg


def to_dict(cfg: Any) -> dict:
    return OmegaConf.to_container(cfg, resolve=True) if OmegaConf.is_config(cfg) else cfg


def load(overrides: Iterable[str] = (), conf_dir: Path | str | None = None) -> dict:
    """The resolved, validated configuration as a plain dict.

    `conf_dir` replaces conf/ (a project of your own with extra experiments); the modules in
    `task_modules` are imported first, so tasks they register are known to the validation.
    """
    conf_dir = Path(conf_dir) if conf_dir else CONF_DIR
    if not (conf_dir / "config.yaml").is_file():
        raise ConfigError(f"conf_dir {str(conf_dir)!r} has no config.yaml")
    cfg = to_dict(compose_config(overrides, conf_dir))
    import_task_modules(cfg)
    validate(cfg)
    return cfg


def import_task_modules(cfg: dict) -> None:
    """Import the modules named in `task_modules` (they register tasks with g2p.tasks.register)."""
    import importlib

    for mod in cfg.get("task_modules") or []:
        try:
            importlib.import_module(mod)
        except ImportError as exc:
            raise ConfigError(f"config key task_modules: cannot import {mod!r} ({exc})") from exc


def config_hash(cfg: Any) -> str:
    """Short stable hash of a (sub)config, for artifact metadata."""
    blob = json.dumps(to_dict(cfg), sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def _key(path: Iterable[Any]) -> str:
    return ".".join(str(p) for p in path) or "<root>"


def validate(cfg: dict) -> None:
    """Raise ConfigError for the first bad value, naming its key and what is allowed."""
    schema = yaml.safe_load(SCHEMA.read_text())
    errors = sorted(jsonschema.Draft202012Validator(schema).iter_errors(cfg), key=lambda e: list(e.path))
    if errors:
        e = errors[0]
        raise ConfigError(f"config key {_key(e.absolute_path)}: {e.message} (schema: {e.validator} {e.validator_value!r})")
    _semantic_checks(cfg)


def _semantic_checks(cfg: dict) -> None:
    from g2p import tasks
    from g2p.experiments.spec import experiment_runs, kinds

    variants = sorted(cfg["plant"]["variants"])
    if cfg["babbling"]["plant"] not in variants:
        raise ConfigError(f"config key babbling.plant: {cfg['babbling']['plant']!r} is not a plant variant; allowed: {variants}")
    dt = float(cfg["plant"]["timestep"])
    if cfg["babbling"]["duration"] / dt <= cfg["babbling"]["drop_samples"] + 2:
        raise ConfigError(
            f"config key babbling.duration: {cfg['babbling']['duration']} s is too short to keep any sample after "
            f"dropping babbling.drop_samples={cfg['babbling']['drop_samples']} at dt={dt}"
        )
    for name, exp in cfg["experiment"].items():
        where = f"experiment.{name}"
        if exp["kind"] not in kinds():
            raise ConfigError(f"config key {where}.kind: {exp['kind']!r}; allowed: {sorted(kinds())}")
        if exp["plant"] not in variants:
            raise ConfigError(f"config key {where}.plant: {exp['plant']!r} is not a plant variant; allowed: {variants}")
        if exp["task"] not in tasks.names():
            raise ConfigError(f"config key {where}.task: {exp['task']!r} is not a registered task; allowed: {list(tasks.names())}")
        st = exp.get("sample_trial", 0)
        if st >= exp["trials"]:
            raise ConfigError(f"config key {where}.sample_trial: {st} must be below {where}.trials={exp['trials']}")
        # Build every trial's reference once (cheap) so periods, delays and gains are checked
        # against real run lengths before any job starts.
        try:
            for run in experiment_runs(cfg, name, range(exp["trials"]), check_only=True):
                n = run.length
                if run.delay >= n - 1:
                    swept = (exp.get("closed_sweep") or {}).get("param") == "delay"
                    key = f"{where}.closed_sweep.values" if swept else "controller.delay"
                    raise ConfigError(
                        f"config key {key}: delay {run.delay} steps is beyond the run of {n} steps of "
                        f"{where} trial {run.trial} (allowed: 0..{n - 2})"
                    )
                if not (np.all(np.isfinite(run.P)) and np.all(np.isfinite(run.I))):
                    raise ConfigError(f"config key {where}: non-finite gains P={run.P}, I={run.I}")
        except ConfigError:
            raise
        except (ValueError, TypeError, KeyError) as exc:
            raise ConfigError(f"config key {where}: {exc}") from exc
