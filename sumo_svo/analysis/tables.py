"""Tables over per-episode and per-agent CSVs: mean +- std over episodes, the in-training evaluations by
step, best.pt against the last evaluation (late degradation), and success per SVO bin."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..config import ConfigError
from ..metrics import best_key
from .markdown import markdown_table

DEFAULT_METRICS = ["success", "crash", "collision", "offroad", "arrived", "speed"]
"""The episode columns (percentages) a table shows unless told otherwise (metrics.EPISODE_COLUMNS)."""


def read_csv(path: str | Path) -> pd.DataFrame:
    """A metrics CSV (its first line a `#` metadata comment) as a DataFrame."""
    return pd.read_csv(path, comment="#")


def _check_labels(labels: list[str] | None, paths: list[str]) -> None:
    if labels is not None and len(labels) != len(paths):
        raise ConfigError(f"--labels: {len(labels)} labels for {len(paths)} CSV files; give one per file")


def episode_table(paths: list[str], metrics: list[str], labels: list[str] | None = None) -> str:
    """One row per per-episode CSV: scenario, policy (or its label), episodes, agents and the mean +- std
    over episodes of each metric."""
    _check_labels(labels, paths)
    rows = []
    for k, path in enumerate(paths):
        df = read_csv(path)
        policy = labels[k] if labels else df["policy"].iloc[0]
        cells = [f"{df[m].mean():.1f} ± {df[m].std(ddof=0):.1f}" for m in metrics]
        rows.append([df["scenario"].iloc[0], policy, len(df), int(df["n_agents"].iloc[0]), *cells])
    return markdown_table(["scenario", "policy", "episodes", "agents", *[f"{m} (%)" for m in metrics]], rows)


def read_eval(path: str | Path) -> pd.DataFrame:
    """A run's eval.csv (one row per in-training evaluation episode, with its train_step)."""
    df = read_csv(path)
    if "train_step" not in df:
        raise ConfigError(f"{path}: no train_step column; the by-step tables read a run's eval.csv")
    return df


def best_step(means: pd.DataFrame, floor: float) -> int:
    """The evaluation step best.pt holds under speed floor `floor`, from the per-step means (index
    train_step, columns success and speed): the trainer's rule (metrics.best_key) replayed in evaluation
    order, where a later evaluation must be strictly better."""
    best = None
    for step, row in means.iterrows():
        if best is None or best_key(row["success"], row["speed"], floor) > best_key(*means.loc[best, ["success", "speed"]], floor):
            best = step
    return best


def run_label(path: str | Path) -> str:
    return Path(path).parent.name  # eval.csv sits in its run folder, named after the run


def step_table(paths: list[str], metrics: list[str], labels: list[str] | None = None,
               best_min_speed: list[float] | None = None) -> str:
    """Runs' eval.csv files -> one row per file and evaluation step (the learning curve); with
    best_min_speed, one column per floor marking the evaluation best.pt holds under it."""
    _check_labels(labels, paths)
    floors = best_min_speed or []
    head = ["run", "decisions", "episodes", *[f"{m} (%)" for m in metrics], *[f"best.pt at speed >= {f:g}" for f in floors]]
    rows = []
    for k, path in enumerate(paths):
        df = read_eval(path)
        name = labels[k] if labels else run_label(path)
        steps = df.groupby("train_step")
        means = steps[["success", "speed"]].mean()
        chosen = [best_step(means, f) for f in floors]
        for step, g in steps:
            rows.append([name, f"{step:,}", len(g), *[f"{g[m].mean():.1f}" for m in metrics],
                         *["yes" if step == c else "" for c in chosen]])
    return markdown_table(head, rows)


def peak_table(paths: list[str], labels: list[str] | None = None, best_min_speed: float = 40.0) -> str:
    """Late degradation: per run, the evaluation best.pt holds (under best_min_speed) against the last one,
    on the same in-training evaluation episodes. The peak is the maximum of noisy evaluations, so the drop
    overstates the true one; evaluate best.pt and final.pt on fresh episodes to measure it."""
    _check_labels(labels, paths)
    head = ["run", "best.pt at", "success (%)", "speed (%)", "last at", "success (%)", "speed (%)", "success: last - best.pt"]
    rows = []
    for k, path in enumerate(paths):
        means = read_eval(path).groupby("train_step")[["success", "speed"]].mean()
        best, last = best_step(means, best_min_speed), means.index[-1]
        b, e = means.loc[best], means.loc[last]
        rows.append([labels[k] if labels else run_label(path), f"{best:,}", f"{b['success']:.1f}", f"{b['speed']:.1f}",
                     f"{last:,}", f"{e['success']:.1f}", f"{e['speed']:.1f}", f"{e['success'] - b['success']:+.1f}"])
    return markdown_table(head, rows)


EVENT_STEPS = ["collision_step", "offroad_step", "offroute_step", "wrong_lane_step"]
"""The per-agent columns whose first event ends an agent as a crash (metrics.AGENT_COLUMNS)."""


def svo_table(paths: list[str], bins: int = 5) -> str:
    """Per-agent CSVs -> success / off-road / speed (%) and the median crash step per SVO bin, one row per
    file and non-empty bin; the off-road share counts agents that left the road."""
    edges = [i / bins for i in range(bins + 1)]
    head = ["file", "svo", "agents", "success (%)", "offroad (%)", "speed (%)", "median crash step (crashed agents, from 0)"]
    rows = []
    for path in paths:
        df = read_csv(path)
        df["bin"] = pd.cut(df["svo"], edges, include_lowest=True)
        steps = df[EVENT_STEPS]
        df["crash_step"] = steps.where(steps >= 0).min(axis=1)  # NaN when the agent never crashed
        for interval, g in df.groupby("bin", observed=True):
            crash = g["crash_step"].median()
            rows.append([Path(path).name, f"{max(interval.left, 0.0):.1f}-{interval.right:.1f}", len(g),
                         f"{100 * g['success'].mean():.1f}", f"{100 * (g['offroad_step'] >= 0).mean():.1f}",
                         f"{100 * g['speed'].mean():.1f}", "-" if pd.isna(crash) else f"{crash:.0f}"])
    return markdown_table(head, rows)


def paired_svo_table(pairs: list[str], labels: tuple[str, str] = ("a", "b"), bins: int = 5,
                     metrics: tuple[str, ...] = ("success", "speed"), resamples: int = 10_000) -> str:
    """Two per-agent CSVs of the same episodes and agents (e.g. `voi`'s agents-true.csv and agents-noise.csv),
    one pair "A.csv,B.csv" per training seed -> per bin of the agent's own SVO (and over all agents): the
    agents, each side's mean of every metric (%) and the paired difference A - B with a 95 % interval. All
    three are one estimator: over training seeds, the mean over episodes of the per-episode mean over the
    bin's agents (paired by agent, so the difference is the difference of the sides); the interval resamples
    seeds, then episodes within them (stats.seeds_bootstrap: one pair, episodes only)."""
    from ..stats import seeds_bootstrap
    from .markdown import interval_cell

    edges = [i / bins for i in range(bins + 1)]
    merged = []
    for item in pairs:
        parts = [p for p in str(item).split(",") if p]
        if len(parts) != 2:
            raise ConfigError(f"{item!r}: give each training seed's pair as A.csv,B.csv (per-agent CSVs of the same episodes)")
        a, b = read_csv(parts[0]), read_csv(parts[1])
        try:
            m = a.merge(b, on=["seed", "agent"], suffixes=("_a", "_b"), validate="one_to_one")
        except (pd.errors.MergeError, KeyError) as exc:
            raise ConfigError(f"{parts[0]}, {parts[1]}: not two per-agent CSVs with one row per episode seed and agent "
                              f"({exc})") from None
        if len(m) != len(a) or len(m) != len(b) or not (abs(m["svo_a"] - m["svo_b"]) < 1e-6).all():
            raise ConfigError(f"{parts[0]} and {parts[1]} do not hold the same episodes, agents and SVOs: pair two "
                              "evaluations of one checkpoint on the same seeds (e.g. one `sumo-svo voi` folder)")
        m["bin"] = pd.cut(m["svo_a"], edges, include_lowest=True)
        merged.append(m)
    head = ["own SVO", "agents"]
    for k in metrics:
        head += [f"{k} {labels[0]} (%)", f"{k} {labels[1]} (%)", f"{k}: {labels[0]} - {labels[1]}"]
    groups = [(f"{max(iv.left, 0.0):.1f}-{iv.right:.1f}", [m[m["bin"] == iv] for m in merged])
              for iv in merged[0]["bin"].cat.categories] + [("all", merged)]
    rows = []
    for name, parts in groups:
        n = sum(len(p) for p in parts)
        if not n:
            continue
        row = [name, n]
        for k in metrics:
            def per_episode(v) -> list:
                return [(100 * v(p)).groupby(p["seed"]).mean().to_numpy() for p in parts if len(p)]

            side_a = np.mean([e.mean() for e in per_episode(lambda p: p[f"{k}_a"])])
            side_b = np.mean([e.mean() for e in per_episode(lambda p: p[f"{k}_b"])])
            diffs = per_episode(lambda p: p[f"{k}_a"] - p[f"{k}_b"])
            row += [f"{side_a:.1f}", f"{side_b:.1f}", interval_cell(seeds_bootstrap(diffs, resamples), signed=True)]
        rows.append(row)
    return markdown_table(head, rows)
