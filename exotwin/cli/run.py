"""`exotwin run`: the assistance controller on a backend (the twin, a replayed recording, the TCP
bridge or the CAN bus), with a live status line, recording and a live Rerun view.

Exit codes: 0 a clean run, 3 a fault latched (the report lists each with its reason), 2 bad
input, 4 stopped by SIGTERM (see docs/safety.md).
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import TYPE_CHECKING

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

if TYPE_CHECKING:
    from exotwin.backends.can_config import CanConfig
    from exotwin.control import AssistController
    from exotwin.jobs.run import TickHook

NAME = "run"
HELP = "run the assistance controller on a backend (sim, replay, TCP bridge, CAN)"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(NAME, help=HELP, description=HELP)
    p.add_argument("--backend", default="sim", help="sim | replay:FILE.mcap | tcp:HOST:PORT | can:CHANNEL (default sim)")  # fmt: skip
    p.add_argument("--model", required=True, help="zero | MODEL folder (exotwin train) | streaming .onnx")
    p.add_argument("--record", default=None, help="record every tick to OUT.mcap (an existing file: only with --force)")
    add_force_option(p)
    add_sim_options(p, duration_s=20.0)
    add_safety_options(p)
    c = p.add_argument_group("CAN bus")
    c.add_argument("--imu", default=None, help="CAN only: the IMU source, tcp:HOST:PORT or static (bench)")
    c.add_argument("--firmware", default=None, help="CAN only: legacy | v1.1 | v2.0 | v3 | auto (default legacy)")
    c.add_argument("--motor-ids", default=None, help="CAN only: ids of the left and right motors (default 1,2)")
    c.add_argument("--interface", default=None, help="CAN only: python-can interface (default socketcan)")
    c.add_argument("--can-config", default=None, help="CAN only: a TOML file with a [can] table")
    v = p.add_argument_group("display")
    v.add_argument("--quiet", action="store_true", help="no live status line")
    v.add_argument("--rerun", action="store_true", help="stream hip angles, torques and gain to Rerun's web viewer")
    v.add_argument("--rerun-save", default=None, help="stream the live view to OUT.rrd instead")
    p.set_defaults(run=run)


def status_printer(controller: AssistController, period_s: float, every_s: float = 0.5) -> TickHook:
    """A live status line on stderr: time, tick rate, slow ticks, torque, gain, fault."""
    wall, ticks, slow = time.perf_counter(), 0, 0

    def on_tick(i: int, obs: object, cmd: object) -> None:
        nonlocal wall, ticks, slow
        info = controller.last
        if info is not None and info.compute_s > period_s:
            slow += 1
        now = time.perf_counter()
        if now - wall < every_s:
            return
        rate = (i + 1 - ticks) / (now - wall)
        wall, ticks = now, i + 1
        fault = controller.status.fault
        t = getattr(obs, "time_s", float("nan"))
        left, right = getattr(cmd, "left_nm", 0.0), getattr(cmd, "right_nm", 0.0)
        print(f"\r  t {t:7.2f} s  {rate:6.0f} ticks/s  overruns {slow}  torque {left:+6.2f} {right:+6.2f} N·m  "
              f"gain {controller.status.gain:.2f}  {'FAULT ' + fault.code.value if fault else 'ok'}      ",
              end="", file=sys.stderr, flush=True)  # fmt: skip

    return on_tick


def _can_config(args: argparse.Namespace) -> CanConfig:
    """The CAN settings: `--can-config FILE` (or the defaults), then the flags that were given."""
    from dataclasses import replace

    from exotwin.backends.can_config import CanConfig
    from exotwin.cli.options import int_list

    cfg = (
        CanConfig.from_toml(input_file(args.can_config, "--can-config", (".toml",))) if args.can_config else CanConfig()
    )
    if args.motor_ids is not None:
        ids = int_list(args.motor_ids, "--motor-ids")
        if len(ids) != 2:
            raise ConfigError(f"--motor-ids must be two integers like 1,2, got {args.motor_ids!r}")
        cfg = replace(cfg, motor_ids=(ids[0], ids[1]))
    if args.interface is not None:
        cfg = replace(cfg, interface=args.interface)
    if args.firmware is not None:
        cfg = replace(cfg, firmware=args.firmware)
    return cfg


def run(args: argparse.Namespace) -> int:
    from exotwin.backends.open import open_backend
    from exotwin.control import AssistController, load_policy, needs_imu
    from exotwin.jobs.run import run_controller

    kind, _, rest = args.backend.partition(":")
    if kind != "sim" and (args.muscles or args.person is not None):
        flag = "--muscles" if args.muscles else "--person"
        raise ConfigError(f"{flag} needs the twin's person: use --backend sim, not {kind}")
    inputs = [rest] if kind == "replay" and rest else []
    if kind == "replay" and rest:
        input_file(rest, "--backend replay:", (".mcap",))
    if args.model != "zero":
        inputs.append(args.model)
    record = output_path(args.record, "--record", (".mcap",), inputs=inputs, overwrite=args.force) if args.record else None  # fmt: skip
    rerun_save = output_path(args.rerun_save, "--rerun-save", (".rrd",), inputs=inputs, overwrite=args.force) if args.rerun_save else None  # fmt: skip
    policy = load_policy(args.model)
    if kind != "sim" and args.exo is not None:
        raise ConfigError(f"--exo describes the twin's exoskeleton: it needs --backend sim, not {kind}")
    twin = twin_config_from_args(args) if kind == "sim" else None
    backend = open_backend(args.backend, twin_config=twin, rate_hz=args.rate, require_imu=needs_imu(policy),
                           can=_can_config(args) if kind == "can" else None, imu=args.imu)  # fmt: skip
    rate = 1.0 / backend.control_period_s
    controller = AssistController(policy, safety_from_args(args), rate_hz=rate, gain=args.gain)
    show = not args.quiet and sys.stderr.isatty()
    hooks: list[TickHook] = [status_printer(controller, 1.0 / rate)] if show else []
    live = None
    if args.rerun or rerun_save is not None:
        from exotwin.viz.rerun_view import LiveView

        live = LiveView(save=None if rerun_save is None else str(rerun_save))
        hooks.append(lambda i, obs, cmd: live(controller, obs, cmd))
    try:
        report = run_controller(backend, controller, args.duration, record=record, seed=args.seed, hooks=hooks,
                                metadata={"backend_spec": args.backend})  # fmt: skip
    finally:
        if live is not None:
            live.close()
        if show:
            print(file=sys.stderr)
    print(report.summary())
    if record is not None:
        print(f"recorded {record}")
    if report.stop_reason == "terminated":
        return 4
    return 3 if report.faults else 0
