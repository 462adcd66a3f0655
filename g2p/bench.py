"""Benchmark: the lockstep closed loop, batched map training and a whole evaluation, each
against a baseline measured in the same run on this machine.

Prints:
  - us per trial-step of B closed-loop trials in lockstep (map forward + PI law + mj_step), against
    us per step of mujoco.rollout playing the same model open-loop (the physics floor), and their ratio;
  - training of K maps (each config `bench.train_maps`) on N samples each: ms per batched minibatch
    step and GFLOP/s by the FLOP count of the MLP's matmuls, against a plain torch.mm of one map's
    whole epoch (N x (6 + 1) @ (6 + 1) x H, the same inner shapes as one big matrix) on the same machine,
    with the configured `map.kernel` and the other one side by side (their time ratio);
  - evaluation end to end: `run_evaluate` of experiment `bench.task`'s first `bench.trials` trials
    (every run, map loading and the Parquet log included), us per step against the rollout's.
Run: `python -m g2p.bench [overrides]` or `g2p bench [overrides]`. Timings are best of `bench.repeats`.
"""

from __future__ import annotations

import contextlib
import io
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
import pyarrow.parquet as pq
import torch
from mujoco import rollout

from g2p import config, tasks
from g2p.babbling import babble
from g2p.experiments.spec import link_inertia, main_map_identity, plant_cfg, simulation_options, task_params
from g2p.inverse_map import N_IN, N_OUT, init_maps
from g2p.kernel import KERNELS, KernelUnavailable
from g2p.kernel import load as kernel_load
from g2p.kinematics import kinematics
from g2p.plant import Leg
from g2p.simulate import Trial, simulate
from g2p.streams import cfg_rng
from g2p.training import train


def _best(fn, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def train_flops(hidden: int) -> int:
    """Multiply-add FLOPs per sample and map of one training step: the forward pass (layer 1 with
    its bias row, layer 2 with its bias row) and the three backward matmuls (delta of layer 1,
    both weight gradients)."""
    fwd = 2 * ((N_IN + 1) * hidden + (hidden + 1) * N_OUT)
    return fwd + 2 * (hidden * N_OUT) + fwd


def _lockstep(cfg: dict, bc: dict, name: str, leg: Leg, maps, rng, out: dict) -> None:
    c = cfg["controller"]
    B = int(bc["trials"])
    # experiment `name`'s task with its trial 0's parameters, B draws (one length)
    task, params = cfg["experiment"][name]["task"], task_params(cfg, name, 0)
    refs = [kinematics(tasks.load(task, rng=rng, dt=leg.dt, **params), leg.dt) for _ in range(B)]
    trials = [Trial(r, leg, "closed", P=c["P"], I=c["I"], delay=c["delay"]) for r in refs]
    n = refs[0].shape[0]
    res = {}

    def lockstep():
        res["r"] = simulate(trials, maps, **simulation_options(cfg))  # as the pipeline's jobs call it

    t_lock = _best(lockstep, int(bc["repeats"]))
    out["lockstep_us_per_trial_step"] = t_lock / res["r"].steps * 1e6
    # Baseline: mujoco.rollout of the same model, same number of trials and steps, with the
    # activations the closed loop actually applied (so the solver sees the same motions).
    ctrl = np.stack(res["r"].activations)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    d0 = mujoco.MjData(leg.model)
    s0 = np.empty(mujoco.mj_stateSize(leg.model, spec))
    mujoco.mj_getState(leg.model, d0, s0, spec)
    datas = [mujoco.MjData(leg.model) for _ in range(int(bc["rollout_threads"]))]
    state0 = np.tile(s0, (B, 1))
    t_roll = _best(lambda: rollout.rollout(leg.model, datas, state0, ctrl), int(bc["repeats"]))
    out["rollout_us_per_step"] = t_roll / (B * n) * 1e6
    out["ratio"] = out["lockstep_us_per_trial_step"] / out["rollout_us_per_step"]
    print(f"closed loop, {B} trials x {n} steps in lockstep: {out['lockstep_us_per_trial_step']:.2f} us per trial-step")
    print(f"mujoco.rollout ({bc['rollout_threads']} thread), same model, open loop: {out['rollout_us_per_step']:.2f} us per step")
    print(f"ratio lockstep / rollout: {out['ratio']:.2f}  (physics {res['r'].timing['physics']:.2f} s, "
          f"control {res['r'].timing['control']:.2f} s of the last lockstep run)")


def _timed_fit(cfg: dict, bank, datasets, tcfg: dict, repeats: int):
    """Best-of-`repeats` wall time of one training of `bank`, and that training's result."""
    res = {}

    def fit():
        res["r"] = train(bank, datasets, [cfg_rng(cfg, "bench_map", 1, k) for k in range(bank.k)], tcfg)

    return _best(fit, repeats), res["r"]


def _training(cfg: dict, bc: dict, data, rng, out: dict) -> None:
    m = cfg["map"]
    N, H = int(bc["train_samples"]), int(m["hidden"])
    x = rng.normal(size=(N, N_IN)) * data.kinematics.std(0) + data.kinematics.mean(0)
    y = rng.uniform(0, 1, size=(N, N_OUT))
    dtype = getattr(torch, str(m["dtype"]))
    a = torch.from_numpy(rng.normal(size=(N, N_IN + 1))).to(dtype)
    w = torch.from_numpy(rng.normal(size=(N_IN + 1, H))).to(dtype)
    t_mm = _best(lambda: torch.mm(a, w), int(bc["repeats"]))
    peak = 2 * N * (N_IN + 1) * H / t_mm / 1e9
    out["mm_gflops"] = peak
    print(f"baseline torch.mm ({N} x {N_IN + 1}) @ ({N_IN + 1} x {H}), {m['dtype']}: {peak:.1f} GFLOP/s "
          f"(torch threads {torch.get_num_threads()})")
    # Both kernels on the same data, the configured one (map.kernel) first; the fused one only where
    # it builds (with map.kernel=torch a machine without a C compiler still benches torch).
    kernels = [str(m["kernel"]), *(k for k in KERNELS if k != str(m["kernel"]))]
    if kernels[0] == "torch":
        try:
            kernel_load(str(m["dtype"]))
        except KernelUnavailable as e:
            print(f"training: kernel fused not benched: {e}")
            kernels = ["torch"]
    for K in (int(k) for k in bc["train_maps"]):
        bank = init_maps(K, [cfg_rng(cfg, "bench_map", 0, k) for k in range(K)], H, m["dtype"])
        times = {}
        for kern in kernels:
            tcfg = dict(m, max_epochs=int(bc["train_epochs"]), tol=-np.inf, kernel=kern)  # fixed epoch count: no early stop
            el, res = _timed_fit(cfg, bank, [(x, y)] * K, tcfg, int(bc["repeats"]))
            times[kern] = el
            epochs = int(res.epochs.max())
            gflops = K * N * epochs * train_flops(H) / el / 1e9
            out[f"train_K{K}_gflops" if kern == kernels[0] else f"train_K{K}_{kern}_gflops"] = gflops
            print(f"training K={K:>3} maps x {N} samples, {epochs} epochs, kernel {kern}: {el:.2f} s, "
                  f"{el / res.iterations * 1e3:.2f} ms per batched minibatch step, {gflops:.2f} GFLOP/s "
                  f"({gflops / peak:.0%} of the baseline mm), {el / (K * N * epochs) * 1e9:.0f} ns per sample")
        if len(times) < 2:
            continue
        out[f"train_K{K}_fused_speedup"] = times["torch"] / times["fused"]
        print(f"training K={K:>3}: kernel fused {times['torch'] / times['fused']:.2f} x the speed of kernel torch "
              f"(the config's map.kernel: {kernels[0]})")


def _evaluation(cfg: dict, bc: dict, name: str, maps, out: dict) -> None:
    from g2p.experiments.evaluate import run_evaluate

    trials = list(range(int(bc["trials"])))
    with tempfile.TemporaryDirectory() as tmp:
        path = maps.save(Path(tmp) / "map.safetensors")
        log = Path(tmp) / "runs.parquet"
        # The job's own log lines (its `[rollout]` price for the report) are not the bench's output.
        with contextlib.redirect_stdout(io.StringIO()):
            el = _best(lambda: run_evaluate(cfg, name, [0], trials, [path], log), int(bc["repeats"]))
        steps = int(pq.read_metadata(log).metadata[b"g2p.physics_steps"])
    out["evaluate_us_per_step"] = el / steps * 1e6
    print(f"evaluate {name}, {len(trials)} trials ({steps} steps, log written): {out['evaluate_us_per_step']:.2f} us per step "
          f"end to end, {out['evaluate_us_per_step'] / out['rollout_us_per_step']:.2f} x rollout")


def _bench_experiment(cfg: dict) -> str:
    """bench.task, which the evaluation benchmark runs as the experiment of that name."""
    name = str(cfg["bench"]["task"])
    if name not in cfg["experiment"]:
        raise config.ConfigError(f"config key bench.task: {name!r} must also name an experiment for the evaluation "
                                 f"benchmark; allowed: {sorted(cfg['experiment'])}")
    return name


def run_bench(overrides: list[str] | None = None) -> dict:
    cfg = config.load(overrides or [])
    name = _bench_experiment(cfg)  # before any benchmark runs
    bc, b, m = cfg["bench"], cfg["babbling"], cfg["map"]
    torch.set_num_threads(int(cfg["pipeline"]["torch_threads"]))  # as a pipeline job runs
    # the babbling on the pipeline's babbling plant, the closed loops on the benchmarked experiment's
    inertia = link_inertia(cfg, name)
    bleg = Leg.load(b["plant"], plant_cfg(cfg, inertia))
    leg = Leg.load(cfg["experiment"][name]["plant"], plant_cfg(cfg, inertia))
    data = babble(bleg, cfg_rng(cfg, "bench", 0), duration=float(bc["babbling_duration"]),
                  switch_probability=b["switch_probability"], initial_level=b["initial_level"],
                  drop_samples=b["drop_samples"])
    maps = train(init_maps(1, [cfg_rng(cfg, "bench", 1)], m["hidden"], m["dtype"]), [(data.kinematics, data.activations)],
                 [cfg_rng(cfg, "bench", 2)], m).maps
    # run_evaluate runs it as learner 0 of a study whose main maps babble bench.babbling_duration s,
    # and checks the map file says so (seed key, study seed, link inertia, babbling duration)
    ecfg = {**cfg, "main_map": {**cfg["main_map"], "babbling_duration": float(bc["babbling_duration"])}}
    maps.meta = {"bench": True, **main_map_identity(ecfg, 0, inertia)}
    out: dict = {}
    _lockstep(cfg, bc, name, leg, maps, cfg_rng(cfg, "bench", 3), out)
    _training(cfg, bc, data, cfg_rng(cfg, "bench", 4), out)
    _evaluation(ecfg, bc, name, maps, out)
    return out


if __name__ == "__main__":
    from g2p.cli import main

    sys.exit(main(["bench", *sys.argv[1:]]))
