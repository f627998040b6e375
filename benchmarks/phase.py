"""Gait phase from the device's own sensors against the twin's truth (exotwin.gait.phase).

    .venv/bin/python benchmarks/phase.py [--seed 11] [--json docs/results/phase.json]
                                         [--figure docs/results/figures/phase.png]

Simulates the twin (motors at zero torque, sensor noise on unless stated) and estimates the
phase of both legs from the motor angles and velocities only:

* offline RMS: circular phase error, % of the cycle, over the ticks where the treadmill speed is
  at least 0.3 m/s (full gait) and the estimate is not NaN; coverage: share of those ticks
  with an estimate;
* online RMS: the same for the causal estimator, leaving out the first three true strides after
  every start of walking (the run's start, the restart after a stop);
* event timing: |estimated - true heel strike|, median and 95th percentile, ms (offline
  strides; the online column uses the wraps of the online phase);
* standing (speed <= 0.05 m/s): share of ticks on which the estimator says "no gait" (both legs
  NaN), how long after the stop it says so, and how long after the restart (speed >= 0.3 m/s)
  the online phase comes back.

Goals: offline RMS <= 1.5 %, online <= 3 %, event timing median <= 20 ms, "no gait" while
standing. Two more tables: the same runs cleaner and dirtier (sensor noise off, extra white
noise, a more variable gait), and gaits outside the walking calibration, with the walking
constants and with constants from that mode's own normative curve (`calibrate_offsets`).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from exotwin.gait import GaitPlanner, SpeedSchedule, Subject, Terrain, sample_subject
from exotwin.gait.phase import (
    PhaseConfig,
    calibrate_offsets,
    offline_phase,
    stride_events,
)
from exotwin.gait.phase_online import OnlinePhaseEstimator, online_phase
from exotwin.jobs.simulate import simulate
from exotwin.sim import TwinConfig
from exotwin.sim.sensors import SensorConfig

SCHEDULE = "0:0.8,10:1.4,20:0,26:1.0"
WALKING_M_S = 0.3  # speed from which the planner's gait activity is 1
STANDING_M_S = 0.05  # speed up to which it is 0


def cases(seed: int) -> dict[str, TwinConfig]:
    """The benchmark's runs (30 s each, the schedule 40 s)."""
    base = TwinConfig(person="sagittal", duration_s=30.0, seed=seed)
    out = {f"walk {v:g} m/s": replace(base, schedule=SpeedSchedule.constant(v)) for v in (0.6, 1.0, 1.4)}
    out["speed changes + stop"] = replace(base, schedule=SpeedSchedule.parse(SCHEDULE), duration_s=40.0)
    out["incline 5 deg"] = replace(base, terrain=Terrain.parse("incline:5"))
    out["stairs up"] = replace(base, terrain=Terrain.parse("stairs-up"))
    for i in (1, 2, 3, 4, 5):
        out[f"subject {i} (held out)"] = replace(base, subject=sample_subject(i, seed))
    return out


def variants(seed: int) -> dict[str, tuple[TwinConfig, float, float]]:
    """Cleaner and dirtier versions of two runs: (config, extra angle noise rad, extra velocity noise rad/s)."""
    walk = TwinConfig(person="sagittal", duration_s=30.0, seed=seed)
    sched = replace(walk, schedule=SpeedSchedule.parse(SCHEDULE), duration_s=40.0)
    variable = Subject(stride_cv=0.05, amplitude_cv=0.08, asymmetry=0.08)
    out: dict[str, tuple[TwinConfig, float, float]] = {}
    for name, cfg in (("1.0 m/s", walk), ("schedule", sched)):
        out[f"{name}: sensor noise off"] = (replace(cfg, sensors=SensorConfig(enabled=False)), 0.0, 0.0)
        out[f"{name}: sensor noise on (default)"] = (cfg, 0.0, 0.0)
        out[f"{name}: + 0.5 deg, 0.1 rad/s white noise"] = (cfg, np.deg2rad(0.5), 0.1)
        out[f"{name}: + 1 deg, 0.3 rad/s white noise"] = (cfg, np.deg2rad(1.0), 0.3)
        out[f"{name}: + 2 deg, 0.5 rad/s white noise"] = (cfg, np.deg2rad(2.0), 0.5)
        out[f"{name}: variable gait (stride cv 5 %, amplitude cv 8 %, asymmetry 8 %)"] = (
            replace(cfg, subject=variable),
            0.0,
            0.0,
        )
    return out


def _circ(e: np.ndarray) -> np.ndarray:
    return (e + 0.5) % 1.0 - 0.5


def _wraps(t: np.ndarray, ph: np.ndarray) -> np.ndarray:
    """Times where a phase series wraps from near 1 to near 0 (linear between samples), s."""
    ok = np.isfinite(ph[:-1]) & np.isfinite(ph[1:])
    i = np.flatnonzero(ok & (np.diff(ph) < -0.5))
    p0, p1 = ph[i], ph[i + 1] + 1.0
    return t[i] + (1.0 - p0) / (p1 - p0) * (t[i + 1] - t[i])


def _timing_ms(estimated: np.ndarray, truth: np.ndarray, t_ok: np.ndarray) -> np.ndarray:
    """|estimated - nearest true| for estimated events at full gait, ms."""
    if estimated.size == 0 or truth.size == 0:
        return np.zeros(0)
    estimated = estimated[np.interp(estimated, t_ok[0], t_ok[1]) > 0.5]
    j = np.clip(np.searchsorted(truth, estimated), 1, truth.size - 1)
    near = np.where(np.abs(truth[j] - estimated) < np.abs(truth[j - 1] - estimated), truth[j], truth[j - 1])
    return 1e3 * np.abs(near - estimated)


def _stat(f: Any, x: np.ndarray) -> float | None:
    """f over the finite values of x; None when there are none."""
    x = x[np.isfinite(x)]
    return float(f(x)) if x.size else None


def evaluate(
    t: np.ndarray,
    q: np.ndarray,
    v: np.ndarray,
    truth: np.ndarray,
    speed: np.ndarray,
    config: PhaseConfig | None = None,
) -> dict[str, float | None]:
    """All metrics of one run (module docstring)."""
    walk = speed >= WALKING_M_S
    stand = speed <= STANDING_M_S
    off = offline_phase(t, q, v, config)
    on = online_phase(t, q, v, config)
    settled = np.zeros_like(truth, dtype=bool)
    onsets = np.flatnonzero(np.diff(np.concatenate([[0], walk.astype(int)])) == 1)
    for leg in range(2):
        hs = np.flatnonzero(np.diff(truth[:, leg]) < -0.5) + 1
        keep = walk.copy()
        for o in onsets:
            later = hs[hs > o]
            keep[o : later[2] if later.size > 2 else len(t)] = False
        settled[:, leg] = keep
    full = np.repeat(walk[:, None], 2, axis=1)
    e_off = _circ(off - truth)[full]
    e_on = _circ(on - truth)[settled]
    ev = stride_events(t, q, v, config)
    full_gait = (t, walk.astype(float))
    off_ms = np.concatenate(
        [_timing_ms(ev[leg].heel_strike_s, _wraps(t, truth[:, leg]), full_gait) for leg in range(2)]
    )
    on_ms = np.concatenate(
        [
            _timing_ms(_wraps(t, on[:, leg])[_wraps(t, on[:, leg]) > 0], _wraps(t, truth[:, leg]), full_gait)
            for leg in range(2)
        ]
    )

    def rms(e: np.ndarray) -> float:
        e = e[np.isfinite(e)]
        return float(100.0 * np.sqrt(np.mean(e**2))) if e.size else float("nan")

    out: dict[str, float | None] = {
        "offline_rms_pct": rms(e_off),
        "offline_bias_pct": _stat(np.mean, 100.0 * e_off),
        "offline_coverage": float(np.mean(np.isfinite(e_off))),
        "online_rms_pct": rms(e_on),
        "online_bias_pct": _stat(np.mean, 100.0 * e_on),
        "online_max_pct": _stat(np.max, 100.0 * np.abs(e_on)),
        "online_coverage": float(np.mean(np.isfinite(e_on))),
        "event_median_ms": _stat(np.median, off_ms),
        "event_p95_ms": _stat(lambda x: np.percentile(x, 95), off_ms),
        "online_event_median_ms": _stat(np.median, on_ms),
        "standing_no_gait_online": None,
        "standing_no_gait_offline": None,
        "no_gait_after_stop_s": None,
        "phase_after_restart_s": None,
    }
    if stand.any():
        none_on = np.all(np.isnan(on), axis=1)
        out["standing_no_gait_online"] = float(np.mean(none_on[stand]))
        out["standing_no_gait_offline"] = float(np.mean(np.all(np.isnan(off), axis=1)[stand]))
        i_stop = int(np.flatnonzero(stand)[0])
        j = np.flatnonzero(none_on[i_stop:])
        out["no_gait_after_stop_s"] = float(t[i_stop + j[0]] - t[i_stop]) if j.size else None
        restart = onsets[onsets > i_stop]
        if restart.size:
            k = np.flatnonzero(np.isfinite(on[restart[0] :]).any(axis=1))
            out["phase_after_restart_s"] = float(t[restart[0] + k[0]] - t[restart[0]]) if k.size else None
    return out


def other_modes(seed: int) -> dict[str, tuple[TwinConfig, str, str, float]]:
    """Gaits outside the walking calibration: (config, task, terrain, speed of its normative curve)."""
    base = TwinConfig(person="sagittal", duration_s=30.0, seed=seed)
    return {
        "walk 0.4 m/s": (replace(base, schedule=SpeedSchedule.constant(0.4)), "walk", "level", 1.0),
        "walk 2.0 m/s": (replace(base, schedule=SpeedSchedule.constant(2.0)), "walk", "level", 1.0),
        "incline -5 deg": (replace(base, terrain=Terrain.parse("incline:-5")), "walk", "level", 1.0),
        "stairs down": (replace(base, terrain=Terrain.parse("stairs-down")), "walk", "stairs-down", 1.0),
        "run 3 m/s": (replace(base, task="run", schedule=SpeedSchedule.constant(3.0)), "run", "level", 3.0),
    }


def normative_config(task: str, terrain: str, speed: float) -> PhaseConfig:
    """Phase constants from the planner's normative curve of a mode (nominal subject, no
    stride-to-stride variation, 100 Hz), as EXTENSION_PHASE / OSCILLATOR_PHASE are for walking."""
    planner = GaitPlanner(Subject(stride_cv=0.0, amplitude_cv=0.0), task, Terrain.parse(terrain),
                          SpeedSchedule.constant(speed), 30.0)  # fmt: skip
    t = np.round(np.arange(0.0, 30.0, 0.01), 10)
    q, phase, _ = planner.positions(t)
    ext, osc = calibrate_offsets(t, q[:, 6], phase[:, 1])
    return PhaseConfig(extension_phase=round(ext, 4), oscillator_phase=round(osc, 4))


def run(
    cfg: TwinConfig,
    angle_noise: float = 0.0,
    velocity_noise: float = 0.0,
    seed: int = 0,
    config: PhaseConfig | None = None,
) -> dict[str, Any]:
    tr = simulate(cfg, out=None, progress=False)
    q, v = tr.motor_angle_rad.copy(), tr.motor_velocity_rad_s.copy()
    if angle_noise or velocity_noise:
        rng = np.random.default_rng(seed)
        q += rng.normal(0.0, angle_noise, q.shape)
        v += rng.normal(0.0, velocity_noise, v.shape)
    return {"trace": tr, "q": q, "v": v, "metrics": evaluate(tr.time_s, q, v, tr.phase, tr.speed_m_s, config)}


def _fmt(x: float | None, spec: str) -> str:
    return "-" if x is None or not np.isfinite(x) else format(x, spec)


def table(rows: dict[str, dict[str, float | None]]) -> str:
    head = (
        "| case | offline RMS, % | offline coverage | online RMS, % | online max, % | online coverage "
        "| event timing median (p95), ms | online heel strike median, ms |"
    )
    lines = [head, "|" + "---|" * 8]
    for name, m in rows.items():
        lines.append(
            f"| {name} | {_fmt(m['offline_rms_pct'], '.2f')} | {_fmt(m['offline_coverage'], '.2f')} "
            f"| {_fmt(m['online_rms_pct'], '.2f')} | {_fmt(m['online_max_pct'], '.1f')} "
            f"| {_fmt(m['online_coverage'], '.2f')} | {_fmt(m['event_median_ms'], '.1f')} "
            f"({_fmt(m['event_p95_ms'], '.1f')}) | {_fmt(m['online_event_median_ms'], '.1f')} |"
        )
    return "\n".join(lines)


def tick_cost_us(t: np.ndarray, q: np.ndarray, v: np.ndarray) -> float:
    """Median wall time of one `OnlinePhaseEstimator.update`, microseconds."""
    est = OnlinePhaseEstimator()
    costs = np.empty(len(t))
    for i in range(len(t)):
        t0 = time.perf_counter()
        est.update(float(t[i]), q[i], v[i])
        costs[i] = time.perf_counter() - t0
    return float(1e6 * np.median(costs))


def figure(path: Path, sched: dict[str, Any], rows: dict[str, dict[str, float | None]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = sched["trace"]
    t, truth = tr.time_s, tr.phase[:, 1]
    off = offline_phase(t, sched["q"], sched["v"])[:, 1]
    on = online_phase(t, sched["q"], sched["v"])[:, 1]
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(10, 7.5), gridspec_kw={"height_ratios": [1.1, 1]})
    win = (t >= 17.0) & (t <= 33.0)
    stand = tr.speed_m_s <= STANDING_M_S

    def broken(ph: np.ndarray) -> np.ndarray:  # no vertical line at each wrap
        out = ph[win].copy()
        out[1:][np.diff(out) < -0.5] = np.nan
        return out

    ax.fill_between(t[win], 0, 1, where=stand[win], color="0.85", label="standing (speed <= 0.05 m/s)")
    ax.plot(t[win], broken(truth), color="k", lw=2.5, label="twin truth")
    ax.plot(t[win], broken(off), color="tab:blue", lw=1.2, label="offline (extension events)")
    ax.plot(t[win], broken(on), color="tab:orange", lw=1.2, ls="--", label="online (adaptive oscillator)")
    ax.set_ylim(0.0, 1.3)
    ax.set_yticks([0.0, 0.25, 0.5, 0.75, 1.0])
    ax2 = ax.twinx()
    ax2.plot(t[win], tr.speed_m_s[win], color="tab:green", lw=1, alpha=0.6)
    ax2.set_ylim(0.0, 1.3 * 1.5)
    ax2.set_ylabel("treadmill speed, m/s", color="tab:green")
    ax.set_xlabel("time, s")
    ax.set_ylabel("right-leg gait phase")
    ax.set_title(f"schedule {SCHEDULE}: 1.4 m/s, stop at 20 s, 1.0 m/s from 26 s")
    ax.legend(loc="upper left", fontsize=8, ncols=4)
    names = list(rows)
    x = np.arange(len(names))
    bx.bar(x - 0.2, [rows[n]["offline_rms_pct"] or 0 for n in names], 0.4, label="offline (this twin)")
    bx.bar(x + 0.2, [rows[n]["online_rms_pct"] or 0 for n in names], 0.4, label="online (this twin)")
    bx.axhline(5.04, color="tab:red", ls=":", label="CNN, 5 locomotion modes (Kang et al. 2021)")
    bx.axhspan(2.73, 3.22, color="tab:purple", alpha=0.15, label="TCN-transformer (Ji et al. 2025)")
    bx.set_xticks(x, names, rotation=25, ha="right", fontsize=8)
    bx.set_ylabel("phase RMS error, % of cycle")
    bx.set_title("the twin (sensor noise on) against published estimators on people", fontsize=10)
    bx.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=11, help="run and population seed (the estimator was tuned on seed 3)")
    ap.add_argument("--json", type=Path, default=None, help="write the numbers here")
    ap.add_argument("--figure", type=Path, default=None, help="write the figure here (PNG)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    results: dict[str, dict[str, Any]] = {name: run(cfg) for name, cfg in cases(args.seed).items()}
    rows = {name: r["metrics"] for name, r in results.items()}
    print("Phase from motor angle + velocity vs the twin's truth (noise on), RMS in % of the cycle")
    print(table(rows))
    sched = rows["speed changes + stop"]
    print(
        f"standing: online says no gait on {100 * (sched['standing_no_gait_online'] or 0):.0f} % of the standing ticks "
        f"(from {_fmt(sched['no_gait_after_stop_s'], '.2f')} s after the stop), offline on "
        f"{100 * (sched['standing_no_gait_offline'] or 0):.0f} %; online phase back {_fmt(sched['phase_after_restart_s'], '.2f')} s "
        "after the restart reaches 0.3 m/s"
    )
    var_rows = {
        name: run(cfg, qn, vn, seed=args.seed)["metrics"] for name, (cfg, qn, vn) in variants(args.seed).items()
    }
    print("\nHow clean the twin is: the same runs with the sensor noise off, extra white noise, a more variable gait")
    print(table(var_rows))
    mode_rows: dict[str, dict[str, float | None]] = {}
    mode_constants: dict[str, dict[str, float]] = {}
    for name, (cfg, task, terrain, speed) in other_modes(args.seed).items():
        mode_rows[f"{name}: walking constants"] = run(cfg)["metrics"]
        if (task, terrain) != ("walk", "level"):
            own = normative_config(task, terrain, speed)
            mode_constants[name] = {"extension_phase": own.extension_phase, "oscillator_phase": own.oscillator_phase}
            mode_rows[f"{name}: its own normative constants"] = run(cfg, config=own)["metrics"]
    print(
        "\nOutside the calibration: slower, faster, downhill, other modes (constants from the 1.0 m/s walk, or the mode's own)"
    )
    print(table(mode_rows))
    ref = results["walk 1 m/s"]
    cost = tick_cost_us(ref["trace"].time_s, ref["q"], ref["v"])
    print(f"\nonline update: median {cost:.0f} us per tick (both legs), one core")
    print(f"benchmark wall time {time.perf_counter() - t0:.0f} s")
    if args.json is not None:
        payload = {
            "seed": args.seed,
            "schedule": SCHEDULE,
            "cases": rows,
            "variants": var_rows,
            "other_modes": mode_rows,
            "mode_constants": mode_constants,
            "online_update_median_us": cost,
            "published": {
                "Kang et al. 2021 (CNN, hip exoskeleton, multimodal)": 5.04,
                "Ji et al. 2025 (TCN-transformer), stable terrain": 2.73,
                "Ji et al. 2025 (TCN-transformer), terrain transitions": 3.22,
            },
        }
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(payload, indent=2) + "\n")
    if args.figure is not None:
        figure(args.figure, results["speed changes + stop"], rows)


if __name__ == "__main__":
    main()
