"""`exotwin view`: a Rerun view of recordings (torque vs gait phase, signals, IMUs, the twin in 3D;
`--3d`: the 3D person alone, with its muscles and metabolic power)."""

from __future__ import annotations

import argparse
import time

from exotwin.cli.options import add_force_option, input_file, output_path

NAME = "view"
HELP = "Rerun view of recordings: torque vs gait phase, signals, IMUs"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(NAME, help=HELP, description=HELP)
    p.add_argument("files", nargs="+", help="one or more .mcap recordings (one series each)")
    p.add_argument("--save", default=None, help="write OUT.rrd (default: next to the first file)")
    add_force_option(p)
    p.add_argument("--serve", action="store_true", help="serve Rerun's web viewer on loopback")
    p.add_argument("--spawn", action="store_true", help="open the native Rerun viewer")
    p.add_argument("--3d", dest="person3d", action="store_true",
                   help="the 3D person alone (a --person myoleg recording): its bones and the exoskeleton from "
                   "the model's geometry, muscles coloured by activation, metabolic power")  # fmt: skip
    p.add_argument("--fps", type=float, default=25.0,
                   help="frames per second at which the 3D person is posed (default 25)")  # fmt: skip
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from exotwin.viz.rerun_view import build_view

    files = [input_file(f, "recording", (".mcap",)) for f in args.files]
    save = args.save
    if save is None and not args.serve and not args.spawn:
        save = str(files[0].with_suffix(".rrd"))
    if save is not None:
        save = str(output_path(save, "--save", (".rrd",), inputs=files, overwrite=args.force))
    build_view([str(f) for f in files], save=save, spawn=args.spawn, serve=args.serve, person3d=args.person3d,
               fps=args.fps)  # fmt: skip
    if save:
        print(f"wrote {save}: open it with `rerun {save}`")
    if args.serve:
        print("serving; Ctrl-C to stop")
        while True:
            time.sleep(1.0)
    return 0
