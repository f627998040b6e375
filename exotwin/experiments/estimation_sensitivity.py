"""The estimator's sensitivity study and figures (docs/estimation.md).

Simulated level walking of the nominal subject (the sagittal person, `PERSON`) at 0.6, 1.0
and 1.4 m/s (30 s each, sensor noise on), labelled with the default estimator and with one
setting changed at a time:

* integrator: euler / semi-implicit / rk4 (1, 2, 4 sub-steps) against RK4 with 16 sub-steps
  (the continuous-time model to within rounding);
* gravity sign: Eq. 1 (restoring) against the sign printed in Eq. 4;
* window L: 5 .. 100 against L = 100;
* each weight (Cq, Cv, Cp, Ca) scaled by 1/4 .. 4.

Writes estimation_sensitivity.json and figures/labels_vs_phase.png,
figures/estimation_sensitivity.png in the results folder.

    exotwin experiment estimation-sensitivity [--out DIR]
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from exotwin.dynamics import ExoParams
from exotwin.estimate import EstimatorConfig, estimate_labels
from exotwin.experiments._common import parse_args
from exotwin.gait import SpeedSchedule
from exotwin.gait.analysis import phase_binned
from exotwin.jobs.simulate import simulate
from exotwin.sim import TwinConfig

SPEEDS = (0.6, 1.0, 1.4)
PERSON = "sagittal"
"""The person docs/results/estimation_sensitivity.json (docs/estimation.md) was measured on (named, not the default, so that
it stays reproducible)."""


def labels(trace, cfg: EstimatorConfig) -> np.ndarray:  # type: ignore[no-untyped-def]
    return estimate_labels(trace.time_s, trace.motor_angle_rad, trace.motor_velocity_rad_s, cfg).torque_nm


def rel_rms(a: np.ndarray, b: np.ndarray) -> float:
    n = min(len(a), len(b))
    return float(np.sqrt(np.mean((a[:n] - b[:n]) ** 2)) / np.sqrt(np.mean(b[:n] ** 2)))


def zero_crossing_gap_s(trace, lab: np.ndarray) -> float:  # type: ignore[no-untyped-def]
    """Median time from each extremum of the right hip angle to the nearest label zero crossing."""
    n = len(lab)
    qd = trace.motor_velocity_rad_s[:n, 1]
    keep = trace.time_s[1:n] >= 2.0
    ext = np.flatnonzero(keep & (np.sign(qd[1:]) != np.sign(qd[:-1])) & (np.abs(np.diff(qd)) < 1.0))
    zc = np.flatnonzero(np.sign(lab[1:, 1]) != np.sign(lab[:-1, 1]))
    if len(ext) == 0 or len(zc) == 0:
        return float("nan")
    return float(np.median([np.min(np.abs(zc - e)) for e in ext]) * 0.01)


def corr_inverse_dynamics(trace, lab: np.ndarray, cfg: EstimatorConfig) -> float:  # type: ignore[no-untyped-def]
    """Correlation of the right-hip labels with the model's inverse dynamics M qdd + K1 qd + G sin q."""
    p = cfg.params
    n = len(lab)
    q, v = trace.motor_angle_rad[:n, 1], trace.motor_velocity_rad_s[:n, 1]
    tid = p.inertia_kg_m2 * np.gradient(v, 0.01) + p.viscous_nms_rad * v + p.gravity_sign * p.gravity_nm * np.sin(q)
    return float(np.corrcoef(lab[:, 1], tid)[0, 1])


def main(argv: Sequence[str] | None = None) -> None:
    _, results = parse_args(__doc__, argv)
    traces = {
        v: simulate(
            TwinConfig(schedule=SpeedSchedule.constant(v), duration_s=30.0, seed=1, person=PERSON), progress=False
        )
        for v in SPEEDS
    }
    base = EstimatorConfig()
    out: dict[str, Any] = {"person": PERSON, "defaults": base.to_dict()}
    default_labels = {v: labels(tr, base) for v, tr in traces.items()}
    out["peak_abs_label_nm"] = {f"{v}": float(np.percentile(np.abs(lab), 99)) for v, lab in default_labels.items()}

    exact_cfg = replace(base, integrator="rk4", substeps=16)
    exact = {v: labels(tr, exact_cfg) for v, tr in traces.items()}
    integ: dict[str, object] = {}
    for name, cfg in [("euler", replace(base, integrator="euler")), ("semi-implicit", replace(base, integrator="semi-implicit")),
                      ("rk4 x1", replace(base, substeps=1)), ("rk4 x2 (default)", base), ("rk4 x4", replace(base, substeps=4))]:  # fmt: skip
        integ[name] = {
            f"{v}": rel_rms(labels(tr, cfg) if cfg != base else default_labels[v], exact[v]) for v, tr in traces.items()
        }
    out["integrator_rel_rms_vs_continuous"] = integ

    flipped = replace(base, params=ExoParams(gravity_sign=-1.0))
    out["gravity_sign_rel_rms"] = {f"{v}": rel_rms(labels(tr, flipped), default_labels[v]) for v, tr in traces.items()}

    windows = [5, 10, 15, 25, 40, 60, 100, 200]
    tr = traces[1.0]
    lab_L = {L: labels(tr, replace(base, window=L)) for L in windows}
    out["window_rel_rms_vs_L200"] = {str(L): rel_rms(lab_L[L], lab_L[200]) for L in windows}
    out["window_zero_crossing_gap_s"] = {str(L): zero_crossing_gap_s(tr, lab_L[L]) for L in windows}
    out["window_corr_with_inverse_dynamics"] = {str(L): corr_inverse_dynamics(tr, lab_L[L], base) for L in windows}
    out["window_peak_nm"] = {str(L): float(np.percentile(np.abs(lab_L[L]), 99)) for L in windows}

    factors = [0.25, 0.5, 1.0, 2.0, 4.0]
    weights: dict[str, dict[str, float]] = {}
    for name in ("cq", "cv", "cp", "ca"):
        weights[name] = {}
        for f in factors:
            cfg = replace(base, **{name: getattr(base, name) * f})
            weights[name][str(f)] = rel_rms(labels(tr, cfg), default_labels[1.0])
    out["weight_rel_rms_vs_default"] = weights
    weight_peak = {name: {str(f): float(np.percentile(np.abs(labels(tr, replace(base, **{name: getattr(base, name) * f}))), 99))
                          for f in factors} for name in ("cq", "cv", "cp", "ca")}  # fmt: skip
    out["weight_peak_nm"] = weight_peak

    results.json("estimation_sensitivity.json", out)

    # labels vs gait phase at three speeds, with the hip angle
    fig, axes = plt.subplots(1, 3, figsize=(14, 4), dpi=110, sharey=True)
    for ax, v in zip(axes, SPEEDS, strict=True):
        trv = traces[v]
        lab = default_labels[v][:, 1]
        n = len(lab)
        keep = trv.time_s[:n] >= 2.0
        c, m, s = phase_binned(trv.phase[:n][keep, 1], lab[keep], 50)
        ax.plot(100 * c, m, color="C3", label="label (right hip)")
        ax.fill_between(100 * c, m - s, m + s, color="C3", alpha=0.2)
        ax2 = ax.twinx()
        c, m, _ = phase_binned(trv.phase[:n][keep, 1], np.rad2deg(trv.motor_angle_rad[:n][keep, 1]), 50)
        ax2.plot(100 * c, m, color="0.4", ls="--", label="hip angle")
        ax2.set_ylim(-30, 45)
        ax2.set_ylabel("hip angle, deg")
        ax.axhline(0, color="0.7", lw=0.8)
        ax.set_title(f"{v:.1f} m/s")
        ax.set_xlabel("gait cycle, % (right heel strike = 0)")
    axes[0].set_ylabel("estimated assistance torque, N·m")
    axes[0].legend(loc="upper left")
    fig.tight_layout()
    results.figure(fig, "labels_vs_phase.png")

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), dpi=110)
    axes[0].plot(windows, [out["window_peak_nm"][str(L)] for L in windows], "o-", label="99th pct |label|, N·m")
    axes[0].plot(
        windows,
        [out["window_corr_with_inverse_dynamics"][str(L)] for L in windows],
        "s-",
        label="corr. with M qdd + K1 qd + G sin q",
    )
    axes[0].set(xscale="log", xlabel="window L, steps (100 Hz)", title="Labels vs window length (1.0 m/s)")
    axes[0].axvline(25, color="0.6", ls=":")
    axes[0].legend()
    for name in ("cq", "cv", "cp", "ca"):
        axes[1].plot(factors, [weights[name][str(f)] for f in factors], "o-", label=name)
    axes[1].set(
        xscale="log",
        xlabel="weight / default",
        ylabel="relative RMS change of the labels",
        title="Labels vs each weight",
    )
    axes[1].legend()
    fig.tight_layout()
    results.figure(fig, "estimation_sensitivity.png")
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
