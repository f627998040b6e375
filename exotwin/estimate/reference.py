"""The reference solver: CasADi `nlpsol` with IPOPT, one window at a time (ground truth).

The window problem of Eq. 6 for both hips (4 states, 2 inputs) in single shooting with the
CasADi model of `exotwin.dynamics.casadi_step` (exact first and second derivatives), IPOPT
tolerance 1e-13, warm-started from the previous window's solution shifted by one step.
Slow (milliseconds per window) and independent of the fast solver's code.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from exotwin.dynamics import casadi_step
from exotwin.errors import ConvergenceError
from exotwin.estimate.config import EstimatorConfig

__all__ = ["KKT_TOL", "ReferenceSolver"]

FloatArray = npt.NDArray[np.float64]
KKT_TOL = 1e-9
"""Largest gradient of Eq. 6 (N·m-scaled cost per N·m) at which an IPOPT result that ended on a
precision-limit status is accepted as the optimum."""
_NEAR_OPTIMAL = ("Search_Direction_Becomes_Too_Small", "Solved_To_Acceptable_Level")


class ReferenceSolver:
    """IPOPT on each window.

    Args:
        cfg: estimator settings.
        dt: sample period, s.
        tol: IPOPT tolerance.
    """

    def __init__(self, cfg: EstimatorConfig, dt: float, tol: float = 1e-13) -> None:
        import casadi as ca

        self.cfg, self.dt = cfg, dt
        L = cfg.window
        F = casadi_step(cfg.params, dt, cfg.integrator, cfg.substeps)
        T = ca.SX.sym("T", 2, L)
        Y = ca.SX.sym("Y", 4, L + 1)  # measured [q_l, q_r, qd_l, qd_r] at t .. t+L
        yhat = Y[:, 0]
        J = 0
        for k in range(L):
            yhat = F(yhat, T[:, k])
            e = Y[:, k + 1] - yhat
            if k < L - 1:
                J += cfg.cq * (e[0] ** 2 + e[1] ** 2) + cfg.cv * (e[2] ** 2 + e[3] ** 2)
            else:
                J += cfg.cp * ca.sumsqr(e)
            J += cfg.ca * ca.sumsqr(T[:, k])
        x, p = ca.vec(T), ca.vec(Y)
        self._nlp = ca.nlpsol(
            "eq6",
            "ipopt",
            {"x": x, "p": p, "f": J},
            {"ipopt.tol": tol, "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0, "ipopt.max_iter": 500},
        )
        self.objective = ca.Function("J", [x, p], [J])
        self.gradient = ca.Function("dJ", [x, p], [ca.gradient(J, x)])
        self.L = L

    @staticmethod
    def pack(ref_left: FloatArray, ref_right: FloatArray) -> FloatArray:
        """(L+1, 2) [q, qd] per hip -> CasADi's column-major vec of Y (4, L+1)."""
        Y = np.stack([ref_left[:, 0], ref_right[:, 0], ref_left[:, 1], ref_right[:, 1]])
        return Y.reshape(-1, order="F")

    def solve_window(self, p: FloatArray, x0: FloatArray | None = None) -> tuple[FloatArray, dict[str, Any]]:
        """Solve one window; returns T (2, L) and IPOPT's stats."""
        sol = self._nlp(x0=np.zeros(2 * self.L) if x0 is None else x0, p=p)
        stats = self._nlp.stats()
        return np.asarray(sol["x"]).reshape(2, self.L, order="F"), stats

    def solve_series(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """Labels (N - L, 2) for a uniform series q, qd of shape (N, 2)."""
        n, L = q.shape[0], self.L
        out = np.empty((n - L, 2))
        x0 = None
        for t in range(n - L):
            left = np.stack([q[t : t + L + 1, 0], qd[t : t + L + 1, 0]], axis=1)
            right = np.stack([q[t : t + L + 1, 1], qd[t : t + L + 1, 1]], axis=1)
            p = self.pack(left, right)
            T, stats = self.solve_window(p, x0)
            if not stats["success"]:
                # at tol 1e-13 IPOPT can end on "search direction too small" at a point that is
                # optimal to double precision: accept it where the gradient (the whole KKT
                # condition of this unconstrained problem) vanishes
                grad = float(np.max(np.abs(self.gradient(T.reshape(-1, order="F"), p).full())))
                if stats["return_status"] not in _NEAR_OPTIMAL or not grad <= KKT_TOL:
                    raise ConvergenceError(
                        f"IPOPT failed on window {t}: {stats['return_status']} (largest gradient {grad:.2g}); "
                        "check the weights and the model parameters"
                    )
            out[t] = T[:, 0]
            shifted = np.concatenate([T[:, 1:], T[:, -1:]], axis=1)  # warm start: shift by one
            x0 = shifted.reshape(-1, order="F")
        return out
