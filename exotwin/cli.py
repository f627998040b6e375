"""`exotwin` command line. Every user error ends in one line naming the fix (exit code 2)."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from exotwin import __version__
from exotwin.errors import ConfigError, ExotwinError

__all__ = ["main"]


def _speed_or_schedule(args: argparse.Namespace) -> Any:
    from exotwin.gait import SpeedSchedule

    if args.schedule is not None and args.speed is not None:
        raise ConfigError("give either --speed or --schedule, not both")
    if args.schedule is not None:
        return SpeedSchedule.parse(args.schedule)
    return SpeedSchedule.constant(1.0 if args.speed is None else args.speed)


def _twin_config(args: argparse.Namespace) -> Any:
    from exotwin.gait import Terrain, sample_subject
    from exotwin.sim import SensorConfig, TwinConfig

    if args.rate <= 0:
        raise ConfigError(f"--rate must be positive, got {args.rate}")
    return TwinConfig(
        subject=sample_subject(args.subject, args.seed),
        task=args.task,
        terrain=Terrain.parse(args.terrain),
        schedule=_speed_or_schedule(args),
        duration_s=args.duration,
        control_hz=args.rate,
        exo=not args.no_exo,
        sensors=SensorConfig(enabled=not args.no_noise),
        seed=args.seed,
    )


def _check_writable(path: Path) -> None:
    if path.suffix != ".mcap":
        raise ConfigError(f"--out {path} must end in .mcap")
    parent = path.resolve().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK):
        raise ConfigError(f"cannot write under {parent} (not a writable folder): choose a writable --out path")


def _cmd_simulate(args: argparse.Namespace) -> int:
    from exotwin.simulate import simulate

    out = Path(args.out)
    _check_writable(out)
    config = _twin_config(args)
    t0 = time.perf_counter()
    trace = simulate(config, out, progress=None)
    wall = time.perf_counter() - t0
    print(
        f"wrote {out}: {len(trace)} samples, {config.duration_s:g} s simulated in {wall:.1f} s "
        f"({config.duration_s / wall:.0f}x real time)"
    )
    return 0


def _cmd_info(args: argparse.Namespace) -> int:
    from exotwin.io import read_recording, recording_summary

    summary = recording_summary(read_recording(args.file))
    if args.json:
        print(json.dumps(summary, indent=2, default=float))
        return 0
    print(
        f"{summary['file']}: {summary['duration_s']:.2f} s, {summary['samples']} samples at {summary['rate_hz']:.1f} Hz"
        + (" (TRUNCATED: the writer stopped early)" if summary["truncated"] else "")
    )
    for key in ("task", "terrain", "schedule", "seed", "exo", "noise"):
        if key in summary:
            print(f"  {key:9s} {summary[key]}")
    if "subject" in summary:
        s = summary["subject"]
        print(
            f"  subject   #{s.get('index')}: {s.get('body_mass_kg')} kg, {s.get('height_m')} m, leg {s.get('leg_length_m', float('nan')):.3f} m"
        )
    if "cadence_spm" in summary:
        print(f"  cadence   {summary['cadence_spm']:.1f} steps/min")
    if "hip_range_deg" in summary:
        left, right = summary["hip_range_deg"]
        print(f"  hip range {left:.1f} deg left, {right:.1f} deg right")
    print("  topics:")
    for topic, n in summary["topics"].items():
        print(f"    {topic:22s} {n} messages")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from exotwin.demo import run_demo

    run_demo(Path(args.out), quick=args.quick)
    return 0


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="exotwin", description="A simulation-first digital twin of a hip exoskeleton.")
    ap.add_argument("--version", action="version", version=f"exotwin {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    sim = sub.add_parser("simulate", help="simulate walking in the exoskeleton and record MCAP")
    sim.add_argument("--out", required=True, help="output recording, FILE.mcap")
    sim.add_argument("--speed", type=float, default=None, help="treadmill speed, m/s (default 1.0)")
    sim.add_argument("--schedule", default=None, help="speed schedule T:V,... in s:m/s, e.g. 0:1.0,30:1.4,60:0")
    sim.add_argument("--terrain", default="level", help="level | incline:DEG | stairs-up | stairs-down")
    sim.add_argument("--task", default="walk", help="walk | run | sit-to-stand | stand")
    sim.add_argument("--duration", type=float, default=10.0, help="seconds to simulate (default 10)")
    sim.add_argument("--subject", type=int, default=0, help="subject index in the seeded population (0 = nominal)")
    sim.add_argument("--seed", type=int, default=0, help="population and noise seed")
    sim.add_argument("--rate", type=float, default=100.0, help="sensing/control rate, Hz (divides 1000)")
    sim.add_argument("--no-noise", action="store_true", help="ideal sensors: no noise, bias, quantisation")
    sim.add_argument("--no-exo", action="store_true", help="the person alone (paper's 'No exo')")
    sim.set_defaults(func=_cmd_simulate)

    info = sub.add_parser("info", help="summarise a recording")
    info.add_argument("file", help="a .mcap recording")
    info.add_argument("--json", action="store_true", help="print the summary as JSON")
    info.set_defaults(func=_cmd_info)

    demo = sub.add_parser("demo", help="the end-to-end demo on built-in defaults")
    demo.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    demo.add_argument("--quick", action="store_true", help="a short version (used by the tests)")
    demo.set_defaults(func=_cmd_demo)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `exotwin` console script."""
    args = _parser().parse_args(argv)
    try:
        return int(args.func(args))
    except ExotwinError as exc:
        print(f"exotwin {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"exotwin {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
