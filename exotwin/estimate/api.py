"""Labels from arrays: `estimate_labels(time_s, angle_rad, velocity_rad_s)`.

Independent of where the data came from (the twin, a recording, a user's CSV). Input handling:

* angles that look like degrees (|q| > 2 pi anywhere, or a range above 4 rad): an error;
* duplicate timestamps: an error, or with `repair=True` the later duplicates are dropped;
* non-uniform timestamps (a step off the median by more than 5 %): an error, or with
  `repair=True` the series is resampled onto a uniform grid at the median step (linear
  interpolation; a gap longer than 3 steps is not bridged but splits the series);
* NaN samples: the series is split at them and each finite segment is labelled alone;
* a segment shorter than L + 1 samples: no labels there (a whole log that short is an error);
* missing velocities: derived with a Savitzky-Golay derivative (window 7 samples, order 2),
  documented in docs/estimation.md.

Labels exist for t = 0 .. N - L - 1 of each segment (N samples): `LabelResult.time_s` says which.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from tqdm import tqdm

from exotwin.errors import ConfigError, ConvergenceError
from exotwin.estimate.config import EstimatorConfig
from exotwin.estimate.fast import Transition, solve_windows

__all__ = ["LabelResult", "derive_velocity", "estimate_labels"]

FloatArray = npt.NDArray[np.float64]
SOLVERS = ("fast", "reference")


@dataclass(frozen=True)
class LabelResult:
    """Torque labels.

    Attributes:
        time_s: (M,) time of each label (the window's first sample), s.
        torque_nm: (M, 2) estimated assistance torque, left and right, N·m.
        dt_s: sample period used, s.
        windows: windows solved (both hips count once).
        seconds: wall time, s.
        solver: 'fast' or 'reference'.
        config: the settings.
        engine: what computed them: 'c' (the compiled kernel), 'numpy' or 'ipopt'.
    """

    time_s: FloatArray
    torque_nm: FloatArray
    dt_s: float
    windows: int
    seconds: float
    solver: str
    config: EstimatorConfig
    engine: str = "numpy"

    @property
    def windows_per_s(self) -> float:
        return self.windows / self.seconds if self.seconds > 0 else float("inf")


C_BLOCK = 200_000
"""Windows per call of the C kernel (the progress bar advances per call)."""


def _check_stable(cfg: EstimatorConfig, dt: float) -> None:
    """Refuse a discretisation that is unstable where the model is not: with |velocity pole| > 1
    the rollout grows like |pole|^L, the window problems are ill-conditioned and labels would be
    garbage (e.g. explicit Euler with M / (C + K1) < dt / 2)."""
    from exotwin.dynamics import discrete_velocity_pole

    p = cfg.params
    pole = discrete_velocity_pole(p, dt, cfg.integrator, cfg.substeps)
    if abs(pole) > 1.0 + 1e-12:
        tau = p.inertia_kg_m2 / p.viscous_nms_rad if p.viscous_nms_rad > 0 else math.inf
        n = next((n for n in range(1, 1025) if abs(discrete_velocity_pole(p, dt, "rk4", n)) <= 1.0), 1024)
        fix = f"--substeps {n} or more" if cfg.integrator == "rk4" else f"--integrator rk4 --substeps {n}"
        raise ConfigError(
            f"the {cfg.integrator} discretisation of this model is unstable at a {dt * 1e3:.3g} ms step: its velocity "
            f"pole is {pole:.3g} (|pole| > 1), while the model's velocity decays with time constant M / (C + K1) = "
            f"{tau * 1e3:.3g} ms; choose {fix}, or --integrator semi-implicit"
        )


def derive_velocity(time_s: FloatArray, angle_rad: FloatArray) -> FloatArray:
    """Velocity (N, 2) by a Savitzky-Golay derivative (7 samples, order 2) of a uniform series."""
    from scipy.signal import savgol_filter

    dt = float(np.median(np.diff(time_s)))
    if angle_rad.shape[0] < 7:
        return np.gradient(angle_rad, dt, axis=0)
    return savgol_filter(angle_rad, 7, 2, deriv=1, delta=dt, axis=0)


def _segments(finite: npt.NDArray[np.bool_]) -> list[tuple[int, int]]:
    """[start, stop) runs of True."""
    edges = np.diff(np.concatenate([[0], finite.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True))


def _prepare(
    time_s: FloatArray, q: FloatArray, qd: FloatArray | None, repair: bool
) -> tuple[FloatArray, FloatArray, FloatArray | None, float]:
    t = np.asarray(time_s, dtype=float)
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != 2 or t.shape != (q.shape[0],):
        raise ConfigError(f"expected time (N,) and angles (N, 2) [left, right], got {t.shape} and {q.shape}")
    if qd is not None:
        qd = np.asarray(qd, dtype=float)
        if qd.shape != q.shape:
            raise ConfigError(f"velocities must have the angles' shape {q.shape}, got {qd.shape}")
    finite_q = q[np.isfinite(q)]
    if finite_q.size and (np.max(np.abs(finite_q)) > 2 * np.pi or np.ptp(finite_q) > 4.0):
        raise ConfigError(
            f"angles reach {np.max(np.abs(finite_q)):.1f} with a range of {np.ptp(finite_q):.1f}: they look like degrees; "
            "give radians (numpy.deg2rad)"
        )
    if not np.all(np.isfinite(t)):
        raise ConfigError("timestamps must all be finite; drop the rows without a time")
    dt_all = np.diff(t)
    if np.any(dt_all < 0):
        i = int(np.flatnonzero(dt_all < 0)[0])
        raise ConfigError(f"timestamps go backwards at row {i + 1} ({t[i]} -> {t[i + 1]} s); sort the log by time")
    dup = np.flatnonzero(dt_all == 0) + 1
    if dup.size:
        if not repair:
            raise ConfigError(
                f"{dup.size} duplicate timestamps (first at row {dup[0]}); pass repair=True (--repair) to drop them"
            )
        keep = np.ones(t.shape[0], dtype=bool)
        keep[dup] = False
        t, q = t[keep], q[keep]
        qd = None if qd is None else qd[keep]
        dt_all = np.diff(t)
    if t.shape[0] < 2:
        raise ConfigError("a log needs at least two samples")
    dt = float(np.median(dt_all))
    if np.max(np.abs(dt_all - dt)) > 0.05 * dt:
        if not repair:
            i = int(np.argmax(np.abs(dt_all - dt)))
            raise ConfigError(
                f"timestamps are not uniform (step {dt_all[i]:.6g} s at row {i + 1}, median {dt:.6g} s); "
                "pass repair=True (--repair) to resample onto a uniform grid"
            )
        grid = np.arange(t[0], t[-1] + 0.5 * dt, dt)
        qg = np.stack([np.interp(grid, t, q[:, j]) for j in range(2)], axis=1)
        qdg = None if qd is None else np.stack([np.interp(grid, t, qd[:, j]) for j in range(2)], axis=1)
        # do not bridge gaps longer than 3 steps: mark the grid points inside them missing
        gap_start = np.flatnonzero(dt_all > 3 * dt)
        for g in gap_start.tolist():
            inside = (grid > t[g]) & (grid < t[g + 1])
            qg[inside] = np.nan
            if qdg is not None:
                qdg[inside] = np.nan
        t, q, qd = grid, qg, qdg
    return t, q, qd, dt


def estimate_labels(
    time_s: FloatArray,
    angle_rad: FloatArray,
    velocity_rad_s: FloatArray | None = None,
    config: EstimatorConfig | None = None,
    solver: str = "fast",
    repair: bool = False,
    batch: int = 4096,
    progress: bool | None = False,
    engine: str = "auto",
    transition: Transition | None = None,
    tol_nm: float = 1e-12,
    max_iter: int = 50,
    allow_unconverged: bool = False,
) -> LabelResult:
    """Torque labels of a motor log by sliding-window optimisation (paper Eq. 6).

    Args:
        time_s: (N,) sample times, s.
        angle_rad: (N, 2) hip angles [left, right], rad, flexion positive.
        velocity_rad_s: (N, 2) hip velocities, rad/s (derived from the angles when None).
        config: estimator settings (defaults: EstimatorConfig()).
        solver: 'fast' (default) or 'reference' (IPOPT; slow, ground truth).
        repair: resample non-uniform timestamps and drop duplicates instead of failing.
        batch: windows per vectorised numpy solve (memory; does not change the labels).
        progress: show a progress bar (None: only on a terminal).
        engine: for the fast solver: 'c' (the compiled kernel, `exotwin.estimate.ckernel`),
            'numpy', or 'auto' (C when it compiled, else numpy). Both give the same labels.
        transition: another model f(y, T) with Jacobians for the numpy engine, e.g.
            `exotwin.estimate.mujoco_f.MujocoTransition` (the MJCF itself).
        tol_nm, max_iter: the fast solver's stopping rule (a finite-difference transition
            cannot reach the default 1e-12 N·m; use about 1e-6).
        allow_unconverged: numpy engine only: return the labels of windows that did not meet
            `tol_nm` in `max_iter` iterations, with a warning, instead of raising
            ConvergenceError (for comparisons with non-smooth models such as the MJCF with
            friction).

    Returns:
        LabelResult with one label per window start.

    Raises:
        ConfigError: bad shapes, degrees, non-uniform or duplicate times without `repair`,
            a log shorter than one window, a discretisation unstable at the log's step.
        ConvergenceError: a window did not meet `tol_nm` in `max_iter` iterations.
    """
    cfg = config or EstimatorConfig()
    if solver not in SOLVERS:
        raise ConfigError(f"unknown solver {solver!r}: choose fast or reference")
    if batch < 1:
        raise ConfigError("batch must be >= 1")
    if engine not in ("auto", "c", "numpy"):
        raise ConfigError(f"unknown engine {engine!r}: choose auto, c or numpy")
    if solver == "reference":
        used = "ipopt"
    else:
        from exotwin.estimate import ckernel

        c_ok = ckernel.available() and transition is None
        if engine == "c" and not c_ok:
            raise ConfigError(
                "the C kernel is not available (no working C compiler, or EXOTWIN_NO_C set); use engine='numpy'"
            )
        used = "c" if (engine == "c" or (engine == "auto" and c_ok)) else "numpy"
    t, q, qd, dt = _prepare(time_s, angle_rad, velocity_rad_s, repair)
    if transition is None:  # a given transition brings its own discretisation
        _check_stable(cfg, dt)
    L = cfg.window
    finite = np.all(np.isfinite(q), axis=1) & (np.all(np.isfinite(qd), axis=1) if qd is not None else True)
    segs = [(a, b) for a, b in _segments(finite) if b - a >= L + 1]
    if not segs:
        longest = max((b - a for a, b in _segments(finite)), default=0)
        raise ConfigError(
            f"the log has no stretch of {L + 1} finite samples (longest {longest}): it is shorter than one window; "
            "record longer or choose a smaller --window"
        )
    start = time.perf_counter()
    times, labels = [], []
    total = sum(b - a - L for a, b in segs)
    ref_solver = None
    with tqdm(total=total, unit="win", disable=(None if progress is None else not progress), leave=False) as bar:
        for a, b in segs:
            qs = q[a:b]
            vs = derive_velocity(t[a:b], qs) if qd is None else qd[a:b]
            n_win = (b - a) - L
            if solver == "reference":
                from exotwin.estimate.reference import ReferenceSolver

                ref_solver = ref_solver or ReferenceSolver(cfg, dt)
                out = ref_solver.solve_series(qs, vs)
                bar.update(n_win)
            elif used == "c":
                # blocks of C_BLOCK windows (about half a second each) so that the bar moves on
                # long logs; each block starts cold, which changes labels by < 1e-10 N·m (tested)
                out = np.empty((n_win, 2))
                for i in range(0, n_win, C_BLOCK):
                    m = min(C_BLOCK, n_win - i)
                    out[i : i + m], _ = ckernel.label_series(
                        cfg,
                        dt,
                        qs[i : i + m + L],
                        vs[i : i + m + L],
                        tol_nm=tol_nm,
                        max_iter=max(max_iter, 100),
                        first_window=a + i,
                    )
                    bar.update(m)
            else:
                out = np.empty((n_win, 2))
                y = np.stack([qs, vs], axis=2)  # (n, 2 hips, 2 [q, qd])
                view = np.lib.stride_tricks.sliding_window_view(y, L + 1, axis=0)  # (n_win, 2, 2, L+1), no copy
                for i in range(0, n_win, batch):
                    chunk = view[i : i + batch]  # (m, hip, state, L+1)
                    m = chunk.shape[0]
                    ref = np.ascontiguousarray(chunk.transpose(1, 0, 3, 2)).reshape(2 * m, L + 1, 2)
                    T, info = solve_windows(cfg, dt, ref, tol_nm=tol_nm, max_iter=max_iter, transition=transition)
                    if not info.converged and allow_unconverged:
                        warnings.warn(
                            f"windows {a + i}..{a + i + m - 1}: not converged in {max_iter} Gauss-Newton iterations "
                            f"(last step {info.max_step_nm:.2g} N·m); labels returned as they are",
                            stacklevel=2,
                        )
                    elif not info.converged:
                        raise ConvergenceError(
                            f"windows {a + i}..{a + i + m - 1} did not converge in {max_iter} Gauss-Newton iterations "
                            f"(last step {info.max_step_nm:.2g} N·m); the reference solver (--solver reference, "
                            "IPOPT) solves every window on its own"
                        )
                    out[i : i + m] = T[:, 0].reshape(2, m).T
                    bar.update(m)
            times.append(t[a : a + n_win])
            labels.append(out)
    seconds = time.perf_counter() - start
    return LabelResult(np.concatenate(times), np.concatenate(labels), dt, total, seconds, solver, cfg, used)
