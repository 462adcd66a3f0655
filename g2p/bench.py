"""Benchmark: lockstep closed-loop simulation against mujoco.rollout, and batched map training.

Prints, from one run on this machine:
  - us per trial-step of B closed-loop trials in lockstep (map forward + PI law + mj_step),
  - us per step of mujoco.rollout playing the same model open-loop (the physics floor),
  - their ratio, and
  - training throughput (samples/s) for K = 1 and K = 100 maps on N samples each.
Run: `python -m g2p.bench` or `g2p bench [overrides]`.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np
import torch
from mujoco import rollout

from g2p import config, tasks
from g2p.babbling import babble
from g2p.inverse_map import init_maps, train
from g2p.kinematics import kinematics
from g2p.plant import Leg
from g2p.simulate import Trial, simulate


def _best(fn, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def run_bench(overrides: list[str] | None = None) -> dict:
    cfg = config.load(overrides or [])
    bc, b, m, c = cfg["bench"], cfg["babbling"], cfg["map"], cfg["controller"]
    rng = np.random.default_rng([int(cfg["seed"]), 31])
    leg = Leg.load("in_air", cfg["plant"])
    data = babble(leg, rng, duration=float(bc["babbling_duration"]), switch_probability=b["switch_probability"],
                  initial_level=b["initial_level"], drop_samples=b["drop_samples"])
    maps = train(init_maps(1, [rng], m["hidden"], m["dtype"]), [(data.kinematics, data.activations)], [rng], m).maps
    B = int(bc["trials"])
    refs = [kinematics(tasks.load(bc["task"], rng=rng, dt=leg.dt, **cfg["task"][bc["task"]]), leg.dt) for _ in range(B)]
    trials = [Trial(r, leg, "closed", P=c["P"], I=c["I"], delay=c["delay"]) for r in refs]
    n = refs[0].shape[0]
    out = {}
    res = {}

    def lockstep():
        res["r"] = simulate(trials, maps)

    t_lock = _best(lockstep, int(bc["repeats"]))
    steps = res["r"].steps
    out["lockstep_us_per_trial_step"] = t_lock / steps * 1e6
    # Baseline: mujoco.rollout of the same model, same number of trials and steps, with the
    # activations the closed loop actually applied (so the solver sees the same motions).
    ctrl = np.stack(res["r"].activations)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    d0 = mujoco.MjData(leg.model)
    s0 = np.empty(mujoco.mj_stateSize(leg.model, spec))
    mujoco.mj_getState(leg.model, d0, s0, spec)
    datas = [mujoco.MjData(leg.model) for _ in range(int(bc["rollout_threads"]))]
    state0 = np.tile(s0, (B, 1))

    def base():
        rollout.rollout(leg.model, datas, state0, ctrl)

    t_roll = _best(base, int(bc["repeats"]))
    out["rollout_us_per_step"] = t_roll / (B * n) * 1e6
    out["ratio"] = out["lockstep_us_per_trial_step"] / out["rollout_us_per_step"]
    print(f"closed loop, {B} trials x {n} steps in lockstep: {out['lockstep_us_per_trial_step']:.2f} us per trial-step")
    print(f"mujoco.rollout ({bc['rollout_threads']} thread), same model, open loop: {out['rollout_us_per_step']:.2f} us per step")
    print(f"ratio lockstep / rollout: {out['ratio']:.2f}  (physics {res['r'].timing['physics']:.2f} s, "
          f"control {res['r'].timing['control']:.2f} s of the last lockstep run)")

    N = int(bc["train_samples"])
    x = rng.normal(size=(N, 6)) * data.kinematics.std(0) + data.kinematics.mean(0)
    y = rng.uniform(0, 1, size=(N, 3))
    tcfg = dict(m, max_epochs=int(bc["train_epochs"]), tol=-np.inf)  # fixed epoch count: no early stop
    for K in bc["train_maps"]:
        K = int(K)
        bank = init_maps(K, [np.random.default_rng([int(cfg["seed"]), k]) for k in range(K)], m["hidden"], m["dtype"])
        t0 = time.perf_counter()
        r = train(bank, [(x, y)] * K, [np.random.default_rng(k) for k in range(K)], tcfg)
        el = time.perf_counter() - t0
        thr = K * N * int(r.epochs.max()) / el
        out[f"train_K{K}_samples_per_s"] = thr
        print(f"training K={K:>3} maps x {N} samples, {int(r.epochs.max())} epochs: {el:.2f} s, "
              f"{thr:,.0f} samples/s ({el / r.iterations * 1e3:.2f} ms per batched minibatch step, "
              f"torch threads {torch.get_num_threads()})")
    return out


if __name__ == "__main__":
    run_bench()
