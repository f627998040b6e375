"""`exotwin train`: a torque predictor trained on a labelled dataset."""

from __future__ import annotations

import argparse

from exotwin.cli.options import add_force_option, int_list, int_range, output_folder, positive_float

NAME = "train"
HELP = "train a torque predictor on a labelled dataset"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(NAME, help=HELP, description=HELP)
    p.add_argument("data", help="dataset folder (labelled .mcap recordings)")
    p.add_argument("--out", required=True, help="model folder (written beside it, swapped in when complete; an existing one: only with --force)")  # fmt: skip
    add_force_option(p)
    p.add_argument("--arch", default="tcn", choices=("tcn", "lstm", "transformer"), help="tcn | lstm | transformer")
    p.add_argument("--holdout-subjects", default=None, help="comma-separated subject indices (default: the last fifth)")  # fmt: skip
    p.add_argument("--epochs", type=int_range(1, 1_000_000), default=100)
    p.add_argument("--max-minutes", type=positive_float, default=None)
    p.add_argument("--lr", type=positive_float, default=1e-4, help="Adam learning rate (paper: 1e-4)")
    p.add_argument("--seed", type=int_range(0, 2**32 - 1), default=0)
    p.add_argument("--init", default=None, help="fine-tune this model folder (keeps its architecture and normaliser)")
    p.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"), help="auto: cuda if torch sees one, else cpu")  # fmt: skip
    p.add_argument("--precision", default="auto", choices=("auto", "fp32", "fp16", "bf16"),
                   help="auto: fp16 autocast with gradient scaling on cuda, fp32 on cpu")  # fmt: skip
    p.add_argument("--stream", action=argparse.BooleanOptionalAction, default=None,
                   help="train from the memory-mapped array store (default: when memory would be short)")  # fmt: skip
    p.add_argument("--store", default=None, help="the array store's folder (default: DATA/store)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from exotwin.learn.train import TrainConfig, train

    output_folder(args.out, "--out", inputs=[args.data], overwrite=args.force)
    holdout = int_list(args.holdout_subjects, "--holdout-subjects") if args.holdout_subjects else None
    cfg = TrainConfig(arch=args.arch, epochs=args.epochs, max_minutes=args.max_minutes, lr=args.lr, seed=args.seed,
                      holdout_subjects=holdout, init_from=args.init, device=args.device, precision=args.precision,
                      stream=args.stream, store_dir=args.store)  # fmt: skip
    summary = train(args.data, args.out, cfg, progress=None)
    print(f"trained {args.arch} ({summary['parameters']:,} parameters) for {summary['epochs']} epochs in "
          f"{summary['seconds']:.0f} s on {summary['device']} ({summary['precision']}"
          f"{', streamed' if summary['streamed'] else ''}); best validation MSE {summary['best_val_mse']:.4g} N·m²; "
          f"model in {args.out}")  # fmt: skip
    return 0
