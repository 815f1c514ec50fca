"""Over training seeds: each seed's row, the mean over seeds with a 95 % interval from the two-level
bootstrap of sumo_svo.stats (seeds, then episodes within each seed), and with a reference, each group's
difference from it: paired by evaluation episode always, and by seed only where both groups hold the same
trained runs (by checkpoint SHA-256, seed by seed: one policy under two neighbour-SVO sources); two
methods' separate trainings have their seeds resampled independently (stats.seeds_difference). Each
difference also carries `t [lo, hi]`, the interval from the per-seed means (stats.seed_t_interval), since
a bootstrap over 2-3 seeds is too narrow. Also the tables the experiment runner writes for a folder of
runs, and how fast methods learn over their seeds (learning_table, from the runs' in-training evaluations)."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

from ..config import ConfigError
from ..metrics import read_metadata
from ..stats import paired_seeds_difference, seed_t_interval, seeds_bootstrap, seeds_difference
from .markdown import interval_cell, markdown_table
from .tables import read_csv, read_eval, run_label

RUNNER_METRICS = ["success", "crash", "speed"]
"""The columns of the runner's over-seeds tables."""


def training_seed(path: str | Path, index: int) -> str:
    """The training seed of an evaluation CSV: the `-s<seed>` of its checkpoint's run folder (its
    metadata), else of the CSV's own path; `#<index>` (its position in the group) when neither names one."""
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


def parse_group(text: str, what: str = "evaluation CSV") -> tuple[str, list[str]]:
    """'LABEL=a.csv,b.csv,...' (one `what` per training seed) -> (label, paths)."""
    label, sep, files = text.partition("=")
    paths = [f for f in files.split(",") if f]
    if not sep or not label:
        raise ConfigError(f"--group {text!r}: write LABEL=EVAL_CSV[,EVAL_CSV...], one {what} per training seed")
    if not paths:
        raise ConfigError(f"--group {text!r}: no {what} named; write LABEL=EVAL_CSV[,EVAL_CSV...]")
    return label, paths


def seeds_table(groups: list[str] | dict[str, list[str]], metrics: list[str], reference: str | None = None,
                resamples: int = 10_000) -> str:
    """Per-seed rows and the over-seeds mean [95 % interval] of each group; with `reference` (a group's
    label), each other group's difference from it, paired by evaluation episode, and by seed position only
    where both groups are the same checkpoints (see the module's docstring).
    `groups`: 'LABEL=csv,csv,...' strings (the CLI's --group) or {label: [csv, ...]}."""
    if not isinstance(groups, dict):
        groups = dict(parse_group(g) for g in groups)
    frames = {label: [read_csv(f) for f in paths] for label, paths in groups.items()}
    names = {label: [training_seed(f, k) for k, f in enumerate(paths)] for label, paths in groups.items()}
    if reference is not None and reference not in frames:
        raise ConfigError(f"--reference {reference!r}: not one of the groups {list(frames)}")
    head = ["method", "seeds", "episodes", *[f"{m} (%)" for m in metrics]]
    if reference:
        head += [f"{m} - {reference}" for m in metrics]
    blank = [""] * (len(metrics) if reference else 0)
    rows = []
    for label, dfs in frames.items():
        for k, df in enumerate(dfs):
            rows.append([f"{label} (seed {names[label][k]})", 1, len(df), *[f"{df[m].mean():.1f}" for m in metrics], *blank])
        cells = [interval_cell(seeds_bootstrap([df[m].to_numpy() for df in dfs], resamples)) for m in metrics]
        if reference:
            cells += blank if label == reference else _differences(
                label, dfs, reference, frames[reference], names, metrics, resamples,
                same_checkpoints(label, groups[label], reference, groups[reference]))
        rows.append([f"**{label}** (mean over seeds)", len(dfs), int(np.sum([len(f) for f in dfs])), *cells])
    return markdown_table(head, rows)


def _differences(label: str, dfs: list[pd.DataFrame], reference: str, ref: list[pd.DataFrame],
                 names: dict[str, list[str]], metrics: list[str], resamples: int, same_runs: bool) -> list[str]:
    """The difference cells of one group against the reference: the bootstrap interval, then `t [lo, hi]`,
    the interval from the per-seed means (stats.seed_t_interval; "t n/a" with one seed a side). Every run
    must have played the same evaluation episodes. `same_runs` (both groups are the same checkpoints, seed
    by seed): pairs go by seed position too, so the seeds must line up; otherwise each side's seeds are
    resampled on their own."""
    if same_runs and names[label] != names[reference]:
        raise ConfigError(f"{label} vs {reference}: seeds {names[label]} against {names[reference]}; "
                          "list the same training seeds in the same order (pairs go by position)")
    episodes = list(ref[0]["seed"])
    for df in [*dfs, *ref]:
        if list(df["seed"]) != episodes:
            raise ConfigError(f"{label} vs {reference}: evaluated on other episode seeds; pair the same seeds")
    # one seed a side: both forms are the paired bootstrap over episodes (the seed form keeps its exact draws)
    diff = paired_seeds_difference if same_runs or (len(dfs) == 1 and len(ref) == 1) else seeds_difference
    cells = []
    for m in metrics:
        a, b = [df[m].to_numpy() for df in dfs], [rf[m].to_numpy() for rf in ref]
        t = seed_t_interval(a, b, paired=same_runs)
        cells.append(interval_cell(diff(a, b, resamples), signed=True)
                     + ("; t n/a" if t is None else "; t " + interval_cell(t, signed=True).split(" ", 1)[1]))
    return cells


def _identity(path: str) -> str | None:
    """What names the trained run an evaluation CSV evaluated: its checkpoint's SHA-256, else its path."""
    try:
        meta = read_metadata(path)
    except (OSError, ValueError):
        return None
    if not isinstance(meta, dict):
        return None
    return meta.get("checkpoint_sha256") or (f"path:{meta['checkpoint']}" if meta.get("checkpoint") else None)


def same_checkpoints(label: str, a: list[str], reference: str, b: list[str]) -> bool:
    """Whether two groups' CSVs evaluate the same trained runs, seed by seed (one policy under two
    neighbour-SVO sources): then they pair by seed. Groups that share some runs, or the same runs in
    another order, are a mistake in the listing and refused; groups of separate runs are not paired."""
    ia, ib = [_identity(p) for p in a], [_identity(p) for p in b]
    if len(a) == len(b) and all(x is not None and x == y for x, y in zip(ia, ib)):
        return True
    shared = {x for x in ia if x is not None} & {y for y in ib if y is not None}
    if shared:
        raise ConfigError(f"{label} vs {reference}: the groups share {len(shared)} trained run(s) but not seed by seed "
                          "in the same order; list one checkpoint's evaluations at the same position in both groups "
                          "(to pair them by seed), or separate trainings in each (to compare methods)")
    return False


def run_name(scenario: str, method: str, seed: int, tag: str = "") -> str:
    """The runner's run folder name: <scenario>-<method><tag>-s<seed> (tag '' for svo=random)."""
    return f"{scenario}-{method}{tag}-s{seed}"


def runs_with_true_and_noise(runs: Path, scenario: str, method: str, seeds: list[int], tag: str = "") -> bool:
    """Whether every seed's run holds the `true` and `noise` evaluations (voi/eval-true.csv, eval-noise.csv)."""
    return all((runs / run_name(scenario, method, s, tag) / "voi" / f"eval-{src}.csv").exists()
               for s in seeds for src in ("true", "noise"))


def runner_tables(runs: str | Path, scenario: str, methods: list[str], seeds: list[int], *, tag: str = "",
                  episodes: int = 200, reference: str | None = None, true_vs_noise: list[str] | None = None,
                  metrics: list[str] | None = None, resamples: int = 10_000) -> str:
    """The over-seeds tables of a folder of runs laid out as the runner writes them
    (<runs>/<scenario>-<method><tag>-s<seed>/eval-<episodes>.csv and voi/eval-<source>.csv): the methods
    against `reference` (default the last method), then for each method in `true_vs_noise` (default: those
    whose runs all hold voi/eval-true.csv and eval-noise.csv) `true` against `noise` neighbour SVOs.
    Tables are separated by a blank line."""
    runs = Path(runs)
    metrics = metrics or RUNNER_METRICS
    reference = reference or methods[-1]

    def csvs(method: str, name: str) -> list[str]:
        return [str(runs / run_name(scenario, method, s, tag) / name) for s in seeds]

    missing = [p for m in methods for p in csvs(m, f"eval-{episodes}.csv") if not Path(p).exists()]
    if missing:
        raise ConfigError(f"evaluations missing: {', '.join(missing)}")
    parts = [seeds_table({m: csvs(m, f"eval-{episodes}.csv") for m in methods}, metrics, reference, resamples)]
    if true_vs_noise is None:
        true_vs_noise = [m for m in methods if runs_with_true_and_noise(runs, scenario, m, seeds, tag)]
    for m in true_vs_noise:
        parts.append(seeds_table({f"{m}, true SVOs": csvs(m, "voi/eval-true.csv"), f"{m}, noise": csvs(m, "voi/eval-noise.csv")},
                                 metrics, f"{m}, true SVOs", resamples))
    return "\n\n".join(parts)


def seeds_in(runs: str | Path, scenario: str, method: str, tag: str = "") -> list[int]:
    """The training seeds of a method's runs present under `runs`, ascending."""
    pattern = re.compile(re.escape(f"{scenario}-{method}{tag}-s") + r"(\d+)$")
    found = (pattern.match(p.name) for p in Path(runs).iterdir() if p.is_dir())
    return sorted(int(m.group(1)) for m in found if m)


def learning_table(groups: list[str], threshold: float = 75.0, late_from: int = 50_000,
                   reference: str | None = None, late_until: int | None = None) -> str:
    """How fast methods learn, from their runs' in-training evaluations: `groups` are "LABEL=EVAL_CSV,..."
    (one run's eval.csv per training seed). Per run: the first evaluation step whose mean success reaches
    `threshold` % ("-" if none did within its budget) and the mean success of the evaluations at or after
    `late_from` decisions (each step weighted alike), and, with `late_until`, at or before it (so runs
    stopped at different budgets are compared over one window). Per group: how many seeds reached the threshold, and the
    mean over seeds of the late success, with Welch's t interval against `reference` over the seed means
    (stats.seed_t_interval; the in-training evaluations are few episodes each, 20-50 here, on seeds apart from
    every held-out evaluation, so a run's value is noisy and the interval over seeds carries that noise)."""
    parsed = [parse_group(spec, "eval.csv") for spec in groups]
    labels = [label for label, _ in parsed]
    every = [Path(f).resolve() for _, files in parsed for f in files]
    if len(set(every)) != len(every):
        raise ConfigError("--group: an eval.csv is named twice; each training run counts once, in one group")
    if len(set(labels)) != len(labels):
        raise ConfigError(f"--group labels repeat: {labels}; give each method its own label")
    if reference is not None and reference not in labels:
        raise ConfigError(f"--reference {reference!r}: not one of the groups {labels}")
    if late_until is not None and late_until < late_from:
        raise ConfigError(f"--late-until {late_until:,} is before --late-from {late_from:,}: give a window that ends after it starts")
    window = f"{late_from:,}" if late_until is None else f"{late_from:,}-{late_until:,}"
    runs = {}  # label -> [(run name, first step reaching the threshold or None, late mean success)]
    for label, paths in parsed:
        runs[label] = []
        for path in paths:
            means = read_eval(path).groupby("train_step")["success"].mean()
            hit = means.index[means.values >= threshold]
            tail = means[(means.index >= late_from) & (means.index <= (np.inf if late_until is None else late_until))]
            if tail.empty:
                raise ConfigError(f"{path}: no in-training evaluation at {'or after ' if late_until is None else ''}"
                                  f"{window} decisions; widen the window (--late-from, --late-until) or pass runs trained that far")
            runs[label].append((run_label(path), int(hit[0]) if len(hit) else None, float(tail.mean())))
    rows = []
    for label, found in runs.items():
        rows += [[f"{label} ({name})", "-" if first is None else f"{first:,}", f"{value:.1f}", ""] for name, first, value in found]
        diff = ""
        if reference is not None and label != reference:
            a, b = [v for *_, v in found], [v for *_, v in runs[reference]]
            t = seed_t_interval([np.array([v]) for v in a], [np.array([v]) for v in b], paired=False)
            diff = (f"{np.mean(a) - np.mean(b):+.1f}; t n/a (one seed a side: no spread)" if t is None
                    else f"{t[0]:+.1f}; t [{t[1]:+.1f}, {t[2]:+.1f}]")
        reached = sum(first is not None for _, first, _ in found)
        rows.append([f"**{label}** ({reached} of {len(found)} seeds reached {threshold:g} %)", "",
                     f"{np.mean([v for *_, v in found]):.1f}", diff])
    head = ["run", f"first evaluation at >= {threshold:g} % success (decisions)", f"mean success {'from ' if late_until is None else 'at '}{window} (%)",
            f"late success - {reference}"]
    if reference is None:
        head, rows = head[:-1], [r[:-1] for r in rows]
    return markdown_table(head, rows)
