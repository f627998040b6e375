"""The fast solver: Gauss-Newton with a Riccati recursion, vectorised over windows and hips.

Each window of each hip is a tiny optimal control problem (2 states, 1 input, L steps). One
Gauss-Newton iteration linearises the rollout yhat_k = f(yhat_{k-1}, T_k) around the current
torques (exact Jacobians A_k, B_k from `exotwin.dynamics`) and solves the resulting LQ problem
exactly by a backward Riccati pass and a forward pass; a step is accepted when it lowers the
window's cost (halving it otherwise). A window stops when its predicted distance to the optimum
(from the linear convergence rate of its last full steps) is below `tol_nm` / 10. The 2x2 algebra is written out elementwise so that numpy works on flat arrays of all
windows at once. At the optimum the gradient of Eq. 6 is zero, so the labels equal the reference
(IPOPT) solver's to its tolerance.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from exotwin.dynamics import step_with_jacobians
from exotwin.estimate.config import EstimatorConfig

__all__ = ["SolveInfo", "initial_torques", "solve_windows", "window_cost"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SolveInfo:
    """What the solver did: iterations, the largest last step (N·m), converged windows."""

    iterations: int
    max_step_nm: float
    converged: bool


def _weights(cfg: EstimatorConfig) -> tuple[FloatArray, FloatArray]:
    L = cfg.window
    wq = np.full(L, cfg.cq)
    wv = np.full(L, cfg.cv)
    wq[-1] = wv[-1] = cfg.cp
    return wq, wv


Transition = Callable[[FloatArray, FloatArray, bool], tuple[FloatArray, FloatArray | None, FloatArray | None]]
"""f(y (B, 2), T (B,), jacobians) -> (y_next, A (B, 2, 2) | None, B (B, 2) | None)."""


def _rollout(
    cfg: EstimatorConfig, dt: float, x0: FloatArray, T: FloatArray, jac: bool, transition: Transition | None = None
) -> tuple[FloatArray, Any, Any]:
    """States (B, L, 2) from x0 (B, 2) under T (B, L), with A (B, L, 2, 2) and B (B, L, 2)."""
    nb, L = T.shape
    X = np.empty((nb, L, 2))
    As = np.empty((nb, L, 2, 2)) if jac else None
    Bs = np.empty((nb, L, 2)) if jac else None
    x = x0
    for k in range(L):
        if transition is not None:
            x, A, B = transition(x, T[:, k], jac)
        else:
            x, A, B = step_with_jacobians(cfg.params, x, T[:, k], dt, cfg.integrator, cfg.substeps, jacobians=jac)
        X[:, k] = x
        if jac:
            As[:, k] = A  # type: ignore[index]
            Bs[:, k] = B  # type: ignore[index]
    return X, As, Bs


def _cost_noise(wq: FloatArray, wv: FloatArray, e: FloatArray, r: FloatArray) -> FloatArray:
    """A bound on the rounding noise of the window cost (the C kernel's `cost_noise`): each term
    w e^2, with e = yhat - y cancelling, carries about 2 w |e| eps (|y| + |e|), grown over k steps."""
    k = np.arange(2, e.shape[1] + 2)
    a0, a1 = np.abs(e[..., 0]), np.abs(e[..., 1])
    acc = (k * (wq * a0 * (np.abs(r[..., 0]) + a0) + wv * a1 * (np.abs(r[..., 1]) + a1))).sum(axis=1)
    return 8.0 * np.finfo(float).eps * acc


def window_cost(
    cfg: EstimatorConfig, dt: float, ref: FloatArray, T: FloatArray, transition: Transition | None = None
) -> FloatArray:
    """Eq. 6 for each window: ref (B, L+1, 2) measured [q, qd], T (B, L); returns (B,)."""
    X, _, _ = _rollout(cfg, dt, ref[:, 0], T, jac=False, transition=transition)
    wq, wv = _weights(cfg)
    e = X - ref[:, 1:]
    return (wq * e[..., 0] ** 2 + wv * e[..., 1] ** 2).sum(axis=1) + cfg.ca * (T**2).sum(axis=1)


def initial_torques(cfg: EstimatorConfig, dt: float, ref: FloatArray) -> FloatArray:
    """Inverse dynamics of the measured trajectory (trapezoidal), a good first guess, (B, L)."""
    p = cfg.params
    q, v = ref[..., 0], ref[..., 1]
    acc = np.diff(v, axis=1) / dt
    vm = 0.5 * (v[:, 1:] + v[:, :-1])
    qm = 0.5 * (q[:, 1:] + q[:, :-1])
    return p.inertia_kg_m2 * acc + p.viscous_nms_rad * vm + p.gravity_sign * p.gravity_nm * np.sin(qm) + p.t0_nm


def solve_windows(
    cfg: EstimatorConfig,
    dt: float,
    ref: FloatArray,
    T0: FloatArray | None = None,
    tol_nm: float = 1e-12,
    max_iter: int = 50,
    transition: Transition | None = None,
) -> tuple[FloatArray, SolveInfo]:
    """Solve Eq. 6 for a batch of windows.

    Args:
        cfg: estimator settings (window L = ref.shape[1] - 1).
        dt: sample period, s.
        ref: (B, L+1, 2) measured [q, qd] of each window (rad, rad/s).
        T0: (B, L) first guess (default: inverse dynamics of the measurement).
        tol_nm: a window stops when its predicted distance to the optimum is below tol_nm / 10, N·m.
        max_iter: iteration cap.
        transition: another model f with Jacobians (e.g. MujocoTransition); default: the
            configured exotwin.dynamics model.

    Returns:
        T (B, L), N·m (T[:, 0] are the labels), and SolveInfo.
    """
    nb, L1, _ = ref.shape
    L = L1 - 1
    assert cfg.window == L, "ref must hold L + 1 samples per window"
    T = initial_torques(cfg, dt, ref) if T0 is None else T0.copy()
    wq, wv = _weights(cfg)
    ca = cfg.ca
    x0 = ref[:, 0]
    r = ref[:, 1:]
    X, As, Bs = _rollout(cfg, dt, x0, T, jac=True, transition=transition)
    e = X - r
    cost = (wq * e[..., 0] ** 2 + wv * e[..., 1] ** 2).sum(axis=1) + ca * (T**2).sum(axis=1)
    noise = _cost_noise(wq, wv, e, r)
    active = np.ones(nb, dtype=bool)
    kff = np.empty((nb, L))
    K0 = np.empty((nb, L))
    K1 = np.empty((nb, L))
    it, max_step = 0, np.inf
    prev = np.full(nb, np.inf)  # the last full step, N·m
    rprev = np.full(nb, np.inf)  # the ratio of the last two full steps
    nfull = np.zeros(nb, dtype=int)  # consecutive steps taken in full
    for it in range(1, max_iter + 1):
        assert As is not None and Bs is not None
        # backward Riccati pass; P = [[p00, p01], [p01, p11]], p = (g0, g1)
        p00, p01, p11 = np.full(nb, wq[-1]), np.zeros(nb), np.full(nb, wv[-1])
        g0, g1 = wq[-1] * e[:, -1, 0], wv[-1] * e[:, -1, 1]
        for k in range(L - 1, -1, -1):
            a00, a01, a10, a11 = As[:, k, 0, 0], As[:, k, 0, 1], As[:, k, 1, 0], As[:, k, 1, 1]
            b0, b1 = Bs[:, k, 0], Bs[:, k, 1]
            pb0 = p00 * b0 + p01 * b1
            pb1 = p01 * b0 + p11 * b1
            quu = ca + b0 * pb0 + b1 * pb1
            qu = ca * T[:, k] + b0 * g0 + b1 * g1
            qx0 = pb0 * a00 + pb1 * a10  # B' P A
            qx1 = pb0 * a01 + pb1 * a11
            inv = 1.0 / quu
            kff[:, k] = -qu * inv
            K0[:, k] = -qx0 * inv
            K1[:, k] = -qx1 * inv
            if k == 0:
                break
            # A' P A
            pa00 = p00 * a00 + p01 * a10
            pa01 = p00 * a01 + p01 * a11
            pa10 = p01 * a00 + p11 * a10
            pa11 = p01 * a01 + p11 * a11
            n00 = a00 * pa00 + a10 * pa10 - qx0 * qx0 * inv
            n01 = a00 * pa01 + a10 * pa11 - qx0 * qx1 * inv
            n11 = a01 * pa01 + a11 * pa11 - qx1 * qx1 * inv
            h0 = a00 * g0 + a10 * g1 - qx0 * qu * inv
            h1 = a01 * g0 + a11 * g1 - qx1 * qu * inv
            p00, p01, p11 = n00 + wq[k - 1], n01, n11 + wv[k - 1]
            g0, g1 = h0 + wq[k - 1] * e[:, k - 1, 0], h1 + wv[k - 1] * e[:, k - 1, 1]
        # forward pass of the LQ step
        du = np.empty((nb, L))
        d0 = np.zeros(nb)
        d1 = np.zeros(nb)
        for k in range(L):
            u = kff[:, k] + K0[:, k] * d0 + K1[:, k] * d1
            du[:, k] = u
            a00, a01, a10, a11 = As[:, k, 0, 0], As[:, k, 0, 1], As[:, k, 1, 0], As[:, k, 1, 1]
            b0, b1 = Bs[:, k, 0], Bs[:, k, 1]
            d0, d1 = a00 * d0 + a01 * d1 + b0 * u, a10 * d0 + a11 * d1 + b1 * u
        # stopping rule (the C kernel's): Gauss-Newton converges linearly; with rho the larger of
        # the last two ratios of full steps, the distance to the optimum after this step is about
        # s rho / (1 - rho); stop when that is below tol / 10 (or on a first step below tol / 10,
        # a step below tol / 1000, or a step below 10 tol that no longer shrinks or follows a
        # halved one: the rounding floor). A converged window takes its step without a cost
        # check: judging by the step actually taken would let the line search fake convergence
        # (near the optimum the cost's rounding noise, from the cancellation in e = yhat - y, can
        # exceed a good step's decrease and halve it away).
        steps = np.max(np.abs(du), axis=1) if nb else np.zeros(0)
        with np.errstate(divide="ignore", invalid="ignore"):  # inf / inf, 0 * inf: not yet known
            ratio = steps / prev
            rho = np.maximum(ratio, rprev)
            below = steps < 10.0 * tol_nm
            done = (
                ((it == 1) & (steps < 0.1 * tol_nm))
                | (steps < 1e-3 * tol_nm)
                | ((nfull >= 2) & (rho < 1.0) & (steps * rho < 0.1 * tol_nm * (1.0 - rho)))
                | ((it > 1) & below & ((nfull == 0) | ((nfull >= 2) & (rho >= 0.5))))  # the rounding floor
            )
        rprev = np.where(nfull >= 1, ratio, np.inf)
        prev = steps
        # accept the full step where the cost does not rise beyond its rounding noise, else
        # halve (up to 30 times)
        alpha = np.ones(nb)
        for _ in range(30):
            Tn = T + alpha[:, None] * du
            Xn, An, Bn = _rollout(cfg, dt, x0, Tn, jac=True, transition=transition)
            en = Xn - r
            cn = (wq * en[..., 0] ** 2 + wv * en[..., 1] ** 2).sum(axis=1) + ca * (Tn**2).sum(axis=1)
            nn = _cost_noise(wq, wv, en, r)
            worse = (cn > cost * (1.0 + 1e-14) + noise + nn + 1e-300) & ~done
            if not np.any(worse):
                break
            alpha = np.where(worse, 0.5 * alpha, alpha)
        nfull = np.where(alpha == 1.0, nfull + 1, 0)
        # windows that have converged keep their torques: each window's result then depends on
        # its own data only, never on which other windows share its batch
        keep = ~active
        Tn[keep], Xn[keep], en[keep], cn[keep], nn[keep] = T[keep], X[keep], e[keep], cost[keep], noise[keep]
        An[keep], Bn[keep] = As[keep], Bs[keep]
        T, X, As, Bs, e, cost, noise = Tn, Xn, An, Bn, en, cn, nn
        max_step = float(np.max(np.where(active, steps, 0.0))) if nb else 0.0
        active = active & ~done
        if not np.any(active):
            break
    return T, SolveInfo(it, max_step, not np.any(active))
