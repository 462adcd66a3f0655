"""Turn an experiment's config into concrete runs: task reference, plant, controller, gains, learner.

Every trial's task generator is the named stream `task` keyed by the experiment's task source
(its `task_stream` if it names one, shared by every experiment that names it, else the
experiment itself) and the trial, so any shard builds exactly the trials a full run would, and
experiments with one task stream run the same tasks. Evaluation experiments run every trial
under each of `main_map.learners` independently babbled maps (learners x tasks, crossed); a
refinement experiment's trial is its own learner.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, replace

import numpy as np

from g2p import paths, streams, tasks
from g2p.control import CLOSED, OPEN
from g2p.kinematics import kinematics
from g2p.pipeline import job_resources

MAPS = ("ol_map", "cl_map")
# Which run refits which map in a refinement study: each map learns only from its own loop.
TRAINS_ON = {"ol_map": OPEN, "cl_map": CLOSED}


def refinement_rows_error(name: str, rows: Iterable[Iterable[str]]) -> str | None:
    """Why a refinement study's (controller, map) rows cannot run, or None: each map needs the row
    of the loop it learns from (TRAINS_ON)."""
    rows = [tuple(r) for r in rows]
    for ctrl, m in rows:
        if ctrl not in (OPEN, CLOSED) or m not in MAPS:
            return (f"config key experiment.{name}.rows: ({ctrl}, {m}) is not a row; allowed: controllers "
                    f"{[OPEN, CLOSED]}, maps {list(MAPS)}")
    missing = sorted({(TRAINS_ON[m], m) for _, m in rows} - set(rows))
    if missing:
        return (f"config key experiment.{name}.rows: {[list(r) for r in rows]} lacks {[list(r) for r in missing]}; "
                f"allowed: rows that include, for each map, the loop it learns from ({TRAINS_ON})")
    return None


KINDS = ("evaluation", "refinement")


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
    learner: int = 0       # which learner's map runs it (evaluation: 0..M-1; refinement: the trial)

    @property
    def length(self) -> int:
        return int(self.reference.shape[0])


def task_source(cfg: dict, name: str) -> str:
    """The name whose task stream experiment `name` draws from (its `task_stream`, or itself)."""
    exp = cfg["experiment"][name]
    return str(exp.get("task_stream") or f"experiment:{name}")


def trial_rng(cfg: dict, name: str, trial: int, draw: int = 0) -> np.random.Generator:
    """The task generator of trial `trial` of experiment `name` (draw > 0: another task for it)."""
    return streams.cfg_rng(cfg, "task", streams.stream_id(task_source(cfg, name)), trial, draw)


def link_inertia(cfg: dict, name: str | None = None) -> str:
    """The link-inertia option of experiment `name` (its own `link_inertia`, else the plant's)."""
    own = cfg["experiment"][name].get("link_inertia") if name else None
    return str(own or cfg["plant"]["link_inertia"])


def plant_cfg(cfg: dict, inertia: str) -> dict:
    """The plant config with `link_inertia` set to `inertia`."""
    return {**cfg["plant"], "link_inertia": inertia}


def simulation_options(cfg: dict) -> dict:
    """`g2p.simulate.simulate`'s settings from the config, the same for every caller (the pipeline's
    jobs, the demo and the benchmark): what counts as a divergence (MuJoCo's warnings, a hinge past
    its joint range by plant.joint_range_margin), how often it is looked for, the lockstep group."""
    return {"divergence_warnings": cfg["plant"]["divergence_warnings"],
            "check_every": int(cfg["pipeline"]["check_every"]),
            "joint_range_margin": float(cfg["plant"]["joint_range_margin"]),
            "group_size": int(cfg["pipeline"]["lockstep_group"])}


def learners(cfg: dict) -> range:
    """Learner indices of the evaluation experiments (each its own babbled main map)."""
    return range(int(cfg["main_map"]["learners"]))


def map_jobs(cfg: dict) -> list[list[int]]:
    """The learners whose main maps one train_map job fits together: pipeline.maps_per_job at a
    time, in learner order (one batched training; each map bit for bit what it is alone)."""
    return [list(r) for r in _chunks(len(learners(cfg)), int(cfg["pipeline"]["maps_per_job"]))]


def main_seed_key(cfg: dict, learner: int) -> int:
    return int(cfg["main_map"]["seed_key"]) + int(learner)


def main_babbling_path(cfg: dict, learner: int, inertia: str) -> str:
    return paths.babbling(float(cfg["main_map"]["babbling_duration"]), main_seed_key(cfg, learner), inertia)


def main_map_identity(cfg: dict, learner: int, inertia: str) -> dict:
    """What learner `learner`'s main map for plants of link inertia `inertia` is, as its metadata
    says (train_map writes it, from the babbling file it learnt from; evaluate checks it)."""
    return {"seed_key": main_seed_key(cfg, learner), "seed": cfg["seed"], "link_inertia": inertia,
            "babbling_duration": float(cfg["main_map"]["babbling_duration"])}


def main_map_path(cfg: dict, learner: int, inertia: str) -> str:
    return paths.inverse_map(float(cfg["main_map"]["babbling_duration"]), main_seed_key(cfg, learner), inertia)


def sweep_values(exp: dict) -> list[float]:
    """The swept task parameter's value on each trial of experiment `exp` (its trial_sweep: start to
    stop, linearly over the trials)."""
    sweep = exp["trial_sweep"]
    return np.linspace(float(sweep["start"]), float(sweep["stop"]), int(exp["trials"])).tolist()


def task_params(cfg: dict, name: str, trial: int) -> dict:
    """The task parameters of one trial: task defaults <- experiment's task_params <- sweep."""
    exp = cfg["experiment"][name]
    params = dict(cfg.get("task", {}).get(exp["task"]) or {})  # conf/task/<task>.yaml is optional
    params.update(exp.get("task_params") or {})
    sweep = exp.get("trial_sweep")
    if sweep:
        value = sweep_values(exp)[trial]
        if tasks.hints(exp["task"]).get(sweep["param"]) is int and float(value).is_integer():
            value = int(value)  # a swept integer (cycles, n_targets) reaches the task as one
        params[sweep["param"]] = value
    return params


def trial_length(cfg: dict, name: str, trial: int) -> int:
    """Samples of trial `trial` of experiment `name` (g2p.tasks.length: built only for a task
    that registered no length function)."""
    dt = float(cfg["plant"]["timestep"])
    return tasks.length(cfg["experiment"][name]["task"], dt=dt, rng=trial_rng(cfg, name, trial),
                        **task_params(cfg, name, trial))


def reference(cfg: dict, name: str, trial: int, draw: int = 0) -> tuple[np.ndarray, dict]:
    """Desired kinematics (N, 6) of a trial and the task parameters that made it.

    `draw` > 0 draws another task for the same trial (a new task per refinement)."""
    params = task_params(cfg, name, trial)
    dt = float(cfg["plant"]["timestep"])
    q = tasks.load(cfg["experiment"][name]["task"], rng=trial_rng(cfg, name, trial, draw), dt=dt, **params)
    return kinematics(q, dt), params


def job_reference(cfg: dict, name: str, trial: int, draw: int = 0) -> tuple[np.ndarray, dict]:
    """`reference` in a job: a task's failure there (a NaN on a trial the config check did not
    build, say) names the experiment, trial and draw it happened on."""
    try:
        return reference(cfg, name, trial, draw)
    except ValueError as exc:
        where = f"experiment {name} trial {trial}" + (f" (refinement draw {draw})" if draw else "")
        raise ValueError(f"{where}: {exc}") from exc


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


def experiment_runs(cfg: dict, name: str, trials: Iterable[int], learner_ids: Iterable[int] = (0,)) -> Iterator[RunSpec]:
    """Every run of the given trials under each learner: one open loop, then each closed-loop
    condition. A trial's reference is built once and shared by all its learners' runs."""
    exp = cfg["experiment"][name]
    conds = closed_conditions(cfg, name)
    ctrl = cfg["controller"]
    ids = list(learner_ids)
    for trial in trials:
        ref, params = job_reference(cfg, name, trial)
        base = [RunSpec(name, trial, OPEN, "", np.nan, exp["plant"], np.asarray(ctrl["P"], float),
                        np.asarray(ctrl["I"], float), 0, ref, params)]
        base += [RunSpec(name, trial, CLOSED, cond, value, exp["plant"], P, I, delay, ref, params)
                 for cond, value, P, I, delay in conds]
        for m in ids:
            yield from (replace(r, learner=int(m)) for r in base)


def _condition_keys(cfg: dict, name: str) -> dict[tuple, tuple[str, str, float]]:
    """What determines each of experiment `name`'s runs of a trial and learner beyond the task and
    plant: (controller, condition, condition value) by (controller, gains, delay) (open: none)."""
    out = {(OPEN,): (OPEN, "", np.nan)}
    for cond, value, P, I, delay in closed_conditions(cfg, name):
        out.setdefault((CLOSED, tuple(P.tolist()), tuple(I.tolist()), int(delay)), (CLOSED, cond, value))
    return out


def _task_identity(cfg: dict, name: str) -> str | None:
    """What determines experiment `name`'s references, plant and maps, trial by trial (None for a
    refinement study or a trial sweep, whose runs no other experiment repeats)."""
    exp = cfg["experiment"][name]
    if exp["kind"] != "evaluation" or exp.get("trial_sweep"):
        return None
    return json.dumps([task_source(cfg, name), exp["task"], task_params(cfg, name, 0), exp["plant"],
                       link_inertia(cfg, name)], sort_keys=True, default=str)


def borrowed_conditions(cfg: dict, name: str) -> dict[tuple[str, str], tuple[str, str]]:
    """The runs of experiment `name` that another experiment computes: (controller, condition) ->
    (source experiment, its condition), for every trial and learner.

    Two evaluation runs are one computation when their task source, task, task parameters, plant,
    link inertia, trial and learner are equal and so are their controller and (closed loop) gains
    and delay: e.g. experiment 8's open loop and zero delay, and experiment 11's open loop and unit
    gain, are experiment 2's two runs. Each is computed by the lowest-numbered experiment that has
    it for at least as many trials (which then computes and stores it); the others' shards name it
    there (g2p.artifacts.runs reads it back as theirs)."""
    ident = _task_identity(cfg, name)
    if ident is None:
        return {}
    trials = int(cfg["experiment"][name]["trials"])
    number = int(cfg["experiment"][name]["number"])
    others = sorted((int(e["number"]), o) for o, e in cfg["experiment"].items()
                    if o != name and int(e["number"]) < number and int(e["trials"]) >= trials
                    and _task_identity(cfg, o) == ident)
    out = {}
    mine = _condition_keys(cfg, name)
    for _, o in others:
        theirs = _condition_keys(cfg, o)
        for key, (ctrl, cond, _) in mine.items():
            if key in theirs and (ctrl, cond) not in out:
                out[(ctrl, cond)] = (o, theirs[key][1])
    return out


def computed(cfg: dict, name: str, runs: Iterable[RunSpec]) -> list[RunSpec]:
    """The runs experiment `name` simulates itself (the others it shares: `borrowed_conditions`)."""
    borrowed = borrowed_conditions(cfg, name)
    return [r for r in runs if (r.controller, r.condition) not in borrowed]


def source_shards(cfg: dict, name: str, shard: int) -> dict[str, list[int]]:
    """For evaluate shard `shard` of experiment `name`: the shards of each source experiment that
    hold the runs it shares (same learners and trials)."""
    sh = shards(cfg, name)[int(shard)]
    out: dict[str, set[int]] = {}
    for src, _ in borrowed_conditions(cfg, name).values():
        out.setdefault(src, set()).update(shard_of(cfg, src, t, m) for t in sh.trials for m in sh.learners)
    return {src: sorted(v) for src, v in sorted(out.items())}


@dataclass(frozen=True)
class Shard:
    """One job's share of an experiment: these learners on these trials."""

    learners: range
    trials: range


def _chunks(n: int, size: int) -> list[range]:
    return [range(s, min(s + size, n)) for s in range(0, n, size)]


_STEPS_CACHE: dict[str, list[int]] = {}


def trial_steps(cfg: dict, name: str) -> list[int]:
    """Physics steps of each trial of an evaluation experiment (the runs it computes itself, one
    learner), for sizing jobs (cached per config: the workflow asks for shards often)."""
    key = json.dumps([name, cfg["experiment"], cfg.get("task"), cfg["plant"]["timestep"], cfg["seed"],
                      cfg["controller"]], sort_keys=True, default=str)
    if key not in _STEPS_CACHE:
        per_trial = max(1, 1 + len(closed_conditions(cfg, name)) - len(borrowed_conditions(cfg, name)))
        _STEPS_CACHE[key] = [per_trial * trial_length(cfg, name, t)
                             for t in range(int(cfg["experiment"][name]["trials"]))]
    return list(_STEPS_CACHE[key])


def _trial_chunks(steps: list[int], max_trials: int, max_steps: int) -> list[range]:
    """Consecutive trials, at most `max_trials` and (but for a lone trial) `max_steps` per chunk."""
    out, start, total = [], 0, 0
    for t, n in enumerate(steps):
        if t > start and (t - start >= max_trials or total + n > max_steps):
            out.append(range(start, t))
            start, total = t, 0
        total += n
    return out + [range(start, len(steps))]


def shards(cfg: dict, name: str) -> list[Shard]:
    """The jobs of an experiment. Evaluation: learner chunks (`pipeline.shard_learners`) x trial
    chunks (at most `pipeline.shard_size` trials and `pipeline.max_shard_steps` physics steps per
    job, so a job's memory stays bounded whatever its runs); refinement: trial chunks, each trial
    its own learner."""
    exp = cfg["experiment"][name]
    pipe = cfg["pipeline"]
    if exp["kind"] == "refinement":
        return [Shard(t, t) for t in _chunks(int(exp["trials"]), int(pipe["refine_shard_size"]))]
    groups = _chunks(len(learners(cfg)), int(pipe["shard_learners"]))
    width = max(len(g) for g in groups)
    trials = _trial_chunks(trial_steps(cfg, name), int(pipe["shard_size"]), int(pipe["max_shard_steps"]) // width)
    return [Shard(g, t) for g in groups for t in trials]


def shard_steps(cfg: dict, name: str, shard: int) -> int:
    """Physics steps evaluate job `shard` of evaluation experiment `name` simulates (its learners x
    its trials' own runs): what its memory grows with."""
    sh = shards(cfg, name)[int(shard)]
    steps = trial_steps(cfg, name)
    return len(sh.learners) * sum(steps[t] for t in sh.trials)


def evaluate_mem_mb(cfg: dict, name: str, shard: int) -> int:
    """The memory an evaluate job asks its executor for (Snakemake's `mem_mb`: a SLURM job's
    `--mem`, the local scheduler's `--resources mem_mb`): `resources.evaluate`'s mem_mb plus its
    MB per million of the job's physics steps, so a bigger `pipeline.max_shard_steps` asks for more."""
    return job_resources(cfg, "evaluate", steps=shard_steps(cfg, name, shard))["mem_mb"]


def shard_of(cfg: dict, name: str, trial: int, learner: int | None = None) -> int:
    """Index of the shard holding `trial` of `learner` (refinement: the trial's own learner)."""
    exp = cfg["experiment"][name]
    if exp["kind"] == "refinement":
        learner = trial
    learner = 0 if learner is None else int(learner)
    for i, sh in enumerate(shards(cfg, name)):
        if int(trial) in sh.trials and learner in sh.learners:
            return i
    raise ValueError(f"trial {trial} of learner {learner} is in no shard of experiment {name} "
                     f"(trials 0..{int(exp['trials']) - 1}, learners 0..{len(learners(cfg)) - 1})")
