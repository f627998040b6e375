"""`exotwin evaluate`: R², RMSE on the model's hold-out subjects, and its per-tick latency."""

from __future__ import annotations

import argparse
import json

from exotwin.cli.options import add_force_option, output_path

NAME = "evaluate"
HELP = "R², RMSE on the model's hold-out subjects"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(NAME, help=HELP, description=HELP)
    p.add_argument("model", help="model folder")
    p.add_argument("data", help="dataset folder")
    p.add_argument("--json", default=None, help="also write the metrics as JSON")
    add_force_option(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from exotwin.io.atomic import write_text_atomic
    from exotwin.jobs.evaluate import evaluate

    out = output_path(args.json, "--json", (".json",), overwrite=args.force) if args.json else None
    result = evaluate(args.model, args.data)
    o = result["overall"]
    print(f"{result['arch']} on hold-out subjects {result['holdout_subjects']}: R² {o['r2']:.3f}, RMSE {o['rmse_nm']:.3f} N·m, "
          f"nRMSE {o['nrmse']:.3f} ({o['n']} targets)")  # fmt: skip
    for group in ("per_subject", "per_task", "per_speed"):
        for name, m in result[group].items():
            label = f"{name} m/s" if group == "per_speed" else name
            print(f"  {group[4:]:8s} {label:16s} R² {m['r2']:.3f}  RMSE {m['rmse_nm']:.3f} N·m")
    if result.get("per_phase"):
        cells = "  ".join(f"{name.split('-')[0]}:{m['rmse_nm']:.3f}" for name, m in result["per_phase"].items())
        print(f"  phase    RMSE N·m by gait phase % ({', '.join(result['phase_sources'])}): {cells}")
    if "latency" in result:
        lat = result["latency"]
        print(f"  latency  {lat['median_ms']:.3f} ms median, {lat['p99_ms']:.3f} ms p99 per tick "
              "(as the controller runs it, 1 thread)")  # fmt: skip
    if out is not None:
        write_text_atomic(out, json.dumps(result, indent=2))
    return 0
