"""`exotwin regress`: has the assistance changed? The controller on standard gait cycles against a
stored baseline (exit 1 when a case moved beyond its tolerance)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from exotwin.cli.options import (
    PERSON_CHOICES,
    PERSON_HELP,
    add_executor_options,
    add_force_option,
    add_safety_options,
    executor_from_args,
    holds_output,
    person_from_args,
    safety_from_args,
)
from exotwin.errors import ConfigError

NAME = "regress"
HELP = "has the assistance changed? the controller on standard gait cycles vs a baseline"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(NAME, help=HELP, description=HELP)
    p.add_argument("model", help="MODEL folder, streaming .onnx or zero")
    p.add_argument("--baseline", default=None, help="folder of regress_baseline.json (default: the model folder, or the .onnx file's)")  # fmt: skip
    p.add_argument("--update", action="store_true", help="accept the current behaviour as the baseline (replacing an existing baseline: only with --force)")  # fmt: skip
    add_force_option(p)
    p.add_argument("--open-loop-only", action="store_true", help="skip the closed-loop runs in the twin")
    p.add_argument("--suite", default=None, help="a folder of your own recordings to replay instead of the standard gait cycles (open loop)")  # fmt: skip
    p.add_argument("--person", choices=PERSON_CHOICES, default=None, help=f"whose gait cycles: {PERSON_HELP.removeprefix('the person: ')}")  # fmt: skip
    add_safety_options(p)
    add_executor_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from exotwin.jobs import regress

    model = Path(args.model)
    folder = Path(args.baseline) if args.baseline else (model if model.is_dir() else model.parent)
    person = person_from_args(args)
    if args.update and not args.force and holds_output(regress.baseline_path(folder)):
        raise ConfigError(
            f"a baseline {regress.baseline_path(folder)} exists: pass --force to replace it, "
            "or --baseline DIR to record another"
        )
    if not args.update and not args.suite:
        regress.check_baseline_person(folder, person)
    t0 = time.perf_counter()
    with executor_from_args(args) as executor:
        profiles = regress.profile_policy(args.model, safety_from_args(args), gain=args.gain,
                                          closed_loop=not (args.open_loop_only or args.suite), executor=executor,
                                          suite=args.suite, person=person)  # fmt: skip
    if args.update:
        path = regress.save_baseline(profiles, folder, args.model, None if args.suite else person)
        print(f"baseline of {len(profiles)} profiles written to {path} ({time.perf_counter() - t0:.0f} s)")
        return 0
    base = regress.load_baseline(folder)
    results = []
    print(f"{'case':22s} {'peak N·m':>9s} {'baseline':>9s} {'zero crossings, %':>20s}  result")
    for p in profiles:
        b = base.get(p.key)
        problems = ["no baseline for this case (run --update)"] if b is None else regress.compare(p, b)
        results.append((p, b, problems))
        zc = ",".join(f"{100 * z:.0f}" for z in p.zero_crossings) or "-"
        print(f"{p.key:22s} {p.peak_nm:9.3f} {b.peak_nm if b else float('nan'):9.3f} {zc:>20s}  "
              f"{'PASS' if not problems else 'FAIL: ' + '; '.join(problems)}")  # fmt: skip
    fig = regress.figure(results, folder / "regress.png")
    failed = sum(1 for _, _, pr in results if pr)
    print(f"{len(results) - failed}/{len(results)} unchanged within tolerance; figure {fig} "
          f"({time.perf_counter() - t0:.0f} s)")  # fmt: skip
    return 1 if failed else 0
