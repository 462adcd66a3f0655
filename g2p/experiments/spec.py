"""Turn an experiment's config into concrete runs: task reference, plant, controller, gains.

Every trial's generator is seeded from (seed, experiment number, trial), so any shard of an
experiment builds exactly the trials a full run would, whichever job it lands in.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from g2p import tasks
from g2p.kinematics import kinematics

KINDS = ("evaluation", "refinement")
OPEN, CLOSED = "open", "closed"


def kinds() -> tuple[str, ...]:
    return KINDS


@dataclass
class RunSpec:
    """One run of one trial. `condition` names the closed-loop sweep point ("" for none)."""

    experiment: str
    trial: int
    controller: str
    condition: str
    condition_value: float
    plant: str
    P: np.ndarray
    I: np.ndarray
    delay: int
    reference: np.ndarray  # (N, 6) desired kinematics
    task_params: dict

    @property
    def length(self) -> int:
        return int(self.reference.shape[0])


def seed_rng(cfg: dict, *key: int) -> np.random.Generator:
    """The generator keyed by the root seed and integers naming its use (every stage's randomness)."""
    return np.random.default_rng([int(cfg["seed"]), *map(int, key)])


def trial_rng(cfg: dict, name: str, trial: int, stream: int = 0) -> np.random.Generator:
    """The generator of trial `trial` of experiment `name` (stream separates independent uses)."""
    return seed_rng(cfg, cfg["experiment"][name]["number"], trial, stream)


def task_params(cfg: dict, name: str, trial: int) -> dict:
    """The task parameters of one trial: task defaults <- experiment's task_params <- sweep."""
    exp = cfg["experiment"][name]
    params = dict(cfg.get("task", {}).get(exp["task"]) or {})  # conf/task/<task>.yaml is optional
    params.update(exp.get("task_params") or {})
    sweep = exp.get("trial_sweep")
    if sweep:
        values = np.linspace(float(sweep["start"]), float(sweep["stop"]), int(exp["trials"]))
        params[sweep["param"]] = float(values[trial])
    return params


def reference(cfg: dict, name: str, trial: int, stream: int = 0) -> tuple[np.ndarray, dict]:
    """Desired kinematics (N, 6) of a trial and the task parameters that made it.

    `stream` > 0 draws another task for the same trial (a new task per refinement)."""
    params = task_params(cfg, name, trial)
    dt = float(cfg["plant"]["timestep"])
    q = tasks.load(cfg["experiment"][name]["task"], rng=trial_rng(cfg, name, trial, stream), dt=dt, **params)
    return kinematics(q, dt), params


def closed_conditions(cfg: dict, name: str) -> list[tuple[str, float, np.ndarray, np.ndarray, int]]:
    """(condition, value, P, I, delay) of each closed-loop run a trial gets."""
    ctrl = cfg["controller"]
    P, I, delay = np.asarray(ctrl["P"], float), np.asarray(ctrl["I"], float), int(ctrl["delay"])
    for g, key in ((P, "P"), (I, "I")):
        if g.shape != (2,):
            raise ValueError(f"controller.{key} must have 2 values (hip, knee), got {ctrl[key]!r}")
    sweep = cfg["experiment"][name].get("closed_sweep")
    if not sweep:
        return [("", np.nan, P, I, delay)]
    out = []
    for v in sweep["values"]:
        if sweep["param"] == "delay":
            if int(v) != v or v < 0:
                raise ValueError(f"closed_sweep delay values must be integers >= 0, got {v!r}")
            out.append((f"delay={int(v)}", float(v), P, I, int(v)))
        elif sweep["param"] == "gain_exponent":
            s = 2.0 ** float(v)
            out.append((f"gain_exponent={v:g}", float(v), P * s, I * s, delay))
        else:
            raise ValueError(f"closed_sweep.param {sweep['param']!r} unknown; allowed: ['delay', 'gain_exponent']")
    return out


def experiment_runs(cfg: dict, name: str, trials: Iterable[int], check_only: bool = False) -> Iterator[RunSpec]:
    """Every run of the given trials: one open loop, then each closed-loop condition."""
    exp = cfg["experiment"][name]
    conds = closed_conditions(cfg, name)
    for trial in trials:
        ref, params = reference(cfg, name, trial)
        ctrl = cfg["controller"]
        yield RunSpec(name, trial, OPEN, "", np.nan, exp["plant"], np.asarray(ctrl["P"], float),
                      np.asarray(ctrl["I"], float), 0, ref, params)
        for cond, value, P, I, delay in conds:
            yield RunSpec(name, trial, CLOSED, cond, value, exp["plant"], P, I, delay, ref, params)


def shards(cfg: dict, name: str) -> list[range]:
    """Trial ranges of the evaluate jobs of an experiment."""
    exp = cfg["experiment"][name]
    key = "refine_shard_size" if exp["kind"] == "refinement" else "shard_size"
    n, size = int(exp["trials"]), int(cfg["pipeline"][key])
    return [range(s, min(s + size, n)) for s in range(0, n, size)]
