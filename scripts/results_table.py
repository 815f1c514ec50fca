"""Markdown table (mean +- std over episodes) from per-episode CSVs, so docs/RESULTS.md is never typed in.

Usage: python scripts/results_table.py docs/results/rollout-*.csv [--metrics success crash arrived speed]
       python scripts/results_table.py --by-step runs/<run>/eval.csv ...   (the in-training evaluations, per step)
       python scripts/results_table.py --by-svo AGENTS.csv ...   (per-agent CSVs from --agents-csv: success
       and speed per SVO bin; the offroad share counts agents that left the road)
"""
from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd


def table(paths: list[str], metrics: list[str], labels: list[str] | None = None) -> str:
    if labels is not None and len(labels) != len(paths):
        raise SystemExit(f"--labels: {len(labels)} labels for {len(paths)} CSV files; give one per file")
    rows = []
    for k, path in enumerate(paths):
        df = pd.read_csv(path, comment="#")
        policy = labels[k] if labels else df["policy"].iloc[0]
        cells = [f"{df[m].mean():.1f} ± {df[m].std(ddof=0):.1f}" for m in metrics]
        rows.append([df["scenario"].iloc[0], policy, str(len(df)), str(int(df["n_agents"].iloc[0])), *cells])
    head = ["scenario", "policy", "episodes", "agents", *[f"{m} (%)" for m in metrics]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def step_table(paths: list[str], metrics: list[str], labels: list[str] | None = None) -> str:
    """Training eval.csv files (with a train_step column) -> one row per file and evaluation step."""
    if labels is not None and len(labels) != len(paths):
        raise SystemExit(f"--labels: {len(labels)} labels for {len(paths)} CSV files; give one per file")
    head = ["run", "decisions", "episodes", *[f"{m} (%)" for m in metrics]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for k, path in enumerate(paths):
        df = pd.read_csv(path, comment="#")
        if "train_step" not in df:
            raise SystemExit(f"{path}: no train_step column; --by-step reads a run's eval.csv")
        name = labels[k] if labels else Path(path).parent.name
        for step, g in df.groupby("train_step"):
            cells = [f"{g[m].mean():.1f}" for m in metrics]
            lines.append("| " + " | ".join([name, f"{step:,}", str(len(g)), *cells]) + " |")
    return "\n".join(lines)


def svo_table(paths: list[str], bins: int = 5) -> str:
    """Per-agent CSVs -> success / off-road / speed (%) per SVO bin, one row per file and bin."""
    edges = [i / bins for i in range(bins + 1)]
    head = ["file", "svo", "agents", "success (%)", "offroad (%)", "speed (%)", "median crash step (crashed agents, from 0)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for path in paths:
        df = pd.read_csv(path, comment="#")
        df["bin"] = pd.cut(df["svo"], edges, include_lowest=True)
        steps = df[["collision_step", "offroad_step", "offroute_step", "wrong_lane_step"]]
        df["crash_step"] = steps.where(steps >= 0).min(axis=1)  # NaN when the agent never crashed
        for interval, g in df.groupby("bin", observed=True):
            crash = g["crash_step"].median()
            lines.append(f"| {Path(path).name} | {max(interval.left, 0.0):.1f}-{interval.right:.1f} | {len(g)} | "
                         f"{100 * g['success'].mean():.1f} | {100 * (g['offroad_step'] >= 0).mean():.1f} | "
                         f"{100 * g['speed'].mean():.1f} | {'-' if pd.isna(crash) else f'{crash:.0f}'} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("csv", nargs="+")
    parser.add_argument("--labels", nargs="+", help="policy column text, one per CSV (default: the CSV's policy)")
    parser.add_argument("--by-svo", action="store_true", help="the CSVs are per-agent CSVs: tabulate by SVO bin")
    parser.add_argument("--by-step", action="store_true",
                        help="the CSVs are runs' eval.csv files: one row per evaluation step (the learning curve)")
    parser.add_argument("--metrics", nargs="+", default=["success", "crash", "collision", "offroad", "arrived", "speed"])
    args = parser.parse_args()
    if args.by_svo and args.labels:
        parser.error("--labels applies to episode tables, not to --by-svo")
    if args.by_svo:
        print(svo_table(args.csv))
    elif args.by_step:
        print(step_table(args.csv, args.metrics, args.labels))
    else:
        print(table(args.csv, args.metrics, args.labels))


if __name__ == "__main__":
    main()
