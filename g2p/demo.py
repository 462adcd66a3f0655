"""`g2p demo`: the whole G2P loop in one minute — babble, train, track open- and closed-loop."""

from __future__ import annotations

import time

import numpy as np

from g2p import config, tasks
from g2p.babbling import babble
from g2p.experiments.spec import simulation_options
from g2p.inverse_map import init_maps
from g2p.kinematics import kinematics
from g2p.metrics import rmse_per_joint
from g2p.plant import Leg
from g2p.progress import Progress
from g2p.simulate import Trial, simulate
from g2p.streams import cfg_rng
from g2p.training import train


def run_demo(overrides: list[str] | None = None) -> list[dict]:
    """Run the demo and print a table of per-trial errors; returns the rows."""
    cfg = config.load(overrides or [])
    d, b, m, c = cfg["demo"], cfg["babbling"], cfg["map"], cfg["controller"]
    t0 = time.perf_counter()
    prog = Progress("demo", min_interval=1.0)
    # Training stops early (map.n_iter_no_change): its progress counts epochs, with no ETA against max_epochs.
    fit = Progress("demo: training epoch", min_interval=1.0)
    leg = Leg.load(b["plant"], cfg["plant"])
    data = babble(leg, cfg_rng(cfg, "demo_babble", d["seed_key"]), duration=float(d["babbling_duration"]),
                  switch_probability=b["switch_probability"], initial_level=b["initial_level"],
                  drop_samples=b["drop_samples"])
    prog.note(f"babbled {d['babbling_duration']:g} s: {data.kinematics.shape[0]} samples kept (the first "
              f"{int(cfg['babbling']['drop_samples'])} dropped: babbling.drop_samples)")
    res = train(init_maps(1, [cfg_rng(cfg, "demo_init", d["seed_key"])], m["hidden"], m["dtype"]),
                [(data.kinematics, data.activations)], [cfg_rng(cfg, "demo_shuffle", d["seed_key"])], m,
                progress=lambda e, n: fit.note(f"{e} (at most {n}; stops when the loss stalls)") if e % 10 == 0 else None)
    prog.note(f"trained the map: {res.epochs[0]} epochs, loss {res.loss_curves[0][-1]:.5f}")
    rng = cfg_rng(cfg, "demo_tasks")
    task_leg = Leg.load(d["plant"], cfg["plant"])
    trials = []
    for i in range(int(d["tasks"])):
        ref = kinematics(tasks.load(d["task"], rng=rng, dt=leg.dt, **cfg["task"][d["task"]]), leg.dt)
        trials.append(Trial(ref, task_leg, "open", label=f"task {i} open"))
        trials.append(Trial(ref, task_leg, "closed", P=c["P"], I=c["I"], delay=c["delay"], label=f"task {i} closed"))
    result = simulate(trials, res.maps, **simulation_options(cfg),
                      progress=Progress("demo: simulate", min_interval=1.0)).check_finite()
    rows = []
    for i in range(int(d["tasks"])):
        ol = rmse_per_joint(result.desired[2 * i], result.actual[2 * i])
        cl = rmse_per_joint(result.desired[2 * i + 1], result.actual[2 * i + 1])
        rows.append({"task": i, "open_hip": ol[0], "open_knee": ol[1], "open": ol.mean(),
                     "closed_hip": cl[0], "closed_knee": cl[1], "closed": cl.mean()})
    print()
    print(f"{'task':>4} | {'open hip':>8} {'knee':>7} {'mean':>7} | {'closed hip':>10} {'knee':>7} {'mean':>7} | CL < OL")
    for r in rows:
        print(f"{r['task']:>4} | {r['open_hip']:8.4f} {r['open_knee']:7.4f} {r['open']:7.4f} | "
              f"{r['closed_hip']:10.4f} {r['closed_knee']:7.4f} {r['closed']:7.4f} | {'yes' if r['closed'] < r['open'] else 'NO'}")
    ol_m = np.mean([r["open"] for r in rows])
    cl_m = np.mean([r["closed"] for r in rows])
    print(f"mean | {'':8} {'':7} {ol_m:7.4f} | {'':10} {'':7} {cl_m:7.4f} |")
    print(f"errors: RMSE in rad; {result.steps} physics steps; {time.perf_counter() - t0:.1f} s in all")
    return rows
