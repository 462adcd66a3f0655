"""Named random streams: every use of randomness has its own generator, and shared task streams
are shared on purpose (g2p.streams, g2p.experiments.spec)."""

from __future__ import annotations

import numpy as np
import pytest

from g2p import streams
from g2p.experiments import spec


def _uses(cfg: dict) -> dict[tuple, np.random.Generator]:
    """Every (stream, key) the pipeline draws from for this config, with its generator."""
    seed = int(cfg["seed"])
    out: dict[tuple, np.random.Generator] = {}

    def add(name: str, *key: int) -> None:
        out[(name, *key)] = streams.rng(seed, name, *key)

    for name, exp in cfg["experiment"].items():
        src = streams.stream_id(spec.task_source(cfg, name))
        draws = range(int(exp.get("refinements", 0)) + 1) if exp.get("new_task_each_refinement") else [0]
        for t in range(int(exp["trials"])):
            for d in draws:
                add("task", src, t, d)
        if exp["kind"] == "refinement":
            for t in range(int(exp["trials"])):
                for dur in exp["babbling_durations"]:
                    ms = int(round(float(dur) * 1000))
                    add("refine_babble", exp["number"], t, ms)
                    add("refine_init", exp["number"], t, ms)
                    for j in range(2):
                        add("refine_shuffle", exp["number"], t, ms, j)
                        for r in range(1, int(exp["refinements"]) + 1):
                            add("refine_reinit", exp["number"], t, ms, j, r)
    for m in spec.learners(cfg):
        for use in ("main_babble", "main_init", "main_shuffle"):
            add(use, spec.main_seed_key(cfg, m))
    for use in ("demo_babble", "demo_init", "demo_shuffle"):
        add(use, int(cfg["demo"]["seed_key"]))
    add("demo_tasks")
    for k in range(5):
        add("bench", k)
    for use in range(2):
        for k in range(3):
            add("bench_map", use, k)
    add("calibration")
    for pair in range(4):
        for r in range(1, 30):
            add("stats_bootstrap", pair, r)
        for r in range(3):
            add("compare_bootstrap", pair, r)
    for c in range(20):
        add("claim_bootstrap", c)
    for g in range(5):
        add("summary_bootstrap", g)
    return out


def test_no_two_uses_share_a_generator(quick_cfg):
    uses = _uses(quick_cfg)
    assert {u[0] for u in uses} == set(streams.STREAMS), "every registered stream is enumerated"
    draws = {k: tuple(g.integers(0, 2**63, size=4)) for k, g in uses.items()}
    seen: dict[tuple, tuple] = {}
    for k, d in draws.items():
        assert d not in seen, f"streams {k} and {seen[d]} draw the same numbers"
        seen[d] = k


def test_zero_padded_keys_do_not_collide():
    # numpy pads seed keys with zeros: default_rng([2019, 1, 0]) == default_rng([2019, 1, 0, 0]).
    a = np.random.default_rng([2019, 1, 0]).integers(0, 2**63, 4)
    b = np.random.default_rng([2019, 1, 0, 0]).integers(0, 2**63, 4)
    np.testing.assert_array_equal(a, b)
    # The same shapes of use through named streams differ.
    x = streams.rng(2019, "main_babble", 0).integers(0, 2**63, 4)
    y = streams.rng(2019, "task", 0, 0, 0).integers(0, 2**63, 4)
    z = streams.rng(2019, "refine_babble", 0, 0, 0).integers(0, 2**63, 4)
    assert len({tuple(x), tuple(y), tuple(z)}) == 3


def test_stream_arguments_are_checked():
    with pytest.raises(KeyError, match="unknown random stream 'babble'"):
        streams.rng(1, "babble", 0)
    with pytest.raises(ValueError, match="takes 1 keys"):
        streams.rng(1, "main_babble", 0, 0)
    with pytest.raises(ValueError, match=r"\[0, 2\*\*32\)"):
        streams.rng(1, "main_babble", -1)


def test_shared_task_stream_gives_the_same_tasks(quick_cfg):
    """Experiments 2, 5, 8, 11 (and 12) share one task stream: trial t is the same task in each;
    an experiment without one draws its own."""
    shared = [e for e, x in quick_cfg["experiment"].items() if x.get("task_stream") == "cyclical_50"]
    assert {"cyclical", "gantry", "delay", "pi_sensitivity", "cyclical_exact_inertia"} <= set(shared)
    n = min(int(quick_cfg["experiment"][e]["trials"]) for e in shared)
    for t in range(n):
        refs = [spec.reference(quick_cfg, e, t)[0] for e in shared]
        for r in refs[1:]:
            np.testing.assert_array_equal(r, refs[0])
    assert not np.array_equal(spec.reference(quick_cfg, "cyclical", 0)[0], spec.reference(quick_cfg, "cyclical", 1)[0])
    own = dict(quick_cfg, experiment={**quick_cfg["experiment"],
                                      "gantry": {**quick_cfg["experiment"]["gantry"], "task_stream": None}})
    assert not np.array_equal(spec.reference(own, "gantry", 0)[0], spec.reference(quick_cfg, "cyclical", 0)[0])
