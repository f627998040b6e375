"""Figures and the gait table of docs/model-card.md: hip angle vs gait phase at 0.6, 1.0 and
1.4 m/s (nominal subject, the sagittal person `PERSON`, noise-free, 30 s each) and cadence /
range of motion per speed.

    exotwin experiment model-card [--out DIR]

Writes figures/hip_angle_vs_phase.png in the results folder and prints the table.
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from exotwin.experiments._common import parse_args
from exotwin.gait import SpeedSchedule, stance_fraction
from exotwin.gait.analysis import cadence_from_phase, hip_range_of_motion_deg, phase_binned
from exotwin.jobs.simulate import simulate
from exotwin.sim import SensorConfig, TwinConfig

SPEEDS = (0.6, 1.0, 1.4)
PERSON = "sagittal"
"""The person docs/model-card.md was measured on (named, not the default, so that
it stays reproducible)."""


def main(argv: Sequence[str] | None = None) -> None:
    _, results = parse_args(__doc__, argv)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), dpi=120)
    rows = []
    for v in SPEEDS:
        tr = simulate(
            TwinConfig(
                schedule=SpeedSchedule.constant(v), duration_s=30.0, sensors=SensorConfig(enabled=False), person=PERSON
            ),
            progress=False,
        )
        keep = tr.time_s >= 2.0
        c, m, s = phase_binned(tr.phase[keep, 1], np.rad2deg(tr.motor_angle_rad[keep, 1]), 50)
        line = axes[0].plot(100 * c, m, label=f"{v:.1f} m/s")[0]
        axes[0].fill_between(100 * c, m - s, m + s, color=line.get_color(), alpha=0.2)
        c, m, s = phase_binned(tr.phase[keep, 1], tr.human_torque_nm[keep, 1] / 75.0, 50)
        axes[1].plot(100 * c, m, color=line.get_color(), label=f"{v:.1f} m/s")
        ang = np.rad2deg(tr.motor_angle_rad[keep, 1])
        _, mean, _ = phase_binned(tr.phase[keep, 1], ang, 100)
        rows.append(
            (
                v,
                cadence_from_phase(tr.time_s[keep], tr.phase[keep, 1]),
                hip_range_of_motion_deg(tr.motor_angle_rad[keep, 1]),
                float(mean[0]),
                float(mean.min()),
                int(np.argmin(mean)),
                float(mean.max()),
                int(np.argmax(mean)),
                float(stance_fraction(np.array(v), "walk")),
            )
        )
    axes[0].set(xlabel="gait cycle, % (right heel strike = 0)", ylabel="right hip angle, deg (flexion +)",
                title="Hip angle vs gait phase (mean ± s.d.)")  # fmt: skip
    axes[1].set(
        xlabel="gait cycle, %", ylabel="person's hip torque, N·m/kg (flexion +)", title="Human hip torque (twin)"
    )
    for ax in axes:
        ax.axhline(0, color="0.6", lw=0.8)
        ax.legend()
    fig.tight_layout()
    results.figure(fig, "hip_angle_vs_phase.png", dpi=120)
    print(
        "| speed m/s | cadence steps/min | hip ROM deg | at heel strike deg | min deg (at %) | max deg (at %) | stance % |"
    )
    print("|---|---|---|---|---|---|---|")
    for v, cad, rom, hs, lo, ilo, hi, ihi, st in rows:
        print(f"| {v:.1f} | {cad:.1f} | {rom:.1f} | {hs:.1f} | {lo:.1f} ({ilo}) | {hi:.1f} ({ihi}) | {100 * st:.0f} |")


if __name__ == "__main__":
    main()
