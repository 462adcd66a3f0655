"""Stages that make inverse maps: babble (per duration and seed) and train_map (a few learners' maps fitted together)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa

from g2p.artifacts import schema as S
from g2p.artifacts.parquet import corrupt, provenance, read_meta, read_table, write_table
from g2p.babbling import BabblingData, babble
from g2p.config import config_hash
from g2p.experiments.spec import plant_cfg
from g2p.inverse_map import init_maps
from g2p.plant import Leg
from g2p.progress import Progress
from g2p.streams import cfg_rng


def babbling_table(data: BabblingData, dt: float, drop: int) -> pa.Table:
    n = data.kinematics.shape[0]
    cols = {S.FRAME_INDEX: np.arange(drop, drop + n, dtype=np.int32), S.TIMESTAMP: (np.arange(n) + drop + 1) * dt}
    cols.update({c: data.kinematics[:, i] for i, c in enumerate(S.KINEMATICS)})
    cols.update({c: data.activations[:, i] for i, c in enumerate(S.ACT)})
    return pa.Table.from_pydict(cols, schema=S.BABBLING_SCHEMA)


def read_babbling(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(kinematics (N, 6), activations (N, 3)) from a babbling Parquet file."""
    t = read_table(path)
    return (np.column_stack([t[c].to_numpy() for c in S.KINEMATICS]),
            np.column_stack([t[c].to_numpy() for c in S.ACT]))


def _babbling_identity(cfg: dict, path: str | Path, seed_key: int) -> dict:
    """What a map learns from, as its babbling file records it (its plant's link inertia and the
    babbling duration, carried into the map's metadata for `evaluate.learner_map` to check); a
    file of another learner or study is refused."""
    meta = read_meta(path)
    try:
        have = {"seed_key": int(meta["g2p.seed_key"]), "seed": int(meta["g2p.seed"])}
        identity = {"link_inertia": str(meta["g2p.link_inertia"]), "babbling_duration": float(meta["g2p.duration"])}
    except (KeyError, ValueError) as exc:
        raise corrupt(path, f"its metadata lacks what made it ({exc})") from exc
    want = {"seed_key": int(seed_key), "seed": int(cfg["seed"])}
    if have != want:
        raise corrupt(path, f"it holds the babbling of seed key {have['seed_key']}, study seed {have['seed']}, where this "
                            f"map needs seed key {want['seed_key']}, seed {want['seed']} (another learner's or study's)")
    return identity


def run_babble(cfg: dict, duration: float, seed_key: int, inertia: str, out: str | Path) -> Path:
    """Babble `duration` s on the babbling plant with link inertia `inertia`, activations from the
    stream main_babble(seed_key) (the same for either inertia), and write the samples."""
    b = cfg["babbling"]
    plant = plant_cfg(cfg, inertia)
    leg = Leg.load(b["plant"], plant)
    data = babble(leg, cfg_rng(cfg, "main_babble", seed_key), duration=duration,
                  switch_probability=b["switch_probability"], initial_level=b["initial_level"],
                  drop_samples=b["drop_samples"])
    meta = provenance(config_hash(cfg), cfg["seed"],
                      {"duration": duration, "seed_key": seed_key, "link_inertia": inertia,
                       "physics_steps": int(round(duration / leg.dt))})
    return write_table(babbling_table(data, leg.dt, b["drop_samples"]), out, meta)


def run_train_maps(cfg: dict, babbling_paths: Sequence[str | Path], seed_keys: Sequence[int],
                   outs: Sequence[str | Path]) -> list[Path]:
    """Train one map per babbling file (learner seed key `seed_keys[i]`, written to `outs[i]`
    with its loss curve) as one batched fit: each map from its own streams main_init and
    main_shuffle, bit for bit what it is fitted alone (`g2p.training.train`)."""
    from g2p.training import train  # torch: imported by the stage that trains (a babble job never needs it)

    if not len(babbling_paths) == len(seed_keys) == len(outs) >= 1:
        raise ValueError(f"train_maps: {len(babbling_paths)} babbling files, {len(seed_keys)} seed keys and "
                         f"{len(outs)} outputs; give one of each per map, at least one")
    data = [read_babbling(p) for p in babbling_paths]
    babbled = [_babbling_identity(cfg, p, k) for p, k in zip(babbling_paths, seed_keys)]
    prog = Progress(f"train_map {', '.join(Path(o).name for o in outs)}")
    maps = init_maps(len(outs), [cfg_rng(cfg, "main_init", k) for k in seed_keys], cfg["map"]["hidden"],
                     cfg["map"]["dtype"])
    res = train(maps, data, [cfg_rng(cfg, "main_shuffle", k) for k in seed_keys], cfg["map"], progress=prog)
    written = []
    for i, (k, out, (x, _)) in enumerate(zip(seed_keys, outs, data)):
        prog.note(f"{Path(out).name}: {res.epochs[i]} epochs, final loss {res.loss_curves[i][-1]:.6f}")
        one = res.maps.select([i])
        one.meta = {"config_hash": config_hash(cfg), "seed": cfg["seed"], "seed_key": int(k), **babbled[i],
                    "samples": int(x.shape[0]), "loss_curve": res.loss_curves[i].tolist()}
        written.append(one.save(out))
    return written
