"""Training curves from run folders: success and normalised speed of the training episodes (rolling mean)
and of the periodic deterministic evaluations, against the training step. Reads only train.csv and
eval.csv; each run is labelled by its folder name. (Crash is 100 - success, so it is not drawn.)"""
from __future__ import annotations

from pathlib import Path

import pandas as pd

from ..config import ConfigError

PANELS = (("success", "success (% of agents)"), ("speed", "normalised speed (%)"))


def plot_training(runs: list[str], out: str | Path, window: int = 50) -> None:
    """Draw the curves of `runs` (run folders) to `out`; `window` episodes in the rolling mean."""
    if window < 1:
        raise ConfigError(f"--window {window}: need at least 1 episode")
    for run in runs:
        if not (Path(run) / "train.csv").exists():
            raise ConfigError(f"{run}: no train.csv; pass run folders (sumo-svo train --out)")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4), sharex=True)
    for run in map(Path, runs):
        train = pd.read_csv(run / "train.csv", comment="#")
        evals = pd.read_csv(run / "eval.csv", comment="#") if (run / "eval.csv").exists() else None
        for ax, (key, _) in zip(axes, PANELS):
            line, = ax.plot(train["train_step"], train[key].rolling(window, min_periods=1).mean(), lw=1.0,
                            label=f"{run.name} (training episodes, mean of {window})")
            if evals is not None:
                ev = evals.groupby("train_step")[key].mean()
                agents = int(evals["n_agents"].iloc[0]) if "n_agents" in evals and len(evals) else None
                ax.plot(ev.index, ev.values, "o-", color=line.get_color(), ms=4,
                        label=f"{run.name} (evaluation{f', {agents} agents' if agents else ''})")
    for ax, (_, ylabel) in zip(axes, PANELS):
        ax.set_xlabel("training step (decisions)")
        ax.set_ylabel(ylabel)
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
