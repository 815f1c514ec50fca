"""Markdown table (mean +- std over episodes) from per-episode CSVs, so docs/RESULTS.md is never typed in.

Usage: python scripts/results_table.py docs/results/rollout-*.csv [--metrics success crash arrived speed]
"""
from __future__ import annotations

import argparse

import pandas as pd


def table(paths: list[str], metrics: list[str]) -> str:
    rows = []
    for path in paths:
        df = pd.read_csv(path, comment="#")
        policy = df["policy"].iloc[0]
        cells = [f"{df[m].mean():.1f} ± {df[m].std(ddof=0):.1f}" for m in metrics]
        rows.append([df["scenario"].iloc[0], policy, str(len(df)), str(int(df["n_agents"].iloc[0])), *cells])
    head = ["scenario", "policy", "episodes", "agents", *[f"{m} (%)" for m in metrics]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("csv", nargs="+")
    parser.add_argument("--metrics", nargs="+", default=["success", "crash", "collision", "offroad", "arrived", "speed"])
    args = parser.parse_args()
    print(table(args.csv, args.metrics))


if __name__ == "__main__":
    main()
