"""Training curves from run folders: success and normalised speed of training episodes (rolling mean)
and of the periodic deterministic evaluations, against the training step. Reads only train.csv /
eval.csv; each run is labelled by its folder name. (Crash is 100 - success, so it is not drawn.)

Usage: python scripts/plot_training.py RUN_DIR [RUN_DIR ...] --out docs/training-bottleneck.png [--window 50]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+")
    parser.add_argument("--out", required=True)
    parser.add_argument("--window", type=int, default=50, help="episodes in the rolling mean of training rows")
    args = parser.parse_args()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4), sharex=True)
    for run in args.runs:
        run = Path(run)
        train = pd.read_csv(run / "train.csv", comment="#")
        label = run.name
        for ax, key in zip(axes, ("success", "speed")):
            line, = ax.plot(train["train_step"], train[key].rolling(args.window, min_periods=1).mean(), lw=1.0,
                            label=f"{label} (training episodes, mean of {args.window})")
            if (run / "eval.csv").exists():
                ev = pd.read_csv(run / "eval.csv", comment="#").groupby("train_step")[key].mean()
                ax.plot(ev.index, ev.values, "o-", color=line.get_color(), ms=4, label=f"{label} (evaluation, 20 agents)")
    for ax, key in zip(axes, ("success", "speed")):
        ax.set_xlabel("training step (decisions)")
        ax.set_ylabel("success (% of agents)" if key == "success" else "normalised speed (%)")
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
