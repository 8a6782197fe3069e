"""``python -m terraingen.train``: train the student by DAgger and export it to ONNX.

    python -m terraingen.train --out out/train            # the shipped student's run
    python -m terraingen.train --smoke --out out/smoke    # seconds, tiny network (CI)
    python -m terraingen.train --out out/train --table policies/   # and the model card

Writes DIR/student.onnx, student.pt, train_log.csv, training.json and checkpoints/; with
--table also the model card (terraingen.train.card: the eval tables by the terraingen CLI).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m terraingen.train", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("out/train"), help="output folder (default out/train)")
    p.add_argument("--smoke", action="store_true", help="a run of seconds with a tiny network")
    p.add_argument("--seed", type=int, default=None, help="master seed (default 0)")
    p.add_argument("--iterations", type=int, default=None, help="override the number of iterations")
    p.add_argument("--resume", action="store_true", help="continue from DIR/checkpoints/last.pt")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--table", type=Path, default=None,
                   help="then evaluate the student with the terraingen CLI and write its model card here")
    p.add_argument("--cli", default=None, help="the terraingen binary for --table (default: target/release/terraingen)")
    args = p.parse_args(argv)
    try:
        from . import dagger
    except ImportError as e:  # torch, onnx or onnxscript missing
        print(f"error: {e}; install the training extra: pip install '.[train]'", file=sys.stderr)
        return 2
    if args.table is not None:  # before hours of training: the CLI the table needs is there
        from .card import find_cli

        try:
            find_cli(args.cli)
        except FileNotFoundError as e:
            print(f"error: --table: {e}", file=sys.stderr)
            return 2
    cfg = dagger.smoke_config() if args.smoke else dagger.TrainConfig()
    if args.seed is not None:
        if args.seed < 0:
            p.error(f"--seed {args.seed}: expected an unsigned integer")
        cfg.seed = args.seed
    if args.iterations is not None:
        if args.iterations < 1:
            p.error(f"--iterations {args.iterations}: expected at least 1")
        cfg.iterations = args.iterations
    summary = dagger.train(cfg, args.out, progress=not args.no_progress, resume=args.resume)
    if args.table is not None:
        from . import card

        card.make_card(args.out / "student.onnx", args.out / "training.json", args.table, args.cli)
    last = summary["evals"][-1] if summary["evals"] else {}
    print(json.dumps(dict(out=str(args.out), env_steps=summary["env_steps"], wall_s=summary["wall_s"],
                          heldout_student=last.get("success"), heldout_teacher=summary["heldout_teacher"]["success"])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
