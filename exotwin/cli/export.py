"""`exotwin export`: a trained TCN to ONNX (windowed, or the streaming step)."""

from __future__ import annotations

import argparse

from exotwin.cli.options import add_force_option, output_path
from exotwin.errors import ConfigError

NAME = "export"
HELP = "export a trained TCN to ONNX (windowed, or the streaming step)"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(NAME, help=HELP, description=HELP)
    p.add_argument("model", help="model folder")
    p.add_argument("--out", required=True, help="FILE.onnx (with --streaming also its FILE.json)")
    add_force_option(p)
    p.add_argument("--streaming", action="store_true", help="export the one-sample step with explicit state tensors")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from exotwin.learn.export import export_onnx
    from exotwin.learn.model_folder import load_model
    from exotwin.learn.models import TCN

    out = output_path(args.out, "--out", (".onnx",), inputs=[args.model], overwrite=args.force)
    if args.streaming:  # the step's sidecar, FILE.json, is an output too
        output_path(out.with_suffix(".json"), "--out's sidecar", (".json",), overwrite=args.force)
    model, norm, config = load_model(args.model)
    if not isinstance(model, TCN):
        raise ConfigError(f"export supports the TCN; {args.model} holds a {config['arch']}")
    info = export_onnx(model, norm, out, streaming=args.streaming)
    kind = "streaming step" if args.streaming else "windowed model"
    print(f"wrote the {kind} to {out}: inputs {info['inputs']}, outputs {info['outputs']}")
    return 0
