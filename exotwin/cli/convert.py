"""`exotwin convert`: a lab's CSV log to an exotwin MCAP recording, or a recording to CSV."""

from __future__ import annotations

import argparse
from dataclasses import replace

from exotwin.cli.options import add_force_option, input_file, int_range, output_path
from exotwin.errors import ConfigError

DEVICE_GROUPS = ("angle", "velocity", "torque", "command", "imu")
"""What a lab's device measures (the channel groups of `exotwin.io.lab_csv`)."""

NAME = "convert"
HELP = "convert a lab's CSV log to an MCAP recording, or a recording to CSV"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(NAME, help=HELP, description=HELP + " (docs/lab-data.md)")
    p.add_argument("input", help="a .csv log (header, one row per sample) or a .mcap recording")
    p.add_argument("--out", required=True, help="OUT.mcap for a CSV input, OUT.csv for a recording")
    add_force_option(p)
    p.add_argument("--columns", default=None, help='a TOML column map: [columns] channel = "header", [units], [csv]')
    p.add_argument("--device-only", action="store_true", help="keep only what a device measures (time, hip angles, velocities, torques, commands, IMUs): drops the twin's truth")  # fmt: skip
    p.add_argument("--subject", type=int_range(0, 1_000_000), default=None, help="CSV to MCAP: the subject id this log belongs to (datasets split by it)")  # fmt: skip
    p.add_argument(
        "--task", default=None, help="CSV to MCAP: what the log shows, e.g. walk-1.0 (evaluate groups by it)"
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from exotwin.io.lab_csv import GROUPS, ColumnMap, read_log, write_lab_csv, write_lab_mcap

    src = input_file(args.input, "input", (".csv", ".mcap"))
    inputs = [src]
    columns = None
    if args.columns is not None:
        inputs.append(input_file(args.columns, "--columns", (".toml",)))
        columns = ColumnMap.from_toml(inputs[-1])
    to_csv = src.suffix.lower() == ".mcap"
    if to_csv and (args.subject is not None or args.task):
        raise ConfigError("--subject and --task describe a CSV log going into MCAP; a recording keeps its own")
    dst = output_path(args.out, "--out", (".csv",) if to_csv else (".mcap",), inputs=inputs, overwrite=args.force)
    if dst.suffix.lower() == src.suffix.lower():
        raise ConfigError(f"{src} and {dst} are both {src.suffix}: convert goes from .csv to .mcap or back")
    log = read_log(src, columns)
    if args.device_only:
        keep = {n for g in DEVICE_GROUPS for n in GROUPS[g]}
        log = replace(log, channels={n: v for n, v in log.channels.items() if n in keep})
    span = f"{len(log)} samples, {log.time_s[-1] - log.time_s[0]:.2f} s" if len(log) else "0 samples"
    groups = ", ".join(log.groups) or "no channels"
    if to_csv:
        header = write_lab_csv(dst, log, columns)
        print(f"wrote {dst}: {span}, {len(header)} columns ({groups})")
    else:
        meta: dict[str, object] = {
            "source": "csv",
            "csv_file": src.name,
            "column_map": inputs[1].name if columns else None,
        }
        if args.subject is not None:
            meta["subject"] = {"index": args.subject}
        if args.task:
            meta["dataset_task"] = args.task
        messages = write_lab_mcap(dst, log, meta)
        ignored = f"; ignored columns: {', '.join(log.ignored)}" if log.ignored else ""
        print(f"wrote {dst}: {span}, {messages} messages ({groups}){ignored}")
    return 0
