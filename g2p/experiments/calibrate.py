"""The physics floor: how long `mujoco.rollout` takes per step of the leg on this machine.

The `calibrate` rule runs this inside the same `snakemake` run as the study, so the report can
state the floor (total physics steps x us per step / cores) beside the measured wall time.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

from g2p.artifacts.parquet import write_text
from g2p.babbling import babbling_activations
from g2p.experiments.spec import plant_cfg
from g2p.plant import Leg
from g2p.streams import cfg_rng


def rollout_us_per_step(cfg: dict) -> dict:
    """Best-of-`repeats` us per step of mujoco.rollout (one thread) playing babbling-like
    activations on the calibration plant."""
    c = cfg["calibration"]
    leg = Leg.load(c["plant"], plant_cfg(cfg, cfg["plant"]["link_inertia"]))
    n = int(round(float(c["seconds"]) / leg.dt))
    B = int(c["trials"])
    b = cfg["babbling"]
    rng = cfg_rng(cfg, "calibration")  # one stream, drawn in turn: each trial its own activations
    ctrl = np.stack([babbling_activations(rng, n, leg.model.nu, b["switch_probability"], b["initial_level"])
                     for _ in range(B)])
    data = mujoco.MjData(leg.model)
    state0 = np.zeros((B, mujoco.mj_stateSize(leg.model, mujoco.mjtState.mjSTATE_FULLPHYSICS)))
    for i in range(B):
        mujoco.mj_getState(leg.model, data, state0[i], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    best = np.inf
    for _ in range(int(c["repeats"])):
        t0 = time.perf_counter()
        rollout.rollout(leg.model, [data], state0, ctrl)
        best = min(best, time.perf_counter() - t0)
    return {"us_per_step": best / (B * n) * 1e6, "steps": B * n, "repeats": int(c["repeats"]),
            "mujoco": mujoco.__version__, "plant": c["plant"]}


def write_calibration(cfg: dict, out: str | Path) -> Path:
    result = rollout_us_per_step(cfg)
    print(f"mujoco.rollout: {result['us_per_step']:.2f} us per step ({result['steps']} steps, best of {result['repeats']})")
    return write_text(json.dumps(result, indent=2, sort_keys=True), out)


def read_calibration(path: str | Path) -> dict:
    """data/calibration.json as `write_calibration` wrote it; a damaged file raises
    CorruptArtifactError naming it (a price per step that is not a positive finite number, say)."""
    from g2p.artifacts.parquet import corrupt

    try:
        cal = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise corrupt(path, f"it is not the calibration's JSON ({type(exc).__name__}: {exc})") from exc
    us, steps = (cal.get(k) if isinstance(cal, dict) else None for k in ("us_per_step", "steps"))
    ok_us = isinstance(us, (int, float)) and not isinstance(us, bool) and math.isfinite(us) and us > 0
    if not (ok_us and isinstance(steps, int) and not isinstance(steps, bool) and steps > 0):
        raise corrupt(path, f"us_per_step {us!r} and steps {steps!r}: a calibration has a positive finite price "
                            f"per step and a positive step count")
    return cal
