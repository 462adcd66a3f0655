"""The fused training kernel (`epoch.c`): one epoch of K maps, gather, forward, backward and
Adam, in one C call per epoch (config `map.kernel: fused`; `torch` keeps the batched torch steps).

Its arithmetic is fixed by the source (explicit fused multiply-adds, no contraction or
reassociation, sums in a fixed tree, its own exp), so every machine and instruction set computes
the same bits. It is compiled on first use with the system's C compiler (`$CC`, else `cc`) into
`$G2P_KERNEL_CACHE` (default `~/.cache/g2p/kernel`), one library per source, dtype, flags,
compiler version line and machine type, with its sha256 beside it; later jobs load it in
milliseconds, and a library whose digest no longer matches is built again, never loaded. Finding the
library's name asks the compiler for its version, so a machine without a compiler cannot use it.
"""

from __future__ import annotations

import ctypes
import fcntl
import functools
import hashlib
import os
import platform
import shlex
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from g2p.artifacts import file_sha256
from g2p.inverse_map import N_IN, N_OUT

SOURCE = Path(__file__).with_name("epoch.c")
CACHE_ENV, CC_ENV = "G2P_KERNEL_CACHE", "CC"
KERNELS = ("fused", "torch")
# Flags that keep the source's arithmetic: no contraction, no fast-math; -fno-math-errno and
# -fno-trapping-math only let loops with sqrt and selects vectorise (the same values).
_FLAGS = ["-O3", "-std=c11", "-shared", "-fPIC", "-ffp-contract=off", "-fno-math-errno", "-fno-trapping-math",
          "-Wno-psabi", f"-DN_IN={N_IN}", f"-DN_OUT={N_OUT}"]
_DTYPES = {np.dtype("float32"): [], np.dtype("float64"): ["-DG2P_DOUBLE"]}


class KernelUnavailable(RuntimeError):
    """The fused kernel cannot be built here (no C compiler, or it failed)."""


def _x86_flags() -> list[str]:
    """AVX2 and FMA where the CPU has both (the results are the same without them, only slower)."""
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return []
    try:
        flags = set(Path("/proc/cpuinfo").read_text().split())
    except OSError:
        return []
    return ["-mavx2", "-mfma"] if {"avx2", "fma"} <= flags else []


def _compiler() -> list[str]:
    """The compiler command: `$CC` (a command with its own arguments, e.g. "ccache gcc"), else `cc`."""
    cc = shlex.split(os.environ.get(CC_ENV) or "cc")
    path = shutil.which(cc[0]) if cc else None
    if path is None:
        raise KernelUnavailable(
            f"map.kernel: 'fused' compiles {SOURCE.name} with a C compiler, and none was found "
            f"(${CC_ENV}={os.environ.get(CC_ENV, '<unset>')!r}, tried {' '.join(cc) or 'cc'!r}); install one (e.g. "
            f"`apt-get install gcc`) or set map.kernel=torch (allowed: {list(KERNELS)})")
    return [path, *cc[1:]]


def cache_dir() -> Path:
    return Path(os.environ.get(CACHE_ENV) or Path.home() / ".cache" / "g2p" / "kernel")


def _intact(lib: Path) -> bool:
    digest = lib.with_suffix(".sha256")
    try:
        return lib.exists() and digest.exists() and digest.read_text().strip() == file_sha256(lib)
    except OSError:
        return False


def _unusable(lib: Path, why: str) -> KernelUnavailable:
    return KernelUnavailable(f"map.kernel: 'fused': the kernel library {lib} cannot be loaded ({why}); set "
                             f"${CACHE_ENV} to a directory libraries can be loaded from (not mounted noexec) or "
                             f"map.kernel=torch")


def _build(cc: list[str], flags: list[str], lib: Path) -> None:
    """Compile into a temporary file, check that it loads and exports g2p_epoch, then install it
    (digest first, then the library, each by rename) while holding the cache's lock for this
    library, so concurrent jobs build it once and never see half of it."""
    try:
        lib.parent.mkdir(parents=True, exist_ok=True)
        lock = open(lib.with_suffix(".lock"), "a")
    except OSError as e:
        raise KernelUnavailable(f"map.kernel: 'fused' builds its library in {lib.parent}, which cannot be written "
                                f"({e.strerror}); set ${CACHE_ENV} to a writable directory or map.kernel=torch") from None
    with lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if _intact(lib):  # another job built it while this one waited
            return
        fd, tmp = tempfile.mkstemp(suffix=".so", dir=lib.parent)
        os.close(fd)
        dfd, dtmp = tempfile.mkstemp(suffix=".sha256", dir=lib.parent)
        os.close(dfd)
        try:
            done = subprocess.run([*cc, *flags, "-o", tmp, str(SOURCE), "-lm"], capture_output=True, text=True)
            if done.returncode != 0:
                raise KernelUnavailable(f"map.kernel: 'fused': {' '.join(cc)} failed to compile {SOURCE}:\n"
                                        f"{done.stderr.strip()}\nset map.kernel=torch to train without it")
            try:
                ctypes.CDLL(tmp).g2p_epoch  # noqa: B018 (the check: it loads and has the function)
            except (OSError, AttributeError) as e:
                raise _unusable(Path(tmp), str(e)) from None
            os.chmod(tmp, 0o755)  # readable by the cache's other users (mkstemp makes it 0600)
            Path(dtmp).write_text(file_sha256(Path(tmp)))
            os.chmod(dtmp, 0o644)
            os.replace(dtmp, lib.with_suffix(".sha256"))
            os.replace(tmp, lib)
        finally:
            for t in (tmp, dtmp):
                if os.path.exists(t):
                    os.unlink(t)


@functools.cache
def load(dtype: str) -> ctypes.CDLL:
    """The kernel library for `dtype` (float32 or float64), built on first use."""
    dt = np.dtype(dtype)
    if dt not in _DTYPES:
        raise ValueError(f"map.dtype: {dtype!r}; allowed: {[str(d) for d in _DTYPES]}")
    cc = _compiler()
    flags = _FLAGS + _DTYPES[dt] + _x86_flags()
    version = subprocess.run([*cc, "--version"], capture_output=True, text=True).stdout.splitlines()[:1]
    key = hashlib.sha256("\n".join([SOURCE.read_text(), *flags, *version, platform.machine()]).encode()).hexdigest()[:16]
    lib = cache_dir() / f"epoch_{dt}_{key}.so"
    if not _intact(lib):  # missing, or damaged since it was built (its digest no longer matches): built again
        _build(cc, flags, lib)
    try:
        so = ctypes.CDLL(str(lib))
    except OSError as e:
        raise _unusable(lib, str(e)) from None
    p = ctypes.c_void_p
    so.g2p_epoch.argtypes = [ctypes.c_int64] * 4 + [p] * 9 + [ctypes.c_float if dt == np.float32 else ctypes.c_double, p, p]
    so.g2p_epoch.restype = ctypes.c_int
    return so


def _addresses(items) -> np.ndarray:
    return np.array(items, dtype=np.uintp)


def epoch(rows: list, perms: list[np.ndarray], act: np.ndarray, n: np.ndarray, P, m, v, decay, coef: np.ndarray,
          batch_size: int, hidden: int, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """One epoch of the maps whose weight rows are P[act] (torch tensors P, m, v of shape (K, D),
    updated in place): map a learns from its N_IN + N_OUT contiguous rows `rows[a]` (torch tensors
    of n[a] samples each), minibatches in the order `perms[a]`; coef (steps, 4, len(act)) as
    `g2p.training._slot_coefficients`. Returns each map's sums of squared residuals and of L2 terms."""
    dt = np.dtype(str(P.dtype).removeprefix("torch."))
    ka, K, D = len(act), int(P.shape[0]), int(P.shape[1])
    n = np.asarray(n, np.int64)
    if not (P.is_contiguous() and m.is_contiguous() and v.is_contiguous() and decay.is_contiguous()):
        raise ValueError("the kernel needs contiguous weight and moment rows")
    if m.shape != P.shape or v.shape != P.shape or tuple(decay.shape) != (D,):
        raise ValueError(f"weights {tuple(P.shape)}, moments {tuple(m.shape)}, {tuple(v.shape)} and decay "
                         f"{tuple(decay.shape)} do not match")
    if D != (N_IN + 1) * hidden + (hidden + 1) * N_OUT:
        raise ValueError(f"weight rows of {D} values are not a map of {hidden} hidden units")
    if not (len(rows) == len(perms) == n.size == ka and np.all((0 <= act) & (act < K)) and np.unique(act).size == ka):
        raise ValueError(f"{ka} maps (distinct rows of the {K} weights) need {ka} row sets, orders and sizes; got "
                         f"{len(rows)}, {len(perms)}, {n.size}")
    if batch_size < 1 or np.any(n < 1):
        raise ValueError(f"batch_size {batch_size} and sample counts {n.tolist()} must be >= 1")
    # A batch holds min(batch_size, n) samples (scikit-learn's rule): with batch_size above the largest
    # map the batches are those of batch_size = that map's size, and the work buffers stay that small.
    batch_size = int(min(int(batch_size), int(n.max())))
    steps = int(-(-n.max() // batch_size))
    if coef.shape != (steps, 4, ka):
        raise ValueError(f"coefficients {coef.shape}; the epoch needs {(steps, 4, ka)}")
    for a, (rs, order) in enumerate(zip(rows, perms)):
        # rows of one sample count as contiguous whatever their stride
        if len(rs) != N_IN + N_OUT or any(int(r.shape[0]) < n[a] or (r.shape[0] > 1 and r.stride(0) != 1)
                                          or r.dtype != P.dtype for r in rs):
            raise ValueError(f"map {a}: the kernel needs {N_IN + N_OUT} contiguous rows of {n[a]} samples in {dt}")
        if len(order) != n[a] or (n[a] and (np.min(order) < 0 or np.max(order) >= n[a])):
            raise ValueError(f"map {a}: its order must be {n[a]} indices in 0..{n[a] - 1}")
    ptr = _addresses([r.data_ptr() for rs in rows for r in rs])
    pp = [np.ascontiguousarray(p, np.int64) for p in perms]
    perm_ptr = _addresses([p.ctypes.data for p in pp])
    n64, act64 = np.ascontiguousarray(n, np.int64), np.ascontiguousarray(act, np.int64)
    coef = np.ascontiguousarray(coef, dt)
    acc_sq, acc_l2 = np.zeros(ka, dt), np.zeros(ka, dt)
    rc = load(str(dt)).g2p_epoch(ka, int(batch_size), int(hidden), D, n64.ctypes.data, perm_ptr.ctypes.data,
                                 ptr.ctypes.data, act64.ctypes.data, P.data_ptr(), m.data_ptr(), v.data_ptr(),
                                 decay.data_ptr(), coef.ctypes.data, eps, acc_sq.ctypes.data, acc_l2.ctypes.data)
    if rc == -2:
        raise ValueError(f"a batch of {batch_size} samples with {hidden} hidden units is beyond the kernel's index "
                         f"range; use map.kernel=torch or a smaller map.batch_size")
    if rc != 0:
        raise MemoryError("the training kernel could not allocate its work buffers")
    return acc_sq, acc_l2
