"""Recognition results from files: the table of trained recognition runs (their best.json manifests and
train.csv), and the recognition error against the number of agents and against the decision step (the
paper's Figs. 4-5) from the curves CSV that `sumo-svo recog-curves` (sumo_svo.recognition.curves) collects.

The error of one step is the mean |phi_hat - phi| over its valid (observer, neighbour) pairs
(sumo_svo.metrics.recognition_errors, the definition the recognition source uses); an episode's error is
the mean of its per-step errors.
"""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from ..config import ConfigError
from .markdown import markdown_table

CURVE_COLUMNS = ["scenario", "variant", "n_agents", "episode", "seed", "step", "error", "pairs"]
"""One row per (variant, agent count, episode, decision step): the step's error over its `pairs` pairs."""

TRACE_COLUMNS = ["scenario", "variant", "seed", "step", "agent", "x", "y", "svo", "error", "pairs"]
"""One row per (decision step, agent alive at it) of one traced episode (`recog-curves --episode-csv`): the
agent's position, its true SVO, and its recognition error over its `pairs` visible learned agents (empty
when it sees none)."""

CHANCE_ERROR = 0.25
"""E|0.5 - phi| for phi ~ U[0, 1]: the error of always guessing 0.5 under the default svo=random."""


def runs_table(folders: list[str]) -> str:
    """One row per recognition run folder (best.json + train.csv): updates, validation episodes, the best
    validation MAE against the chance and best-constant baselines, the last training throughput, and which
    data it learned (the dataset's fingerprint, 12 hex digits; "-" for networks saved before it was recorded):
    two validation MAEs compare like with like only where the fingerprints agree."""
    rows = []
    for folder in folders:
        folder = Path(folder)
        if not (folder / "best.json").exists():
            raise ConfigError(f"{folder}: no best.json; pass recognition run folders (sumo-svo train-recog --out)")
        m = json.loads((folder / "best.json").read_text())
        log = pd.read_csv(folder / "train.csv", comment="#")
        b = m["baselines"]
        rows.append([m["scenario"], m["model"]["variant"], f"{int(log['updates'].max()):,}", m["val_episodes"],
                     f"{m['best_val_mae']:.4f}", f"{b['chance_0.5']:.4f}",
                     f"{b['best_constant']:.3f} ({b['best_constant_mae']:.4f})", f"{log['samples_per_s'].iloc[-1]:.0f}",
                     (m.get("dataset", {}).get("fingerprint") or "-")[:12]])
    head = ["scenario", "variant", "updates", "validation episodes", "best validation MAE", "chance (0.5)",
            "best constant (MAE)", "training samples/s", "data"]
    return markdown_table(head, rows)


def read_curves(path: str | Path) -> pd.DataFrame:
    df = pd.read_csv(path, comment="#")
    missing = [c for c in CURVE_COLUMNS if c not in df]
    if missing:
        raise ConfigError(f"{path}: not a recognition-curves CSV (lacks {missing}); `sumo-svo recog-curves` writes them")
    return df


def episode_errors(df: pd.DataFrame) -> pd.DataFrame:
    """Per (variant, n_agents, episode): the episode's error, the mean of its per-step errors."""
    return df.groupby(["variant", "n_agents", "episode"])["error"].mean().reset_index()


def curves_summary(df: pd.DataFrame, resamples: int = 10_000) -> str:
    """Per variant and agent count: the mean over episodes of the per-episode error, with its spread; then,
    with two variants or more, each variant's difference from the reference (`full` when present, else the
    first), paired by (agent count, episode): every variant scored the same episodes."""
    per = episode_errors(df)
    rows = [[v, n, len(g), f"{g['error'].mean():.4f} ± {g['error'].std(ddof=0):.4f}"]
            for (v, n), g in per.groupby(["variant", "n_agents"])]
    text = markdown_table(["variant", "agents", "episodes", "recognition error (mean over episodes)"], rows)
    variants = sorted(per["variant"].unique())
    if len(variants) < 2:
        return text
    return text + "\n\n" + variant_differences(per, "full" if "full" in variants else variants[0], resamples)


def variant_differences(per: pd.DataFrame, reference: str, resamples: int = 10_000) -> str:
    """Each other variant's error minus the reference's over the episodes both scored (episode_errors rows,
    paired by agent count and episode; every count pooled), with a 95 % paired bootstrap interval over those
    episodes, and the share of episodes in which it errs more."""
    from ..stats import paired_difference

    wide = per.pivot_table(index=["n_agents", "episode"], columns="variant", values="error")
    rows = []
    for v in [c for c in wide.columns if c != reference]:
        both = wide[[v, reference]].dropna()
        mean, lo, hi = paired_difference(both[v].to_numpy(), both[reference].to_numpy(), resamples)
        rows.append([f"{v} - {reference}", len(both), f"{mean:+.4f} [{lo:+.4f}, {hi:+.4f}]",
                     f"{100 * float((both[v] > both[reference]).mean()):.1f}"])
    return markdown_table(["difference", "episodes (every agent count)", "error difference, 95 % interval",
                           "episodes where it errs more (%)"], rows)


def plot_curves(df: pd.DataFrame, out: str | Path) -> None:
    """Two panels: the error against the agent count (95 % intervals over episodes), and against the
    decision step at the largest agent count."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for v, g in episode_errors(df).groupby("variant"):
        m = g.groupby("n_agents")["error"].agg(["mean", "sem"])
        a.errorbar(m.index, m["mean"], yerr=1.96 * m["sem"], marker="o", capsize=3, label=v)
    a.axhline(CHANCE_ERROR, color="grey", ls="--", lw=1, label="chance (always 0.5)")
    a.set_xlabel("agents in the episode")
    a.set_ylabel("recognition error  mean |phi_hat - phi|")
    a.legend()
    most = df[df["n_agents"] == df["n_agents"].max()]
    for v, g in most.groupby("variant"):
        m = g.groupby("step")["error"].mean()
        b.plot(m.index, m.values, label=v)
    b.axhline(CHANCE_ERROR, color="grey", ls="--", lw=1)
    b.set_xlabel(f"decision step ({int(df['n_agents'].max())} agents)")
    b.set_ylabel("recognition error")
    b.legend()
    fig.suptitle(f"{df['scenario'].iloc[0]}: recognition error (95 % intervals over episodes)")
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def read_trace(path: str | Path) -> pd.DataFrame:
    df = pd.read_csv(path, comment="#")
    missing = [c for c in TRACE_COLUMNS if c not in df]
    if missing:
        raise ConfigError(f"{path}: not an episode-trace CSV (lacks {missing}); `sumo-svo recog-curves --episode-csv` "
                          "writes them")
    if df.empty:
        raise ConfigError(f"{path}: the traced episode has no rows")
    return df


def traced_agent(df: pd.DataFrame) -> int:
    """The agent the picture follows: the one with the most steps that have an error (the lowest index on ties)."""
    counts = df[df["error"].notna()].groupby("agent").size()
    if counts.empty:
        raise ConfigError("the traced episode has no step where an agent saw a learned neighbour")
    return int(counts[counts == counts.max()].index.min())
