"""`exotwin identify`: the exoskeleton model (paper Eq. 1) from a log of the device moving under
a known torque, written as a TOML file that `exotwin estimate --params` reads."""

from __future__ import annotations

import argparse

from exotwin.cli.options import add_force_option, finite_float, input_file, int_range, output_path, positive_float
from exotwin.errors import ConfigError

NAME = "identify"
HELP = "fit the exoskeleton model (Eq. 1: M, C, G, T0, friction) to a log with known torque"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(NAME, help=HELP, description=HELP + " (docs/lab-data.md)")
    p.add_argument("log", help="a .mcap recording (exotwin simulate --task identify, exotwin convert) or a lab .csv")
    p.add_argument("--out", required=True, help="OUT.toml with a [params] table (for exotwin estimate --params)")
    add_force_option(p)
    p.add_argument("--columns", default=None, help="CSV only: a TOML column map (see exotwin convert)")
    p.add_argument("--torque", default="measured", choices=("measured", "command"), help="which torque drove the device: measured (/exo/joint_states effort, default) or command (/exo/torque_command)")  # fmt: skip
    p.add_argument("--hip", default="both", choices=("both", "left", "right"), help="the hips to fit (default both, pooled)")  # fmt: skip
    g = p.add_argument_group("fit")
    g.add_argument("--window", type=int_range(1, 1001), default=7, help="Savitzky-Golay smoothing window, samples (odd, default 7)")  # fmt: skip
    g.add_argument("--min-speed", type=finite_float, default=1.0, help="leave out samples slower than this, rad/s (default 1: Coulomb friction's breakaway)")  # fmt: skip
    g.add_argument("--torque-lag", type=finite_float, default=None, help="the torque's lag, samples (default: found from the data)")  # fmt: skip
    g.add_argument("--no-friction", action="store_true", help="fit Eq. 1 as printed, without Coulomb friction")
    g.add_argument("--inertia", type=positive_float, default=None, help="hold M at this value, kg·m² (a free swing with zero torque needs it)")  # fmt: skip
    g.add_argument("--k1", type=finite_float, default=0.0, help="K1 to write for the interaction model, N·m·s/rad (default 0: the device alone)")  # fmt: skip
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from exotwin.estimate.identify import identify
    from exotwin.io.atomic import write_text_atomic
    from exotwin.io.lab_csv import ColumnMap, read_log

    src = input_file(args.log, "log", (".mcap", ".csv"))
    inputs = [src]
    columns = None
    if args.columns is not None:
        if src.suffix.lower() != ".csv":
            raise ConfigError("--columns maps a CSV's columns; a .mcap recording needs none")
        inputs.append(input_file(args.columns, "--columns", (".toml",)))
        columns = ColumnMap.from_toml(inputs[-1])
    dst = output_path(args.out, "--out", (".toml",), inputs=inputs, overwrite=args.force)
    if args.k1 < 0:
        raise ConfigError(f"--k1 must be >= 0 N·m·s/rad, got {args.k1:g}")
    log = read_log(src, columns)
    angle = log.group("angle")
    if angle is None:
        raise ConfigError(f"{src} has no hip angles (/exo/joint_states position, or q_left_rad/q_right_rad columns)")
    torque = log.group("torque" if args.torque == "measured" else "command")
    if torque is None:
        other = "--torque command" if args.torque == "measured" else "--torque measured"
        where = "/exo/joint_states effort" if args.torque == "measured" else "/exo/torque_command"
        hint = f"; it has the other one: pass {other}" if log.group("command" if args.torque == "measured" else "torque") is not None else ""  # fmt: skip
        raise ConfigError(f"{src} has no {args.torque} motor torque ({where}){hint}: identify needs the torque that moved the device")  # fmt: skip
    velocity = log.group("velocity")
    cols = {"both": [0, 1], "left": [0], "right": [1]}[args.hip]
    names = tuple(("left", "right")[c] for c in cols)
    result = identify(
        log.time_s,
        angle[:, cols],
        torque[:, cols],
        None if velocity is None or not np.isfinite(velocity).any() else velocity[:, cols],
        window=args.window,
        min_speed_rad_s=args.min_speed,
        friction=not args.no_friction,
        torque_lag_samples=args.torque_lag,
        inertia_kg_m2=args.inertia,
        hips=names,
        source=src.name,
    )
    result.settings["torque"] = args.torque
    text = result.to_toml(src.name, k1_nms_rad=args.k1)
    write_text_atomic(dst, text)
    print(f"identified Eq. 1 from {src} ({len(log)} samples, {args.torque} torque) -> {dst}")
    for line in result.report():
        print("  " + line)
    for note in result.notes:
        print(f"  note: {note}")
    return 0
