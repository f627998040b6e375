"""The C kernel of the fast solver (`_kernel.c`): compiled on first use, loaded with ctypes.

The source is compiled with the system C compiler (`$CC`, else `cc` or `gcc`) with
`-O3 -march=native` (the SIMD width follows the machine: 8 lanes with AVX-512, 4 with AVX2, 2
otherwise), falling back to plain `-O3` where the compiler rejects `-march=native`, into
`$EXOTWIN_CACHE` (default `~/.cache/exotwin`), keyed by a hash of the source, the flags and the
CPU, and reused. `EXOTWIN_CFLAGS` replaces the machine flags (e.g. `EXOTWIN_CFLAGS=-mavx2` to
build for other machines sharing the cache). Where no compiler works, or `EXOTWIN_NO_C=1`,
`available()` is False and exotwin uses the pure-numpy solver, which gives the same labels
(tests check both).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import numpy.typing as npt

from exotwin.errors import ConvergenceError
from exotwin.estimate.config import EstimatorConfig

__all__ = ["available", "label_series", "lanes", "step"]

FloatArray = npt.NDArray[np.float64]
_SRC = Path(__file__).with_name("_kernel.c")
_lib: ctypes.CDLL | None = None
_tried = False
_INTEGRATOR = {"euler": 0, "semi-implicit": 1, "rk4": 2}
_dp = ctypes.POINTER(ctypes.c_double)


def _cache_dir() -> Path:
    root = os.environ.get("EXOTWIN_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "exotwin")
    return Path(root)


def _cpu_id() -> bytes:
    """What identifies this CPU's instruction set (the flags line of /proc/cpuinfo on Linux)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith(("flags", "Features")):
                return line.encode()
    except OSError:
        pass
    return platform.machine().encode() + platform.processor().encode()


def _flag_sets() -> list[list[str]]:
    custom = os.environ.get("EXOTWIN_CFLAGS")
    if custom is not None:
        return [custom.split()]
    return [["-march=native"], []]


def _build(flags: list[str]) -> ctypes.CDLL | None:
    src = _SRC.read_bytes()
    key = src + sys.platform.encode() + " ".join(flags).encode() + (_cpu_id() if flags else b"")
    out = _cache_dir() / f"exotwin_kernel_{hashlib.sha256(key).hexdigest()[:16]}.so"
    if not out.exists():
        cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
        if cc is None:
            return None
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_suffix(f".{os.getpid()}.tmp")
        cmd = [cc, "-O3", *flags, "-fPIC", "-shared", "-o", str(tmp), str(_SRC), "-lm"]
        try:
            subprocess.run(cmd, check=True, capture_output=True, timeout=120)
        except (OSError, subprocess.SubprocessError):
            return None
        os.replace(tmp, out)
    try:
        return ctypes.CDLL(str(out))
    except OSError:
        return None


def _load() -> ctypes.CDLL | None:
    global _lib, _tried
    if _tried:
        return _lib
    _tried = True
    if os.environ.get("EXOTWIN_NO_C"):
        return None
    lib = None
    for flags in _flag_sets():
        lib = _build(flags)
        if lib is not None:
            break
    if lib is None:
        return None
    lib.exo_label_series.restype = ctypes.c_long
    lib.exo_label_series.argtypes = [ctypes.c_long, ctypes.c_int, _dp, _dp, _dp, _dp, ctypes.c_int, ctypes.c_int,
                                     ctypes.c_double, ctypes.c_int]  # fmt: skip
    lib.exo_lanes.restype = ctypes.c_int
    lib.exo_lanes.argtypes = []
    lib.exo_step.restype = None
    lib.exo_step.argtypes = [ctypes.c_long, _dp, _dp, _dp, _dp, _dp, _dp, _dp, _dp, ctypes.c_int, ctypes.c_int]
    _lib = lib
    return _lib


def available() -> bool:
    """Whether the C kernel compiled and loaded."""
    return _load() is not None


def lanes() -> int:
    """SIMD lanes of the loaded kernel (windows solved at once), 0 if it is unavailable."""
    lib = _load()
    return int(lib.exo_lanes()) if lib is not None else 0


def _ptr(a: FloatArray) -> ctypes._Pointer[ctypes.c_double]:
    return a.ctypes.data_as(_dp)


def _params(cfg: EstimatorConfig, dt: float) -> FloatArray:
    p = cfg.params
    return np.array(
        [p.inertia_kg_m2, p.viscous_nms_rad, p.gravity_sign * p.gravity_nm, p.t0_nm, dt, cfg.cq, cfg.cv, cfg.cp, cfg.ca]
    )


def label_series(
    cfg: EstimatorConfig,
    dt: float,
    q: FloatArray,
    v: FloatArray,
    tol_nm: float = 1e-12,
    max_iter: int = 100,
    first_window: int = 0,
) -> tuple[FloatArray, int]:
    """Labels (N - L, 2) of a uniform, finite series q, v (N, 2); returns them and the total
    Gauss-Newton steps. A window stops when its predicted distance to the optimum, s rho /
    (1 - rho) from its step s and the larger rho of its last two step ratios, is below
    `tol_nm` / 10. `first_window`: the index of this series' first window in the caller's log
    (for error messages).
    Raises RuntimeError if the kernel is unavailable, ConvergenceError if a window fails."""
    lib = _load()
    if lib is None:
        raise RuntimeError("the C kernel is not available")
    q = np.ascontiguousarray(q, dtype=np.float64)
    v = np.ascontiguousarray(v, dtype=np.float64)
    n, L = q.shape[0], cfg.window
    out = np.empty((max(n - L, 0), 2))
    pr = _params(cfg, dt)
    total = lib.exo_label_series(n, L, _ptr(q), _ptr(v), _ptr(out), _ptr(pr), _INTEGRATOR[cfg.integrator], cfg.substeps,
                                 tol_nm, max_iter)  # fmt: skip
    if total == -1:
        raise MemoryError("the C kernel could not allocate its work space")
    if total < -1:
        raise ConvergenceError(
            f"window {first_window - total - 2} did not converge in {max_iter} Gauss-Newton iterations; the reference solver "
            "(--solver reference, IPOPT) solves every window on its own"
        )
    return out, int(total)


def step(cfg: EstimatorConfig, dt: float, y: FloatArray, T: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The C model's step for y (n, 2), T (n,): y_next (n, 2), A (n, 2, 2), B (n, 2)."""
    lib = _load()
    if lib is None:
        raise RuntimeError("the C kernel is not available")
    n = y.shape[0]
    q, v, T = (np.ascontiguousarray(a, dtype=np.float64) for a in (y[:, 0], y[:, 1], T))
    qn, vn, A, B = np.empty(n), np.empty(n), np.empty((n, 2, 2)), np.empty((n, 2))
    lib.exo_step(n, _ptr(q), _ptr(v), _ptr(T), _ptr(qn), _ptr(vn), _ptr(A), _ptr(B), _ptr(_params(cfg, dt)),
                 _INTEGRATOR[cfg.integrator], cfg.substeps)  # fmt: skip
    return np.stack([qn, vn], axis=1), A, B
