"""`exotwin dataset`: simulate and label a population for training."""

from __future__ import annotations

import argparse
import time

from exotwin.cli.options import (
    PERSON_CHOICES,
    PERSON_HELP,
    add_executor_options,
    add_force_option,
    executor_from_args,
    finite_float,
    int_list,
    int_range,
    person_from_args,
    positive_float,
)
from exotwin.errors import ConfigError

NAME = "dataset"
HELP = "simulate and label a population for training"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(NAME, help=HELP, description=HELP)
    p.add_argument("--out", required=True, help="dataset folder (one of the same settings is continued, its recordings kept; one of other settings: only with --force)")  # fmt: skip
    add_force_option(p)
    p.add_argument("--subjects", type=int_range(1, 100_000), default=8, help="subjects 1..N of the population (default 8)")  # fmt: skip
    p.add_argument("--minutes", type=positive_float, default=1.0, help="minutes per subject and task (default 1)")
    p.add_argument("--tasks", default=None, help="comma-separated task names (default: walking at 3 speeds, incline, stairs, speed changes)")  # fmt: skip
    p.add_argument("--seed", type=int_range(0, 2**32 - 1), default=0)
    p.add_argument("--controller", default=None, help="collect with this model in the loop (default: zero torque)")
    p.add_argument("--gain-range", default="0,4", help="with --controller: assistance gain drawn per recording")
    p.add_argument("--subject-ids", default=None, help="comma-separated subjects instead of 1..N")
    p.add_argument("--person", choices=PERSON_CHOICES, default=None, help=PERSON_HELP)
    add_executor_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from exotwin.jobs.dataset import DEFAULT_TASKS, build_dataset

    tasks = tuple(t for t in args.tasks.split(",") if t) if args.tasks else DEFAULT_TASKS
    ids = int_list(args.subject_ids, "--subject-ids") if args.subject_ids else None
    try:
        lo, hi = (finite_float(v) for v in args.gain_range.split(","))
    except (ValueError, argparse.ArgumentTypeError):
        raise ConfigError(f"--gain-range must be LOW,HIGH (finite numbers), got {args.gain_range!r}") from None
    if not 0.0 <= lo <= hi <= 20.0:
        raise ConfigError(f"--gain-range must be LOW,HIGH with 0 <= LOW <= HIGH <= 20, got {args.gain_range!r}")
    person = person_from_args(args)
    t0 = time.perf_counter()
    with executor_from_args(args) as executor:
        index = build_dataset(args.out, args.subjects, args.minutes, tasks, args.seed, args.jobs, progress=None,
                              controller=args.controller, gain_range=(lo, hi), subject_ids=ids,
                              executor=executor, person=person, force=args.force)  # fmt: skip
        summary = executor.summary()
    n = len(index["recordings"])
    hours = sum(e["duration_s"] for e in index["recordings"]) / 3600
    print(f"dataset {args.out}: {n} labelled recordings, {hours:.2f} h, {person} person, {time.perf_counter() - t0:.1f} s")  # fmt: skip
    if summary:
        print(summary)
    return 0
