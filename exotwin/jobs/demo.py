"""`exotwin demo`: the end-to-end job on built-in defaults, with the default person (MyoLeg, the
3D musculoskeletal person; `exotwin.sim.config.DEFAULT_PERSON`).

1. Simulates the nominal person at 0.6, 1.0 and 1.4 m/s and a small population at 1.0 m/s with
   the motors at zero torque, records each run to MCAP and labels it with the estimator (paper
   Eq. 6; the labelled copies carry /exo/torque_label); a figure of hip angle and label against
   gait phase. The table's human hip moment is the peak of both hips' columns, found by name.
2. Builds a small labelled dataset (6 subjects x 6 tasks x 0.3 min), trains a small TCN on
   subjects 1-5 (1.75 min).
3. Runs Assist on (the TCN through `AssistController` and `run_loop`) against Zero torque in the
   twin with the person's 80 muscles (`TwinConfig(muscles=True)`) for subject 6 (held out): hip
   torque and positive hip work, gross and net metabolic rate (W/kg,
   `exotwin.jobs.conditions.physiology_metrics`) and their relative change, and the online R².
4. Writes a Rerun recording (`demo.rrd`) of the three speeds and the assisted run, and prints a
   summary and where everything is.

About 3.5 minutes on a 2-core x86 VM shared with other work (212 s; `--quick`: about 25 s).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exotwin.estimate import estimate_labels
from exotwin.gait import SpeedSchedule, sample_subject
from exotwin.gait.analysis import cadence_from_phase, hip_range_of_motion_deg, phase_binned
from exotwin.io import copy_with_labels, read_recording
from exotwin.jobs.conditions import hip_columns
from exotwin.jobs.simulate import simulate
from exotwin.sim import TwinConfig

__all__ = ["DemoRow", "run_demo"]

SPEEDS_M_S = (0.6, 1.0, 1.4)


@dataclass(frozen=True)
class DemoRow:
    """One line of the demo's summary."""

    name: str
    subject: int
    speed_m_s: float
    cadence_spm: float
    hip_rom_deg: float
    peak_human_hip_nm: float
    rms_interaction_nm: float
    peak_label_nm: float
    path: Path


def _row(name: str, subject: int, speed: float, path: Path) -> DemoRow:
    rec = read_recording(path)
    assert rec.label_nm is not None
    settle = rec.time_s >= 2.0  # skip the first two seconds (start-up transient)
    assert rec.phase is not None and rec.human_torque_nm is not None and rec.interaction_torque_nm is not None
    assert rec.motor_angle_rad is not None
    hips = hip_columns(rec.human_torque_nm.shape[1], rec.human_joint_names)  # either person's, by name
    return DemoRow(
        name,
        subject,
        speed,
        cadence_from_phase(rec.time_s[settle], rec.phase[settle, 1]),
        hip_range_of_motion_deg(rec.motor_angle_rad[settle, 1]),
        float(np.max(np.abs(rec.human_torque_nm[settle][:, hips]))),
        float(np.sqrt(np.mean(rec.interaction_torque_nm[settle] ** 2))),
        float(np.nanpercentile(np.abs(rec.label_nm[settle]), 99)),
        path,
    )


def _figure(rows: list[DemoRow], out: Path) -> Path | None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.0), dpi=120)
    for row in rows:
        if row.subject != 0:
            continue
        rec = read_recording(row.path)
        assert rec.phase is not None and rec.motor_angle_rad is not None and rec.label_nm is not None
        keep = (rec.time_s >= 2.0) & np.isfinite(rec.label_nm[:, 1])
        centres, mean, std = phase_binned(rec.phase[keep, 1], np.rad2deg(rec.motor_angle_rad[keep, 1]), bins=50)
        line = ax.plot(100 * centres, mean, label=f"{row.speed_m_s:.1f} m/s")[0]
        ax.fill_between(100 * centres, mean - std, mean + std, color=line.get_color(), alpha=0.2)
        centres, mean, std = phase_binned(rec.phase[keep, 1], rec.label_nm[keep, 1], bins=50)
        bx.plot(100 * centres, mean, color=line.get_color(), label=f"{row.speed_m_s:.1f} m/s")
        bx.fill_between(100 * centres, mean - std, mean + std, color=line.get_color(), alpha=0.2)
    for a in (ax, bx):
        a.axhline(0.0, color="0.6", lw=0.8)
        a.set_xlabel("gait cycle, % (right heel strike = 0)")
        a.legend()
    ax.set_ylabel("right hip motor angle, deg (flexion +)")
    ax.set_title("Simulated hip angle vs gait phase (mean ± s.d.)")
    bx.set_ylabel("estimated assistance torque, N·m")
    bx.set_title("Torque labels (paper Eq. 6) vs gait phase")
    fig.tight_layout()
    path = out / "hip_angle_vs_phase.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def run_demo(out: Path, quick: bool = False) -> list[DemoRow]:
    """Run the demo into folder `out`; returns the summary rows.

    This Python API writes into `out` whatever it holds, replacing the demo's files of the same
    names (each written beside its target and renamed over it when complete; the dataset of the
    same settings is continued); `exotwin demo` refuses a folder that holds files unless
    `--force`, and without `--out` picks a free out/demo-N.

    Args:
        out: output folder (created).
        quick: shorter runs, one population subject, a tiny dataset and model (the tests' version).
    """
    out.mkdir(parents=True, exist_ok=True)
    duration = 6.0 if quick else 30.0
    population = (1,) if quick else (1, 2, 3, 4)
    t0 = time.perf_counter()
    jobs = [(f"walk_{v:.1f}", 0, v) for v in SPEEDS_M_S] + [(f"subject_{s}_walk_1.0", s, 1.0) for s in population]
    rows = []
    for i, (name, subject, speed) in enumerate(jobs, 1):
        print(f"[{i}/{len(jobs)}] simulating {name}: subject {subject}, {speed:.1f} m/s, {duration:g} s", flush=True)
        cfg = TwinConfig(
            subject=sample_subject(subject, seed=0), schedule=SpeedSchedule.constant(speed), duration_s=duration, seed=0
        )
        raw = out / f"{name}.mcap"
        simulate(cfg, raw, progress=False)
        rec = read_recording(raw)
        assert rec.motor_angle_rad is not None and rec.motor_velocity_rad_s is not None
        labels = estimate_labels(rec.time_s, rec.motor_angle_rad, rec.motor_velocity_rad_s)
        path = out / f"{name}_labelled.mcap"
        copy_with_labels(raw, path, labels.time_s, labels.torque_nm)
        raw.unlink()
        rows.append(_row(name, subject, speed, path))
    figure = _figure(rows, out)
    wall = time.perf_counter() - t0
    print()
    print(
        f"{'run':24s} {'speed':>6s} {'cadence':>9s} {'hip ROM':>8s} {'human hip':>10s} {'cuff RMS':>9s} {'label p99':>10s}"
    )
    print(f"{'':24s} {'m/s':>6s} {'steps/min':>9s} {'deg':>8s} {'peak N·m':>10s} {'N·m':>9s} {'N·m':>10s}")
    for r in rows:
        print(
            f"{r.name:24s} {r.speed_m_s:6.1f} {r.cadence_spm:9.1f} {r.hip_rom_deg:8.1f} {r.peak_human_hip_nm:10.1f} "
            f"{r.rms_interaction_nm:9.2f} {r.peak_label_nm:10.3f}"
        )
    print()
    print(f"simulated {len(jobs) * duration:g} s of walking in {wall:.1f} s; recordings in {out}/")
    closed = _learn_and_assist(out, quick)
    rrd = _rerun(out, rows, closed["assisted"])
    print()
    print("where everything is:")
    print(f"  labelled recordings   {out}/*_labelled.mcap   (exotwin info {rows[1].path})")
    if figure is not None:
        print(f"  figure                {figure}")
    print(f"  dataset               {closed['dataset']}")
    print(f"  trained TCN           {closed['model']}   (exotwin evaluate {closed['model']} {closed['dataset']})")
    print(f"  assisted run          {closed['assisted']}")
    if rrd is not None:
        print(f"  Rerun recording       {rrd}   (rerun {rrd}, or exotwin view ... --serve)")
    print(f"total {time.perf_counter() - t0:.0f} s")
    return rows


def _learn_and_assist(out: Path, quick: bool) -> dict[str, Path]:
    """Dataset -> small TCN -> Assist on vs Zero torque in the twin, with a table."""
    from exotwin.control import SafetyConfig, load_policy
    from exotwin.io import Recorder
    from exotwin.jobs.conditions import (
        online_accuracy,
        physiology_change,
        physiology_metrics,
        relative_change,
        run_condition,
    )
    from exotwin.jobs.dataset import build_dataset
    from exotwin.jobs.evaluate import evaluate
    from exotwin.learn.train import TrainConfig, train
    from exotwin.sim.myoleg import SERVO_JOINTS

    subjects = 2 if quick else 6
    tasks = ("walk-1.0",) if quick else ("walk-0.6", "walk-1.0", "walk-1.4", "incline-5", "stairs-up", "speed-changes")
    minutes = 0.15 if quick else 0.3
    data, model = out / "dataset", out / "tcn"
    t0 = time.perf_counter()
    print(
        f"\nbuilding a dataset: {subjects} subjects x {len(tasks)} tasks x {minutes:g} min (labelled) ...", flush=True
    )
    jobs = 1 if quick else 2  # --quick: in this process, whose persons are built already (`build_person3d`)
    build_dataset(data, subjects=subjects, minutes=minutes, tasks=tasks, seed=0, jobs=jobs, progress=False)
    print(f"  {subjects * len(tasks)} recordings in {time.perf_counter() - t0:.0f} s", flush=True)
    budget = 0.1 if quick else 1.75
    print(f"training a small TCN for {budget:g} min on subjects 1-{subjects - 1} ...", flush=True)
    cfg = TrainConfig(epochs=1 if quick else 100, max_minutes=budget, lr=1e-3, holdout_subjects=(subjects,),
                      model_kwargs={"channels": 16 if quick else 64})  # fmt: skip
    summary = train(data, model, cfg, progress=None)
    offline = evaluate(model, data)["overall"]
    print(f"  {summary['parameters']:,} parameters, {summary['epochs']} epochs in {summary['seconds']:.0f} s; "
          f"held-out R² {offline['r2']:.3f} (RMSE {offline['rmse_nm']:.3f} N·m)", flush=True)  # fmt: skip
    duration = 8.0 if quick else 20.0
    twin = TwinConfig(subject=sample_subject(subjects, seed=0), schedule=SpeedSchedule.constant(1.0),
                      duration_s=duration, seed=0, muscles=True)  # fmt: skip
    assisted = out / "assist_walk_1.0.mcap"
    print(f"Assist on vs Zero torque with the muscles, subject {subjects} (held out), 1.0 m/s, {duration:g} s ...",
          flush=True)  # fmt: skip
    skip = 3.0 if quick else 4.0
    zero = run_condition(twin, "zero", skip_s=skip)
    joints = SERVO_JOINTS if twin.person == "myoleg" else None  # /human/joint_states by MyoLeg's names
    with Recorder(assisted, {**twin.to_dict(), "controller": str(model)}, human_joints=joints,
                  muscles=zero.muscle_names) as rec:  # fmt: skip
        assist = run_condition(twin, "assist", load_policy(model), SafetyConfig(), skip_s=skip, recorder=rec)
    on = online_accuracy(assist, skip_s=skip)
    phys = {"zero": physiology_metrics(zero, skip_s=skip), "assist": physiology_metrics(assist, skip_s=skip)}
    print()
    print(f"{'condition':12s} {'hip torque RMS':>15s} {'positive hip work':>18s} {'gross metabolic':>16s} "
          f"{'net metabolic':>14s} {'assist RMS':>11s}")  # fmt: skip
    print(f"{'':12s} {'N·m':>15s} {'J/stride':>18s} {'W/kg':>16s} {'W/kg':>14s} {'N·m':>11s}")
    for name, key, r in (("zero torque", "zero", zero), ("assist on", "assist", assist)):
        m, p = r.metrics, phys[key]
        print(f"{name:12s} {m['hip_torque_rms_nm']:15.2f} {m['hip_positive_work_j']:18.2f} "
              f"{p['metabolic_gross_w_kg']:16.3f} {p['metabolic_net_w_kg']:14.3f} {m['assist_rms_nm']:11.2f}")  # fmt: skip
    dw = relative_change(assist.metrics["hip_positive_work_j"], zero.metrics["hip_positive_work_j"])
    change = physiology_change(phys["assist"], phys["zero"])
    print(f"assistance changes positive hip work by {dw:+.2f} %, gross metabolic rate by "
          f"{change['metabolic_gross_w_kg']:+.2f} % and net metabolic rate by {change['metabolic_net_w_kg']:+.2f} % "
          f"(the muscles follow the planned gait, which does not adapt to the device: docs/physiology.md); "
          f"online R² {on['r2']:.3f}; {len(assist.faults)} faults; {time.perf_counter() - t0:.0f} s")  # fmt: skip
    return {"dataset": data, "model": model, "assisted": assisted}


def _rerun(out: Path, rows: list[DemoRow], assisted: Path) -> Path | None:
    try:
        from exotwin.viz.rerun_view import build_view
    except ImportError:
        return None
    rrd = out / "demo.rrd"
    build_view([str(r.path) for r in rows if r.subject == 0] + [str(assisted)], save=rrd)
    return rrd
