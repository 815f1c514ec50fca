"""Training curves from run folders (a thin wrapper over sumo_svo.analysis.training; the same as
`sumo-svo plot training`): success and normalised speed of training episodes (rolling mean) and of the
periodic deterministic evaluations, against the training step.

Usage: python scripts/plot_training.py RUN_DIR [RUN_DIR ...] --out docs/training-bottleneck.png [--window 50]
"""
from __future__ import annotations

import argparse

from sumo_svo.analysis.training import plot_training
from sumo_svo.config import ConfigError


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+")
    parser.add_argument("--out", required=True)
    parser.add_argument("--window", type=int, default=50, help="episodes in the rolling mean of training rows")
    args = parser.parse_args()
    try:
        plot_training(args.runs, args.out, args.window)
    except ConfigError as exc:
        raise SystemExit(f"error: {exc}") from None
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
