"""Shared fixtures: the real configuration (quick preset), the three plants, a small trained map.

Everything expensive is session-scoped and read-only; a test that edits the config gets its own
deep copy from `cfg`. Generators are always explicit and seeded.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

import g2p.config
from g2p.babbling import BabblingData, babble
from g2p.inverse_map import MapBank, init_maps
from g2p.plant import Leg, variant_names
from g2p.training import train

# Short babbling and few epochs: enough for a map whose outputs depend on its inputs, which is
# all the simulator and controller tests need; the published settings are tested in test_config.
BABBLE_SECONDS = 30.0
TRAIN_EPOCHS = 40


# The test files that take longest (each runs whole workflows), in the order the two workers
# should start them (pyproject's addopts keep collection order): the rest then fill in beside them.
LONGEST_FIRST = ("test_pipeline.py", "test_slurm.py", "test_bad_configs.py")


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: file order kept within


def pytest_configure(config):
    # The machine's cores are shared: one intra-op thread keeps torch from oversubscribing them
    # (and the batched trainer is not faster with more for maps this small).
    import torch

    torch.set_num_threads(1)


@pytest.fixture(scope="session")
def quick_cfg() -> dict:
    """The real composed configuration with the quick preset (never mutate; use `cfg`)."""
    return g2p.config.load(["preset=quick"])


@pytest.fixture
def cfg(quick_cfg: dict) -> dict:
    """A private copy of the quick configuration that a test may shrink or edit."""
    return copy.deepcopy(quick_cfg)


@pytest.fixture(scope="session")
def legs(quick_cfg: dict) -> dict[str, Leg]:
    """Every configured plant variant, compiled once."""
    return {v: Leg.load(v, quick_cfg["plant"]) for v in variant_names(quick_cfg["plant"])}


@pytest.fixture(scope="session")
def babbling_data(quick_cfg: dict, legs: dict[str, Leg]) -> BabblingData:
    b = quick_cfg["babbling"]
    return babble(legs[b["plant"]], np.random.default_rng([quick_cfg["seed"], 101]), duration=BABBLE_SECONDS,
                  switch_probability=b["switch_probability"], initial_level=b["initial_level"],
                  drop_samples=b["drop_samples"])


@pytest.fixture(scope="session")
def trained_maps(quick_cfg: dict, babbling_data: BabblingData) -> MapBank:
    """Two maps (different seeds) fitted briefly on the same babbling; read-only."""
    map_cfg = dict(quick_cfg["map"], max_epochs=TRAIN_EPOCHS)
    seed = quick_cfg["seed"]
    maps = init_maps(2, [np.random.default_rng([seed, 201, k]) for k in range(2)], map_cfg["hidden"])
    data = (babbling_data.kinematics, babbling_data.activations)
    res = train(maps, [data, data], [np.random.default_rng([seed, 301, k]) for k in range(2)], map_cfg)
    return res.maps


@pytest.fixture
def in_tmp_dir(tmp_path, monkeypatch):
    """Run in a scratch directory: MuJoCo appends its warnings to MUJOCO_LOG.TXT in the cwd."""
    monkeypatch.chdir(tmp_path)
    return tmp_path



@pytest.fixture
def learner_maps(trained_maps: MapBank, quick_cfg: dict, tmp_path):
    """Map files of the trained maps, map k saved as learner k's main map of the quick config for
    the published link inertia (its identity in its metadata, as train_map writes it: evaluate
    refuses a map that is another learner's or plant's)."""
    from g2p.experiments.spec import main_map_identity

    out = []
    for k in range(trained_maps.k):
        bank = trained_maps.select([k])
        bank.meta = {**bank.meta, **main_map_identity(quick_cfg, k, "published")}
        out.append(str(bank.save(tmp_path / f"map{k}.safetensors")))
    return out
