"""Markdown table (mean +- std over episodes) from per-episode CSVs, so docs/RESULTS.md is never typed in.

Usage: python scripts/results_table.py docs/results/rollout-*.csv [--metrics success crash arrived speed]
       python scripts/results_table.py --group truesvo=a-s0.csv,a-s1.csv,a-s2.csv --group macad=b-s0.csv,b-s1.csv,b-s2.csv
           [--reference macad]   (over training seeds: each seed's row, then the mean with a 95 % interval from a
           two-level bootstrap over seeds and their episodes, as rliable does; with --reference, each group's
           difference from it, paired by seed index and evaluation episode)
       python scripts/results_table.py --by-step runs/<run>/eval.csv ...   (the in-training evaluations, per step)
       python scripts/results_table.py --by-step --peak-vs-end runs/<run>/eval.csv ...   (late degradation: the
           evaluation best.pt holds against the last one, one row per run)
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


def _read_eval(path: str) -> "pd.DataFrame":
    """A run's eval.csv (one row per evaluation episode, with its train_step)."""
    df = pd.read_csv(path, comment="#")
    if "train_step" not in df:
        raise SystemExit(f"{path}: no train_step column; --by-step reads a run's eval.csv")
    return df


def _best_step(means: "pd.DataFrame", floor: float) -> int:
    """The step best.pt holds under speed floor `floor`: the trainer's rule in evaluation order (a later
    evaluation must be strictly better)."""
    from sumo_svo.rl.trainer import best_key

    best = None
    for step, row in means.iterrows():
        if best is None or best_key(row["success"], row["speed"], floor) > best_key(*means.loc[best], floor):
            best = step
    return best


def step_table(paths: list[str], metrics: list[str], labels: list[str] | None = None,
               best_min_speed: list[float] | None = None) -> str:
    """Training eval.csv files (with a train_step column) -> one row per file and evaluation step; with
    best_min_speed, one column per floor marking the evaluation best.pt would hold under it."""
    if labels is not None and len(labels) != len(paths):
        raise SystemExit(f"--labels: {len(labels)} labels for {len(paths)} CSV files; give one per file")
    floors = best_min_speed or []
    head = ["run", "decisions", "episodes", *[f"{m} (%)" for m in metrics], *[f"best.pt at speed >= {f:g}" for f in floors]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for k, path in enumerate(paths):
        df = _read_eval(path)
        name = labels[k] if labels else Path(path).parent.name
        steps = df.groupby("train_step")
        means = steps[["success", "speed"]].mean()
        chosen = [_best_step(means, f) for f in floors]
        for step, g in steps:
            cells = [f"{g[m].mean():.1f}" for m in metrics] + ["yes" if step == c else "" for c in chosen]
            lines.append("| " + " | ".join([name, f"{step:,}", str(len(g)), *cells]) + " |")
    return "\n".join(lines)


def peak_table(paths: list[str], labels: list[str] | None = None, best_min_speed: float = 40.0) -> str:
    """Late degradation: per run, the evaluation best.pt holds (under best_min_speed) against the last one,
    on the same in-training evaluation episodes. The peak is the maximum of noisy evaluations, so the drop
    overstates the true one; evaluate best.pt and final.pt on fresh episodes to measure it."""
    if labels is not None and len(labels) != len(paths):
        raise SystemExit(f"--labels: {len(labels)} labels for {len(paths)} CSV files; give one per file")
    head = ["run", "best.pt at", "success (%)", "speed (%)", "last at", "success (%)", "speed (%)", "success: last - best.pt"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for k, path in enumerate(paths):
        means = _read_eval(path).groupby("train_step")[["success", "speed"]].mean()
        name = labels[k] if labels else Path(path).parent.name
        best, last = _best_step(means, best_min_speed), means.index[-1]
        b, e = means.loc[best], means.loc[last]
        lines.append("| " + " | ".join([name, f"{best:,}", f"{b['success']:.1f}", f"{b['speed']:.1f}", f"{last:,}",
                                        f"{e['success']:.1f}", f"{e['speed']:.1f}", f"{e['success'] - b['success']:+.1f}"]) + " |")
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


def _training_seed(path: str, index: int) -> str:
    """The training seed of an evaluation CSV: the `-s<seed>` of its checkpoint's run folder (its
    metadata), else of the CSV's own path; the position in the group when neither names one."""
    import re

    from sumo_svo.metrics import read_metadata

    try:
        meta = read_metadata(path)
    except (OSError, ValueError):  # unreadable metadata: the path or the position still names it
        meta = {}
    checkpoint = str(meta.get("checkpoint", "")) if isinstance(meta, dict) else ""
    for text in (checkpoint, str(path)):
        found = re.findall(r"-s(\d+)(?:/|$)", text)
        if found:
            return found[-1]
    return f"#{index}"


def seeds_table(groups: list[str], metrics: list[str], reference: str | None = None, resamples: int = 10_000) -> str:
    """--group LABEL=csv,csv,...: per-seed rows and the over-seeds mean with an interval."""
    import numpy as np

    from sumo_svo.stats import paired_seeds_difference, seeds_bootstrap

    parsed: dict[str, list] = {}
    names: dict[str, list[str]] = {}
    for g in groups:
        if "=" not in g:
            raise SystemExit(f"--group {g!r}: use LABEL=file.csv,file.csv,...")
        label, files = g.split("=", 1)
        paths = [f for f in files.split(",") if f]
        parsed[label] = [pd.read_csv(f, comment="#") for f in paths]
        names[label] = [_training_seed(f, k) for k, f in enumerate(paths)]
    if reference is not None and reference not in parsed:
        raise SystemExit(f"--reference {reference!r}: not one of the groups {list(parsed)}")
    head = ["method", "seeds", "episodes", *[f"{m} (%)" for m in metrics]]
    if reference:
        head += [f"{m} - {reference}" for m in metrics]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, frames in parsed.items():
        for k, df in enumerate(frames):
            cells = [f"{df[m].mean():.1f}" for m in metrics]
            lines.append("| " + " | ".join([f"{label} (seed {names[label][k]})", "1", str(len(df)), *cells] + [""] * (len(metrics) if reference else 0)) + " |")
        cells = []
        for m in metrics:
            mean, lo, hi = seeds_bootstrap([df[m].to_numpy() for df in frames], resamples)
            cells.append(f"{mean:.1f} [{lo:.1f}, {hi:.1f}]")
        if reference:
            ref = parsed[reference]
            if label != reference and names[label] != names[reference]:
                raise SystemExit(f"{label} vs {reference}: seeds {names[label]} against {names[reference]}; "
                                 "list the same training seeds in the same order (pairs go by position)")
            for m in metrics:
                if label == reference:
                    cells.append("")
                    continue
                for df, rf in zip(frames, ref):
                    if list(df["seed"]) != list(rf["seed"]):
                        raise SystemExit(f"{label} vs {reference}: evaluated on other episode seeds; pair the same seeds")
                d = paired_seeds_difference([df[m].to_numpy() for df in frames], [rf[m].to_numpy() for rf in ref], resamples)
                cells.append(f"{d[0]:+.1f} [{d[1]:+.1f}, {d[2]:+.1f}]")
        lines.append("| " + " | ".join([f"**{label}** (mean over seeds)", str(len(frames)),
                                        str(int(np.sum([len(f) for f in frames]))), *cells]) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("csv", nargs="*")
    parser.add_argument("--labels", nargs="+", help="policy column text, one per CSV (default: the CSV's policy)")
    parser.add_argument("--by-svo", action="store_true", help="the CSVs are per-agent CSVs: tabulate by SVO bin")
    parser.add_argument("--by-step", action="store_true",
                        help="the CSVs are runs' eval.csv files: one row per evaluation step (the learning curve)")
    parser.add_argument("--best-min-speed", type=float, nargs="+", metavar="SPEED",
                        help="with --by-step: mark the evaluation best.pt would hold under each speed floor (TrainConfig.best_min_speed)")
    parser.add_argument("--peak-vs-end", action="store_true",
                        help="with --by-step: one row per run, the evaluation best.pt holds (under the first --best-min-speed, "
                             "default 40) against the last one")
    parser.add_argument("--metrics", nargs="+", default=["success", "crash", "collision", "offroad", "arrived", "speed"])
    parser.add_argument("--group", action="append", help="LABEL=csv,csv,...: one evaluation CSV per training seed")
    parser.add_argument("--reference", help="with --group: the group the others are compared with (paired)")
    args, rest = parser.parse_known_args()
    if args.group:
        print(seeds_table(args.group, args.metrics, args.reference))
        return
    args = parser.parse_args()
    if args.peak_vs_end and not args.by_step:
        parser.error("--peak-vs-end reads runs' eval.csv files: add --by-step")
    if args.by_svo and args.labels:
        parser.error("--labels applies to episode tables, not to --by-svo")
    if args.by_svo:
        print(svo_table(args.csv))
    elif args.by_step and args.peak_vs_end:
        print(peak_table(args.csv, args.labels, (args.best_min_speed or [40.0])[0]))
    elif args.by_step:
        print(step_table(args.csv, args.metrics, args.labels, args.best_min_speed))
    else:
        print(table(args.csv, args.metrics, args.labels))


if __name__ == "__main__":
    main()
