"""Every random stream of the pipeline, named, in one place.

A stream is a name plus a fixed number of integer keys. Its generator is seeded with
`[root seed, id(name), number of keys, *keys]`, every entry one 32-bit word: numpy pads a short
seed key with zeros (`default_rng([2019, 1, 0])` equals `default_rng([2019, 1, 0, 0])`), so keys
of different lengths or uses would otherwise collide. `id(name)` is a hash of the name, so two
uses can only share a generator by sharing a name; `tests/test_streams.py` draws every stream of
a small config and checks that no two are equal.
"""

from __future__ import annotations

import hashlib

import numpy as np

# name -> number of integer keys, and what they are.
STREAMS: dict[str, tuple[str, ...]] = {
    "task": ("task_source", "trial", "draw"),         # a trial's reference (draw > 0: a new task per refinement)
    "main_babble": ("seed_key",),                     # a main learner's babbling activations
    "main_init": ("seed_key",),                       # its map's initial weights
    "main_shuffle": ("seed_key",),                    # its per-epoch shuffling
    "refine_babble": ("experiment", "trial", "babbling_ms"),
    "refine_init": ("experiment", "trial", "babbling_ms"),
    "refine_reinit": ("experiment", "trial", "babbling_ms", "map", "refinement"),  # refits without warm start
    "refine_shuffle": ("experiment", "trial", "babbling_ms", "map"),
    "demo_babble": ("seed_key",),
    "demo_init": ("seed_key",),
    "demo_shuffle": ("seed_key",),
    "demo_tasks": (),
    "bench": ("use",),                                # the benchmark's babbling, map init, shuffling, tasks, training data
    "bench_map": ("use", "map"),                      # the training benchmark's K maps (init, shuffling)
    "calibration": (),                                # the physics calibration's activations
    "stats_bootstrap": ("pair", "refinement"),
    "compare_bootstrap": ("pair", "refinement"),      # `g2p compare FILE`: outside data, never the study's streams
    "claim_bootstrap": ("claim",),
    "summary_bootstrap": ("group",),
}

_WORD = 2**32


def stream_id(name: str) -> int:
    """A 32-bit word naming `name` (also used to turn other names, e.g. a task stream, into keys)."""
    return int.from_bytes(hashlib.sha256(name.encode()).digest()[:4], "little")


def rng(seed: int, name: str, *key: int) -> np.random.Generator:
    """The generator of stream `name` with its keys, under root seed `seed`."""
    if name not in STREAMS:
        raise KeyError(f"unknown random stream {name!r}; allowed: {sorted(STREAMS)}")
    want = STREAMS[name]
    if len(key) != len(want):
        raise ValueError(f"stream {name!r} takes {len(want)} keys {want}, got {len(key)}: {key}")
    words = [int(seed), stream_id(name), len(key), *(int(k) for k in key)]
    bad = [w for w in words if not 0 <= w < _WORD]
    if bad:
        raise ValueError(f"stream {name!r}: seed and keys must be integers in [0, 2**32), got {bad} in {words}")
    return np.random.default_rng(words)


def cfg_rng(cfg: dict, name: str, *key: int) -> np.random.Generator:
    """`rng` under the config's root seed."""
    return rng(int(cfg["seed"]), name, *key)
