"""The paper's Fig. 9 in the twin: accuracy and latency of tcn / lstm / transformer, offline
and online.

* offline: R² and RMSE on the held-out subjects of the dataset (`exotwin evaluate`);
* online: each model drives the twin (held-out subject, level walking 1.0 m/s and 5-degree
  incline, 30 s); R² of what it predicted against labels computed by Eq. 6 from that
  closed-loop run (the paper's protocol);
* latency: the controller's full tick (features, policy, safety) on one thread, median and
  p99, as deployed: TCN streaming (numpy and ONNX Runtime), LSTM stepped with its state,
  Transformer on its 250-sample window.

    exotwin experiment models [--data DATA_DIR --tcn DIR --lstm DIR --transformer DIR] [--out DIR]

Writes models.{json,md} and figures/models.png in the results folder.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from exotwin.control import AssistController, SafetyConfig, load_policy  # noqa: E402
from exotwin.experiments._common import parse_args  # noqa: E402
from exotwin.experiments._corpus import ensure_data, ensure_model  # noqa: E402
from exotwin.gait import SpeedSchedule, Terrain, sample_subject  # noqa: E402
from exotwin.jobs.conditions import online_accuracy, run_condition  # noqa: E402
from exotwin.jobs.evaluate import evaluate  # noqa: E402
from exotwin.jobs.simulate import simulate  # noqa: E402
from exotwin.learn.model_folder import load_model  # noqa: E402
from exotwin.sim import TwinConfig  # noqa: E402
from exotwin.types import Observation  # noqa: E402

PERSON = "sagittal"
"""The person docs/results/models.md was measured on (named, not the default, so that
it stays reproducible)."""


def latency(policy_path: str, ticks: int = 600) -> dict[str, float]:
    trace = simulate(TwinConfig(duration_s=ticks / 100 + 1, person=PERSON), progress=False)
    a, g = trace.accel_imu_m_s2, trace.gyro_imu_rad_s
    obs = [
        Observation.from_features(
            float(trace.time_s[i]),
            np.concatenate([np.concatenate([a[i, k], g[i, k]]) for k in range(3)] + [trace.motor_angle_rad[i]]),
            trace.motor_velocity_rad_s[i],
            trace.motor_torque_nm[i],
        )
        for i in range(ticks)
    ]
    ctl = AssistController(load_policy(policy_path), SafetyConfig())
    gc.disable()
    times = []
    for o in obs:
        t0 = time.perf_counter()
        ctl.step(o)
        times.append(time.perf_counter() - t0)
    gc.enable()
    ms = np.array(times[260:]) * 1e3
    return {"median_ms": float(np.median(ms)), "p99_ms": float(np.percentile(ms, 99))}


def _arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--data", type=Path, default=None, help="dataset (default: the experiments' corpus)")
    for arch in ("tcn", "lstm", "transformer"):
        ap.add_argument(f"--{arch}", type=Path, default=None, help=f"{arch} model folder (default: train one)")
    ap.add_argument("--work", type=Path, default=Path("out/experiments"))
    ap.add_argument("--minutes", type=float, default=10.0, help="training budget per default model")
    ap.add_argument("--subject", type=int, default=9)
    ap.add_argument("--duration", type=float, default=30.0)


def main(argv: Sequence[str] | None = None) -> None:
    args, results = parse_args(__doc__, argv, _arguments)
    if args.data is None or None in (args.tcn, args.lstm, args.transformer):
        args.data = args.data or ensure_data(args.work, person=PERSON)
        for arch in ("tcn", "lstm", "transformer"):
            if getattr(args, arch) is None:
                setattr(args, arch, ensure_model(args.work, arch, args.minutes, person=PERSON))
    torch.set_num_threads(1)
    result: dict = {"person": PERSON, "subject": args.subject, "models": {}}
    with tempfile.TemporaryDirectory() as tmp:
        from exotwin.learn.export import export_onnx
        from exotwin.learn.models import TCN

        model, norm, _ = load_model(args.tcn)
        assert isinstance(model, TCN), f"{args.tcn} does not hold a TCN"
        onnx_path = Path(tmp) / "tcn_step.onnx"
        export_onnx(model, norm, onnx_path, streaming=True)
        paths = {
            "tcn": str(args.tcn),
            "tcn (onnx)": str(onnx_path),
            "lstm": str(args.lstm),
            "transformer": str(args.transformer),
        }
        for name, path in paths.items():
            t0 = time.perf_counter()
            arch_dir = {"tcn (onnx)": args.tcn}.get(name, Path(path))
            off = evaluate(arch_dir, args.data)
            row = {"parameters": off["parameters"], "offline": off["overall"], "latency": latency(path), "online": {}}
            for terrain, speed in (("level", 1.0), ("incline:5", 1.0)):
                cfg = TwinConfig(subject=sample_subject(args.subject, 0), terrain=Terrain.parse(terrain),
                                 schedule=SpeedSchedule.constant(speed), duration_s=args.duration, person=PERSON)  # fmt: skip
                run = run_condition(cfg, "assist", load_policy(path), SafetyConfig())
                row["online"][terrain] = online_accuracy(run)
            result["models"][name] = row
            print(f"{name}: offline R² {row['offline']['r2']:.3f}, online R² "
                  f"{np.mean([v['r2'] for v in row['online'].values()]):.3f}, tick {row['latency']['median_ms']:.2f} / "
                  f"{row['latency']['p99_ms']:.2f} ms ({time.perf_counter() - t0:.0f} s)", flush=True)  # fmt: skip
    results.json("models.json", result)
    names = list(result["models"])
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.5))
    x = np.arange(len(names))
    offline_r2 = [result["models"][n]["offline"]["r2"] for n in names]
    on = [np.mean([v["r2"] for v in result["models"][n]["online"].values()]) for n in names]
    a1.bar(x - 0.2, offline_r2, 0.4, label="offline (held-out subjects)")
    a1.bar(x + 0.2, on, 0.4, label="online (closed loop)")
    a1.set_xticks(x, names)
    a1.set_ylabel("R²")
    a1.set_ylim(min(0.0, *offline_r2, *on), 1.0)
    a1.legend(fontsize=8)
    med = [result["models"][n]["latency"]["median_ms"] for n in names]
    p99 = [result["models"][n]["latency"]["p99_ms"] for n in names]
    a2.bar(x - 0.2, med, 0.4, label="median")
    a2.bar(x + 0.2, p99, 0.4, label="p99")
    a2.axhline(5.0, color="r", ls="--", lw=1, label="paper's 5 ms budget")
    a2.set_xticks(x, names)
    a2.set_ylabel("controller tick, ms (1 thread)")
    a2.set_yscale("log")
    a2.legend(fontsize=8)
    fig.tight_layout()
    results.figure(fig, "models.png")
    lines = [
        "# tcn / lstm / transformer: accuracy and latency (paper Fig. 9, in the twin)",
        "",
        f"The {PERSON} person. Offline: held-out subjects of the dataset. Online: subject {args.subject} in the twin's "
        "closed loop, "
        "labels computed by Eq. 6 from the run itself. Latency: the controller's whole tick on one thread of a "
        "2-core x86 VM. Generated by `exotwin experiment models`.",
        "",
        "| model | parameters | offline R² | offline RMSE, N·m | online R² level | online R² incline | tick median, ms | tick p99, ms |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for n in names:
        r = result["models"][n]
        lines.append(
            f"| {n} | {r['parameters']:,} | {r['offline']['r2']:.3f} | {r['offline']['rmse_nm']:.3f} | "
            f"{r['online']['level']['r2']:.3f} | {r['online']['incline:5']['r2']:.3f} | "
            f"{r['latency']['median_ms']:.2f} | {r['latency']['p99_ms']:.2f} |"
        )
    budgets = {n: json.loads((Path(paths[n]) / "config.json").read_text()).get("train", {}).get("max_minutes")
               for n in ("tcn", "lstm", "transformer")}  # fmt: skip
    lines += [
        "",
        "Training budgets (minutes, 2 threads, same data and hold-out): "
        + ", ".join(f"{n} {b:g}" if b else f"{n} ?" for n, b in budgets.items())
        + ". The LSTM's epochs are ~4x longer on CPU, so within its budget it sees the least data.",
        "",
        "![models](figures/models.png)",
        "",
    ]
    results.page("models.md", lines)
    print(f"wrote models.{{json,md}} and figures/models.png in {results.root}")


if __name__ == "__main__":
    main()
