"""Recognition runs as a table, from their checkpoints' manifests and train.csv (never typed in).

Usage: python scripts/recog_table.py checkpoints/recog-bottleneck-full checkpoints/recog-bottleneck-wo-map ...
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pandas as pd


def main(folders: list[str]) -> None:
    print("| scenario | variant | updates | validation episodes | best validation MAE | chance (0.5) | best constant (MAE) | training samples/s |")
    print("|---|---|---|---|---|---|---|---|")
    for folder in folders:
        m = json.loads((Path(folder) / "best.json").read_text())
        log = pd.read_csv(Path(folder) / "train.csv", comment="#")
        b = m["baselines"]
        print(f"| {m['scenario']} | {m['model']['variant']} | {int(log['updates'].max()):,} | {m['val_episodes']} | "
              f"{m['best_val_mae']:.4f} | {b['chance_0.5']:.4f} | {b['best_constant']:.3f} ({b['best_constant_mae']:.4f}) | "
              f"{log['samples_per_s'].iloc[-1]:.0f} |")


if __name__ == "__main__":
    main(sys.argv[1:])
