"""Torque-label throughput: the naive approach, the reference solver and the fast solver on
the same simulated trajectory in the same run, with their ratios (one core).

    .venv/bin/python benchmarks/labels.py [--windows 20000] [--naive 15] [--reference 150]

* naive: what a researcher writes first: a CasADi `Opti` problem rebuilt and solved with IPOPT
  for every window (default IPOPT settings);
* reference: `exotwin.estimate.reference.ReferenceSolver` (one `nlpsol` built once, IPOPT tol
  1e-13, warm-started from the previous window);
* fast: `exotwin.estimate.estimate_labels` (Gauss-Newton + Riccati): the compiled C kernel
  (default) and the pure-numpy path (vectorised over windows).

Labels of the fast solver are compared with the reference's on the windows both solved.
Goal at L = 25: fast >= 250,000 windows/s and >= 5,000x the naive approach, within 1e-9 N·m.
"""

from __future__ import annotations

import argparse
import os
import time

for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

from exotwin.dynamics import casadi_step  # noqa: E402
from exotwin.estimate import EstimatorConfig, ckernel, estimate_labels  # noqa: E402
from exotwin.estimate.reference import ReferenceSolver  # noqa: E402
from exotwin.gait import SpeedSchedule  # noqa: E402
from exotwin.jobs.simulate import simulate  # noqa: E402
from exotwin.sim import TwinConfig  # noqa: E402


def naive(cfg: EstimatorConfig, q: np.ndarray, qd: np.ndarray, n: int) -> tuple[float, np.ndarray]:
    """Opti rebuilt per window."""
    L = cfg.window
    out = np.empty((n, 2))
    t0 = time.perf_counter()
    for t in range(n):
        F = casadi_step(cfg.params, 0.01, cfg.integrator, cfg.substeps)
        opti = ca.Opti()
        T = opti.variable(2, L)
        y = ca.vertcat(q[t, 0], q[t, 1], qd[t, 0], qd[t, 1])
        J = 0
        for k in range(L):
            y = F(y, T[:, k])
            m = ca.vertcat(q[t + k + 1, 0], q[t + k + 1, 1], qd[t + k + 1, 0], qd[t + k + 1, 1])
            e = m - y
            w = [cfg.cq, cfg.cq, cfg.cv, cfg.cv] if k < L - 1 else [cfg.cp] * 4
            J += sum(w[i] * e[i] ** 2 for i in range(4)) + cfg.ca * ca.sumsqr(T[:, k])
        opti.minimize(J)
        opti.solver("ipopt", {"print_time": 0}, {"print_level": 0, "sb": "yes"})
        out[t] = opti.solve().value(T)[:, 0]
    return time.perf_counter() - t0, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--windows", type=int, default=30000, help="windows for the fast solver")
    ap.add_argument("--naive", type=int, default=15, help="windows for the naive approach")
    ap.add_argument("--reference", type=int, default=150, help="windows for the reference solver")
    args = ap.parse_args()
    duration = args.windows / 100.0 + 5.0
    tr = simulate(
        TwinConfig(person="sagittal", schedule=SpeedSchedule.constant(1.2), duration_s=duration), progress=False
    )
    t, q, qd = tr.time_s, tr.motor_angle_rad, tr.motor_velocity_rad_s
    print(f"trajectory: {duration:g} s of simulated walking at 1.2 m/s (noisy sensors), 100 Hz, both hips")
    print(f"integrator {EstimatorConfig().integrator} with {EstimatorConfig().substeps} sub-steps (the default)")
    print(f"C kernel: {ckernel.lanes()} SIMD lanes (windows in flight at once) on this CPU; one core")
    print(
        f"{'L':>3s} {'naive win/s':>12s} {'reference win/s':>16s} {'numpy win/s':>12s} {'C win/s':>10s} {'C/naive':>8s} {'C/ref':>6s} {'max |fast-ref| N·m':>19s}"
    )
    for L in (10, 25, 50):
        cfg = EstimatorConfig(window=L)
        n_fast = min(args.windows, len(t) - L)
        fast_rate = 0.0
        for _ in range(3):  # best of three: the first also compiles/loads the kernel
            fast = estimate_labels(t[: n_fast + L], q[: n_fast + L], qd[: n_fast + L], cfg, engine="c")
            fast_rate = max(fast_rate, fast.windows / fast.seconds)
        n_np = min(n_fast, 4000)
        slow = estimate_labels(t[: n_np + L], q[: n_np + L], qd[: n_np + L], cfg, batch=8192, engine="numpy")
        numpy_rate = slow.windows / slow.seconds
        rs = ReferenceSolver(cfg, 0.01)
        n_ref = args.reference
        t0 = time.perf_counter()
        ref = rs.solve_series(q[: n_ref + L], qd[: n_ref + L])
        ref_rate = n_ref / (time.perf_counter() - t0)
        naive_s, naive_labels = naive(cfg, q, qd, args.naive)
        naive_rate = args.naive / naive_s
        diff = max(
            float(np.max(np.abs(fast.torque_nm[:n_ref] - ref))), float(np.max(np.abs(slow.torque_nm[:n_ref] - ref)))
        )
        print(
            f"{L:3d} {naive_rate:12.1f} {ref_rate:16.1f} {numpy_rate:12.0f} {fast_rate:10.0f} {fast_rate / naive_rate:8.0f} {fast_rate / ref_rate:6.0f} {diff:19.2e}"
        )
        del naive_labels
    print("goal at L = 25: fast >= 250,000 windows/s, >= 5,000x naive, max |fast - reference| <= 1e-9 N·m")


if __name__ == "__main__":
    main()
