"""`exotwin demo`: the end-to-end demo on built-in defaults.

Its folder: `--out` (default out/demo). Without `--out`, an out/demo that holds files is left as it
is and the first free out/demo-2, out/demo-3, ... is used (the first printed line says which); an
explicit `--out` that holds files is refused unless `--force`, which lets the demo write into it
(out/demo itself without `--out`), replacing its files of the same names.
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

from exotwin.cli.options import add_force_option, holds_output, output_folder

NAME = "demo"
HELP = "the end-to-end demo on built-in defaults"
DEFAULT_OUT = Path("out/demo")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(NAME, help=HELP, description=HELP)
    p.add_argument("--out", default=None, help=f"output folder (default {DEFAULT_OUT}, or the first free {DEFAULT_OUT}-2, -3, ... when it holds files)")  # fmt: skip
    add_force_option(p)
    p.add_argument("--quick", action="store_true", help="a short version (used by the tests)")
    p.set_defaults(run=run)


def free_folder(base: Path) -> Path:
    """`base`, or when it holds files the first of base-2, base-3, ... that does not."""
    for n in itertools.count(1):
        candidate = base if n == 1 else base.with_name(f"{base.name}-{n}")
        if not holds_output(candidate):
            return candidate
    raise AssertionError("unreachable")


def run(args: argparse.Namespace) -> int:
    from exotwin.jobs.demo import run_demo

    if args.out is None and not args.force:
        out = free_folder(DEFAULT_OUT)
        if out != DEFAULT_OUT:
            print(f"{DEFAULT_OUT} holds an earlier demo: writing to {out} (--out DIR to choose, --force to replace)")
    else:
        out = DEFAULT_OUT if args.out is None else Path(args.out)
    output_folder(out, "--out", overwrite=args.force)
    run_demo(out, quick=args.quick)
    return 0
