"""The distribution shift the paper names as its main limitation, and its mitigation, in the twin.

The paper trains on data collected with the motors at zero torque; online, the motors assist,
the motion changes and the features drift from the training distribution (Sec. V-B, Fig. 9).
Here:

1. the baseline TCN (zero-torque data) drives the twin at assistance gains 1, 4 and 8;
   online R² against labels computed (Eq. 6) from each closed-loop run;
2. mitigation: collect data *with the baseline in the loop* (training subjects only, gain drawn
   uniformly in [0, 8] per recording: `exotwin dataset --controller`), label it the same way,
   and fine-tune the baseline on zero-torque + assisted data (`exotwin train --init`);
3. the fine-tuned model at the same gains, and offline R² on the zero-torque hold-out (no
   regression where the baseline was good);
4. a control: the same fine-tuning with the same amount of extra data collected at zero torque.

    exotwin experiment distribution-shift [--data DATA_DIR --model TCN_DIR] [--minutes 4] [--out DIR]

Writes distribution_shift.{json,md} and figures/distribution_shift.png in the results folder.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from exotwin.control import SafetyConfig, load_policy
from exotwin.experiments._common import Results, parse_args
from exotwin.experiments._corpus import ensure_data, ensure_model
from exotwin.gait import SpeedSchedule, Terrain, sample_subject
from exotwin.jobs.conditions import online_accuracy, run_condition
from exotwin.jobs.dataset import build_dataset
from exotwin.jobs.evaluate import evaluate
from exotwin.learn.train import TrainConfig, train
from exotwin.sim import TwinConfig

PERSON = "sagittal"
"""The person docs/results/distribution_shift.md was measured on (named, not the default, so that
it stays reproducible)."""
GAINS = (1.0, 4.0, 8.0)
TERRAINS = (("level", 1.0), ("incline:5", 1.0), ("stairs-up", 0.8))


def online(model: Path, subject: int, duration: float) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for gain in GAINS:
        r2s, rmses = [], []
        for terrain, speed in TERRAINS:
            cfg = TwinConfig(subject=sample_subject(subject, 0), terrain=Terrain.parse(terrain),
                             schedule=SpeedSchedule.constant(speed), duration_s=duration, person=PERSON)  # fmt: skip
            run = run_condition(cfg, "assist", load_policy(model), SafetyConfig(), gain=gain)
            m = online_accuracy(run)
            r2s.append(m["r2"])
            rmses.append(m["rmse_nm"])
        out[f"{gain:g}"] = {"r2": float(np.mean(r2s)), "rmse_nm": float(np.mean(rmses)),
                            "r2_per_terrain": dict(zip([t for t, _ in TERRAINS], r2s, strict=True))}  # fmt: skip
    return out


def plot(result: dict, results: Results) -> None:
    """Online R² against the assistance gain for the baseline, the control and the mitigation."""
    fig, ax = plt.subplots(figsize=(5.5, 3.4))
    for key, label in (
        ("baseline_online", "trained on zero-torque data"),
        ("control_online", "+ as much zero-torque data (control)"),
        ("tuned_online", "+ data collected with the model in the loop"),
    ):
        ax.plot(GAINS, [result[key][f"{g:g}"]["r2"] for g in GAINS], "o-", label=label)
    ax.set_xlabel("assistance gain")
    ax.set_ylabel("online R² (closed loop)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    results.figure(fig, "distribution_shift.png")
    plt.close(fig)


def _arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--data", type=Path, default=None, help="the zero-torque dataset the baseline was trained on")
    ap.add_argument("--model", type=Path, default=None, help="the baseline TCN (default: train one)")
    ap.add_argument("--work", type=Path, default=Path("out/distribution_shift"))
    ap.add_argument("--subject", type=int, default=9)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--minutes", type=float, default=4.0, help="fine-tuning budget, minutes")


def main(argv: Sequence[str] | None = None) -> None:
    args, results = parse_args(__doc__, argv, _arguments)
    if args.data is None or args.model is None:
        args.data, args.model = ensure_data(args.work, PERSON), ensure_model(args.work, person=PERSON)
    index = json.loads((args.data / "index.json").read_text())
    config = json.loads((args.model / "config.json").read_text())
    holdout = tuple(config["train"]["holdout_subjects"])
    train_ids = tuple(config["train_subjects"])
    t0 = time.perf_counter()
    result: dict = {
        "person": PERSON,
        "baseline": args.model.name,
        "holdout_subjects": list(holdout),
        "gains": list(GAINS),
    }
    result["baseline_online"] = online(args.model, args.subject, args.duration)
    print(f"baseline online: {result['baseline_online']} ({time.perf_counter() - t0:.0f} s)", flush=True)
    tuned = args.work / "tcn_tuned"
    tasks = ("walk-0.6", "walk-1.0", "walk-1.4", "incline-5", "stairs-up", "speed-changes")
    if not (tuned / "model.pt").is_file():
        # the assisted dataset sits inside the training data folder so that training reads both
        assisted = args.data / "assisted"
        build_dataset(assisted, subjects=max(train_ids), minutes=float(index["spec"]["minutes"]), tasks=tasks,
                      seed=int(index["spec"]["seed"]) + 1, jobs=2, progress=False, controller=str(args.model),
                      gain_range=(0.0, max(GAINS)), subject_ids=train_ids, person=PERSON)  # fmt: skip
        print(f"assisted dataset built ({time.perf_counter() - t0:.0f} s)", flush=True)
        train(args.data, tuned, TrainConfig(epochs=100, max_minutes=args.minutes, init_from=str(args.model), lr=5e-5,
                                            holdout_subjects=holdout), progress=False)  # fmt: skip
    result["tuned"] = tuned.name
    result["tuned_online"] = online(tuned, args.subject, args.duration)
    # control: the same amount of extra data and training, but collected at zero torque
    control = args.work / "tcn_control"
    if not (control / "model.pt").is_file():
        extra_root = args.work / "control_data"
        extra = extra_root / "zero_extra"
        build_dataset(extra, subjects=max(train_ids), minutes=float(index["spec"]["minutes"]), tasks=tasks,
                      seed=int(index["spec"]["seed"]) + 1, jobs=2, progress=False, subject_ids=train_ids,
                      person=PERSON)  # fmt: skip
        base_view = extra_root / "base" / "recordings"
        base_view.mkdir(parents=True, exist_ok=True)
        for f in sorted((args.data / "recordings").glob("*.mcap")):
            if not (base_view / f.name).exists():
                (base_view / f.name).symlink_to(f.resolve())
        train(extra_root, control, TrainConfig(epochs=100, max_minutes=args.minutes, init_from=str(args.model), lr=5e-5,
                                               holdout_subjects=holdout), progress=False)  # fmt: skip
    result["control"] = control.name
    result["control_online"] = online(control, args.subject, args.duration)
    # offline on zero-torque hold-out data only (a dataset view without the assisted folder)
    zero_only = args.work / "zero_only" / "recordings"
    zero_only.mkdir(parents=True, exist_ok=True)
    for f in sorted((args.data / "recordings").glob("*.mcap")):  # file links: rglob does not enter linked folders
        if not (zero_only / f.name).exists():
            (zero_only / f.name).symlink_to(f.resolve())
    zero_only = zero_only.parent
    result["baseline_offline"] = evaluate(args.model, zero_only)["overall"]
    result["tuned_offline"] = evaluate(tuned, zero_only)["overall"]
    result["control_offline"] = evaluate(control, zero_only)["overall"]
    print(json.dumps({k: v for k, v in result.items() if "online" in k or "offline" in k}, indent=1), flush=True)
    results.json("distribution_shift.json", result)
    plot(result, results)
    lines = [
        "# Distribution shift under assistance, and its mitigation (in the twin)",
        "",
        f"The {PERSON} person, subject {args.subject} (held out), {args.duration:g} s per run on level 1.0 m/s, 5-degree incline and stairs; "
        "online R² against labels computed by Eq. 6 from each closed-loop run, averaged over the three. "
        "Generated by `exotwin experiment distribution-shift`.",
        "",
        "| gain | online R², baseline | + zero-torque data (control) | + assisted data | RMSE baseline / control / assisted, N·m |",
        "|---|---|---|---|---|",
    ]
    for g in GAINS:
        b, c, t = (result[k][f"{g:g}"] for k in ("baseline_online", "control_online", "tuned_online"))
        lines.append(f"| {g:g} | {b['r2']:.3f} | {c['r2']:.3f} | {t['r2']:.3f} | "
                     f"{b['rmse_nm']:.3f} / {c['rmse_nm']:.3f} / {t['rmse_nm']:.3f} |")  # fmt: skip
    lines += [
        "",
        f"Offline R² on the zero-torque hold-out: baseline {result['baseline_offline']['r2']:.3f}, "
        f"control {result['control_offline']['r2']:.3f}, fine-tuned with assisted data {result['tuned_offline']['r2']:.3f}. "
        "The control gets the same number of extra recordings (training subjects, same tasks, another seed) collected at "
        "zero torque and the same fine-tuning: the difference between its row and the assisted row is what the assisted "
        "data add beyond more data.",
        "",
        "![distribution shift](figures/distribution_shift.png)",
        "",
    ]
    b1, b8 = result["baseline_online"]["1"]["r2"], result["baseline_online"]["8"]["r2"]
    c8, t8 = result["control_online"]["8"]["r2"], result["tuned_online"]["8"]["r2"]
    lines += [
        f"What this shows: trained on zero-torque data, the TCN's online R² falls from {b1:.3f} at gain 1 to {b8:.3f} at "
        f"gain 8 (the paper's distribution shift, reproduced in the twin). At gain 8, more zero-torque data and training "
        f"give {c8:.3f}; data collected with the model in the loop give {t8:.3f}. The gap between those two is what "
        "on-policy collection adds beyond more data.",
        "",
    ]
    results.page("distribution_shift.md", lines)
    print(f"wrote distribution_shift.{{json,md}} in {results.root}")


if __name__ == "__main__":
    main()
