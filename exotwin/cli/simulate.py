"""`exotwin simulate`: a run of the twin recorded to MCAP (motors at zero torque, or a
controller in the loop), or the exoskeleton alone on its stand (`--task identify`)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from exotwin.cli.options import (
    add_force_option,
    add_safety_options,
    add_sim_options,
    input_file,
    output_path,
    safety_from_args,
    twin_config_from_args,
)
from exotwin.errors import ConfigError

NAME = "simulate"
HELP = "simulate walking in the exoskeleton and record MCAP"
IDENTIFY_HELP = (
    "--task identify records the exoskeleton alone on its stand (waist fixed, bars swinging) under a swept-sine "
    "torque, the log `exotwin identify` fits; it takes --duration, --rate, --seed and --no-noise"
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(NAME, help=HELP, description=f"{HELP}. {IDENTIFY_HELP}.")
    p.add_argument("--out", required=True, help="output recording, FILE.mcap (an existing file: only with --force)")
    add_force_option(p)
    add_sim_options(p, duration_s=10.0)
    p.add_argument("--no-exo", action="store_true", help="the person alone (paper's 'No exo')")
    p.add_argument("--controller", default="zero", help="zero (motors transparent, default) | MODEL folder | streaming .onnx")  # fmt: skip
    add_safety_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from exotwin.backends.sim import SimBackend
    from exotwin.control import AssistController
    from exotwin.jobs.run import run_controller
    from exotwin.jobs.simulate import simulate

    inputs = [args.controller] if args.controller != "zero" else []
    out = output_path(args.out, "--out", (".mcap",), inputs=inputs, overwrite=args.force)
    if args.task == "identify":
        return _identify_log(args, out)
    config = twin_config_from_args(args, exo=not args.no_exo)
    t0 = time.perf_counter()
    if args.controller != "zero":
        if args.no_exo:
            raise ConfigError("--controller needs the exoskeleton; drop --no-exo")
        controller = AssistController.from_model(args.controller, safety_from_args(args), config.control_hz, args.gain)
        report = run_controller(SimBackend(config), controller, config.duration_s, record=out, seed=args.seed,
                                metadata={"backend_spec": "sim"})  # fmt: skip
        print(f"wrote {out}: {report.ticks} ticks with {args.controller} in the loop, {config.duration_s:g} s simulated "
              f"in {time.perf_counter() - t0:.1f} s; max |torque| {report.max_abs_command_nm:.2f} N·m, "
              f"{len(report.faults)} faults")  # fmt: skip
        return 0
    trace = simulate(config, out, progress=None)
    wall = time.perf_counter() - t0
    print(f"wrote {out}: {len(trace)} samples, {config.duration_s:g} s simulated in {wall:.1f} s "
          f"({config.duration_s / wall:.0f}x real time)")  # fmt: skip
    return 0


def _identify_log(args: argparse.Namespace, out: Path) -> int:
    """`--task identify`: the device on its stand under a swept-sine torque (`exotwin.sim.stand`)."""
    from exotwin.jobs.stand import record_stand
    from exotwin.sim import SensorConfig
    from exotwin.sim.stand import StandConfig

    walking = {"--speed": args.speed is not None, "--schedule": args.schedule is not None,
               "--terrain": args.terrain != "level", "--subject": args.subject != 0, "--no-exo": args.no_exo,
               "--controller": args.controller != "zero", "--gain": args.gain != 1.0,
               "--max-torque": args.max_torque is not None, "--safety": args.safety is not None,
               "--person": args.person is not None, "--muscles": args.muscles}  # fmt: skip
    given = [flag for flag, on in walking.items() if on]
    if given:
        raise ConfigError(f"--task identify runs the exoskeleton alone on its stand: drop {', '.join(given)}")
    spec = None
    if args.exo is not None:
        from exotwin.sim.exo_spec import ExoSpec

        spec = ExoSpec.from_toml(input_file(args.exo, "--exo", (".toml",)))
    config = StandConfig(duration_s=args.duration, control_hz=args.rate, sensors=SensorConfig(enabled=not args.no_noise),
                         seed=args.seed, exo_spec=spec)  # fmt: skip
    t0 = time.perf_counter()
    trace = record_stand(config, out)
    wall = time.perf_counter() - t0
    print(f"wrote {out}: {len(trace)} samples of the exoskeleton on its stand under a swept-sine torque, "
          f"{config.duration_s:g} s simulated in {wall:.1f} s")  # fmt: skip
    return 0
