"""The fused training kernel (g2p.kernel): the torch steps' results up to float rounding, the
same bits whatever instructions it is built with, and a clear refusal where it cannot be built."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from g2p import kernel
from g2p.artifacts import file_sha256
from g2p.config import ConfigError
from g2p.inverse_map import init_maps
from g2p.training import train
from g2p.validate import validate

H = 15


def problem(sizes, seed):
    rng = np.random.default_rng(seed)
    out = []
    for n in sizes:
        x = rng.normal(size=(n, 6))
        out.append((x, 0.8 / (1 + np.exp(-x @ rng.normal(size=(6, 3)))) + 0.1 + 0.01 * rng.normal(size=(n, 3))))
    return out


def fit(cfg, kern, dtype, data, epochs=8):
    mc = dict(cfg["map"], kernel=kern, dtype=dtype, max_epochs=epochs, tol=-np.inf)
    k = len(data)
    return train(init_maps(k, [np.random.default_rng(10 + i) for i in range(k)], H, dtype),
                 [(x.astype(dtype), y.astype(dtype)) for x, y in data], [np.random.default_rng(20 + i) for i in range(k)], mc)


@pytest.mark.parametrize("dtype, atol", [("float64", 1e-13), ("float32", 2e-6)])
def test_fused_and_torch_steps_agree_to_rounding(cfg, dtype, atol):
    """Four maps with their own sizes (one below the batch size, one not a multiple of it):
    the same epochs and iterations, weights and loss curves within float rounding."""
    data = problem([150, 450, 1033, 800], 1)
    a, b = fit(cfg, "fused", dtype, data), fit(cfg, "torch", dtype, data)
    assert a.iterations == b.iterations and a.epochs.tolist() == b.epochs.tolist() == [8] * 4
    moved = 0.0
    for attr in ("W1", "b1", "W2", "b2"):
        fa, fb = getattr(a.maps, attr), getattr(b.maps, attr)
        np.testing.assert_allclose(fa, fb, rtol=0, atol=atol, err_msg=attr)
        moved = max(moved, float(np.abs(fa - getattr(init_maps(4, [np.random.default_rng(10 + i) for i in range(4)], H,
                                                                         dtype), attr)).max()))
    assert moved > 100 * atol  # the maps did learn: the agreement is not that of two untouched maps
    for ca, cb in zip(a.loss_curves, b.loss_curves):
        np.testing.assert_allclose(ca, cb, rtol=100 * atol)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_the_kernel_computes_the_same_bits_with_or_without_vector_instructions(cfg, monkeypatch, tmp_path, dtype):
    """Its arithmetic is fixed by the source: a build without AVX2/FMA instructions (plain x86-64
    or whatever the CPU's baseline is; its multiply-adds are each lane's fma) trains the same maps
    bit for bit as the default build (its multiply-adds are the AVX2 instruction)."""
    data = problem([450, 700], 2)
    default = fit(cfg, "fused", dtype, data, epochs=3)
    monkeypatch.setenv(kernel.CACHE_ENV, str(tmp_path))
    monkeypatch.setattr(kernel, "_x86_flags", lambda: ["-mno-avx", "-mno-fma"] if kernel.platform.machine() == "x86_64" else [])
    kernel.load.cache_clear()
    try:
        plain = fit(cfg, "fused", dtype, data, epochs=3)
        assert list(tmp_path.glob(f"epoch_{dtype}_*.so")), "the plain build was not made"
    finally:
        kernel.load.cache_clear()
    for attr in ("W1", "b1", "W2", "b2", "best_loss"):
        np.testing.assert_array_equal(getattr(plain.maps, attr), getattr(default.maps, attr), err_msg=attr)


def test_without_a_compiler_the_config_is_refused_before_any_work(cfg, monkeypatch, tmp_path):
    monkeypatch.setenv(kernel.CACHE_ENV, str(tmp_path))  # nothing cached there
    monkeypatch.setenv(kernel.CC_ENV, "no-such-cc-g2p")
    kernel.load.cache_clear()
    try:
        with pytest.raises(ConfigError, match=r"config key map.kernel: 'fused' compiles epoch.c with a C compiler, and "
                                              r"none was found .*'no-such-cc-g2p'.*set map.kernel=torch \(allowed: "
                                              r"\['fused', 'torch'\]\)"):
            validate(dict(cfg, map=dict(cfg["map"], kernel="fused")))
        validate(dict(cfg, map=dict(cfg["map"], kernel="torch")))  # the torch kernel needs none
    finally:
        kernel.load.cache_clear()


def test_a_compiler_that_fails_is_reported_with_its_message(cfg, monkeypatch, tmp_path):
    cc = tmp_path / "badcc"
    cc.write_text("#!/bin/sh\necho 'badcc: cannot compile today' >&2\nexit 1\n")
    cc.chmod(0o755)
    monkeypatch.setenv(kernel.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.setenv(kernel.CC_ENV, str(cc))
    kernel.load.cache_clear()
    try:
        with pytest.raises(kernel.KernelUnavailable, match=r"failed to compile .*epoch.c:\nbadcc: cannot compile today"):
            kernel.load("float32")
        assert not list((tmp_path / "cache").glob("*.so"))  # no half-built library left to load
    finally:
        kernel.load.cache_clear()


def test_an_unwritable_cache_is_refused_with_the_variable_to_set(monkeypatch, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv(kernel.CACHE_ENV, str(blocker / "cache"))
    kernel.load.cache_clear()
    try:
        with pytest.raises(kernel.KernelUnavailable, match=r"cannot be written .*set \$G2P_KERNEL_CACHE to a writable "
                                                           r"directory or map.kernel=torch"):
            kernel.load("float64")
    finally:
        kernel.load.cache_clear()


def test_a_damaged_library_in_the_cache_is_built_again_not_loaded(cfg, monkeypatch, tmp_path):
    monkeypatch.setenv(kernel.CACHE_ENV, str(tmp_path))
    kernel.load.cache_clear()
    try:
        kernel.load("float32")
        (lib,) = tmp_path.glob("epoch_float32_*.so")
        good = lib.read_bytes()
        bad = tmp_path / "bad"
        bad.write_bytes(good[: len(good) // 2])  # truncated, as by a full disk or an interrupted copy
        bad.replace(lib)  # a new file in its place (the one this process mapped stays intact)
        kernel.load.cache_clear()
        data = problem([300], 3)
        res = fit(cfg, "fused", "float32", data, epochs=2)
        assert lib.read_bytes() == good  # rebuilt: the same bytes as the first build
        assert np.isfinite(res.loss_curves[0]).all()
    finally:
        kernel.load.cache_clear()


@pytest.mark.parametrize("kern", kernel.KERNELS)
def test_a_diverging_fit_is_reported_not_returned(cfg, kern):
    """Steps of 1e37 overflow float32 within an epoch: the fit raises, naming the maps."""
    mc = dict(cfg["map"], kernel=kern, dtype="float32", max_epochs=5, learning_rate=1e37)
    data = [(x.astype("float32"), y.astype("float32")) for x, y in problem([450, 300], 4)]
    with pytest.raises(FloatingPointError, match=r"map training diverged \(non-finite loss\) for maps \[0, 1\]"):
        train(init_maps(2, [np.random.default_rng(1), np.random.default_rng(2)], H, "float32"), data,
              [np.random.default_rng(3), np.random.default_rng(4)], mc)


def test_a_batch_size_beyond_every_pool_gives_one_batch_per_map_in_small_buffers(cfg):
    """batch_size = 2^35 is valid config: each map's one batch is its whole pool (scikit-learn's
    min(batch_size, n)), the same fit bit for bit as batch_size = the largest pool, in buffers of that size."""
    data = problem([300, 450], 5)
    huge = fit(cfg | {"map": dict(cfg["map"], batch_size=2**35)}, "fused", "float32", data, epochs=3)
    exact = fit(cfg | {"map": dict(cfg["map"], batch_size=450)}, "fused", "float32", data, epochs=3)
    for attr in ("W1", "b1", "W2", "b2", "best_loss"):
        np.testing.assert_array_equal(getattr(huge.maps, attr), getattr(exact.maps, attr), err_msg=attr)
    assert huge.iterations == exact.iterations == 3


def test_a_map_of_one_sample_trains_beside_bigger_ones(cfg):
    data = problem([1, 300], 6)
    a, b = fit(cfg, "fused", "float64", data, epochs=4), fit(cfg, "torch", "float64", data, epochs=4)
    for attr in ("W1", "b1", "W2", "b2"):
        np.testing.assert_allclose(getattr(a.maps, attr), getattr(b.maps, attr), rtol=0, atol=1e-13, err_msg=attr)


def test_jobs_building_the_kernel_at_once_build_it_once_and_all_load_it(tmp_path):
    env = dict(os.environ, **{kernel.CACHE_ENV: str(tmp_path)})
    code = "from g2p import kernel; kernel.load('float32'); print('ok')"
    jobs = [subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True) for _ in range(4)]
    results = [j.communicate(timeout=300) for j in jobs]
    assert [j.returncode for j in jobs] == [0] * 4, results
    assert len(list(tmp_path.glob("*.so"))) == 1 and len(list(tmp_path.glob("*.sha256"))) == 1  # no temporaries left


def test_a_library_that_does_not_load_is_refused_with_what_to_do(monkeypatch, tmp_path):
    monkeypatch.setenv(kernel.CACHE_ENV, str(tmp_path))
    kernel.load.cache_clear()
    try:
        # built by another process: this one has never loaded it (a loaded library is not read again)
        subprocess.run([sys.executable, "-c", "from g2p import kernel; kernel.load('float64')"], check=True,
                       env=dict(os.environ, **{kernel.CACHE_ENV: str(tmp_path)}))
        (lib,) = tmp_path.glob("epoch_float64_*.so")
        junk = tmp_path / "junk"
        junk.write_bytes(b"not a shared object")  # its digest matches: as a library of another machine type would
        junk.replace(lib)
        lib.with_suffix(".sha256").write_text(file_sha256(lib))
        kernel.load.cache_clear()
        with pytest.raises(kernel.KernelUnavailable, match=r"the kernel library .*epoch_float64_.*\.so cannot be loaded "
                                                           r"\(.*\); set \$G2P_KERNEL_CACHE .* or map.kernel=torch"):
            kernel.load("float64")
        # a compiler that succeeds without writing a library installs nothing
        cc = tmp_path / "lazycc"
        cc.write_text("#!/bin/sh\nexit 0\n")
        cc.chmod(0o755)
        monkeypatch.setenv(kernel.CC_ENV, str(cc))
        monkeypatch.setenv(kernel.CACHE_ENV, str(tmp_path / "lazy"))
        kernel.load.cache_clear()
        with pytest.raises(kernel.KernelUnavailable, match=r"cannot be loaded"):
            kernel.load("float64")
        assert not list((tmp_path / "lazy").glob("*.so")) and not list((tmp_path / "lazy").glob("*.sha256"))
    finally:
        kernel.load.cache_clear()


def test_a_compiler_command_with_arguments_is_used_whole(cfg, monkeypatch, tmp_path):
    monkeypatch.setenv(kernel.CACHE_ENV, str(tmp_path))
    monkeypatch.setenv(kernel.CC_ENV, "cc -Wall")
    kernel.load.cache_clear()
    try:
        res = fit(cfg, "fused", "float32", problem([200], 7), epochs=2)
        assert np.isfinite(res.loss_curves[0]).all() and list(tmp_path.glob("*.so"))
    finally:
        kernel.load.cache_clear()


@pytest.mark.parametrize("bad, message", [
    ({"batch_size": 0}, r"batch_size 0 .* must be >= 1"),
    ({"act": [0, 0]}, r"2 maps \(distinct rows of the 2 weights\)"),
    ({"hidden": 14}, r"not a map of 14 hidden units"),
    ({"order": [0, 1, 2, 999]}, r"map 0: its order must be 4 indices in 0..3"),
])
def test_the_kernel_refuses_inconsistent_arguments_before_touching_memory(bad, message):
    import torch

    D = 7 * H + (H + 1) * 3
    P = torch.zeros(2, D)
    rows = [[torch.zeros(4) for _ in range(9)] for _ in range(2)]
    order = np.asarray(bad.get("order", [3, 2, 1, 0]))
    act = np.asarray(bad.get("act", [0, 1]))
    with pytest.raises(ValueError, match=message):
        kernel.epoch(rows, [order, np.arange(4)], act, np.array([4, 4]), P, torch.zeros_like(P), torch.zeros_like(P),
                     torch.zeros(D), np.zeros((1, 4, 2)), bad.get("batch_size", 200), bad.get("hidden", H), 1e-8)
