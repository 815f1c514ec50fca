"""Success (and speed) against a shared SVO, the paper's Fig. 3, from the CSVs of `sumo-svo shared-svo`:
per checkpoint folder, the mean over episodes of each value phi with a 95 % bootstrap interval, and with a
reference (MACAD in the paper) each folder's paired difference from it at the same phi and episodes."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

from ..config import ConfigError
from ..stats import bootstrap_mean, paired_difference
from .markdown import interval_cell, markdown_table

_FILE = re.compile(r"eval-svo([0-9.]+)\.csv$")


def read_folder(folder: str | Path) -> dict[float, pd.DataFrame]:
    """{phi: per-episode rows} of one `sumo-svo shared-svo --out FOLDER`."""
    found = {}
    for path in sorted(Path(folder).glob("eval-svo*.csv")):
        m = _FILE.search(path.name)
        if m:
            found[float(m.group(1))] = pd.read_csv(path, comment="#").sort_values("episode")
    if not found:
        raise ConfigError(f"{folder}: no eval-svo<phi>.csv; `sumo-svo shared-svo --out {folder}` writes them")
    return dict(sorted(found.items()))


def _items(items: list[str]) -> list[tuple[str, dict[float, pd.DataFrame]]]:
    out = []
    for item in items:
        label, folder = item.rsplit("=", 1) if "=" in item else (Path(item).name, item)
        out.append((label, read_folder(folder)))
    return out


def shared_svo_table(items: list[str], metric: str = "success", reference: str | None = None,
                     resamples: int = 10_000) -> str:
    """One row per phi, one column per 'LABEL=FOLDER' item (the mean [95 % interval] of `metric`), then with
    `reference` one column per other item: its paired difference from the reference at that phi."""
    data = _items(items)
    labels = [label for label, _ in data]
    if reference is not None and reference not in labels:
        raise ConfigError(f"--reference {reference!r}: not one of the labels {labels}")
    values = sorted(set().union(*(d.keys() for _, d in data)))
    head = ["shared SVO phi", *[f"{label}: {metric} (%)" for label in labels]]
    others = [label for label in labels if label != reference] if reference else []
    head += [f"{label} - {reference}" for label in others]
    rows = []
    for phi in values:
        row = [f"{phi:g}"]
        for _, d in data:
            row.append(interval_cell(bootstrap_mean(d[phi][metric].to_numpy(float), resamples)) if phi in d else "-")
        ref = dict(data)[reference] if reference else None
        for label in others:
            d = dict(data)[label]
            if phi in d and ref is not None and phi in ref:
                a, b = d[phi], ref[phi]
                if list(a["seed"]) != list(b["seed"]):
                    raise ConfigError(f"{label} and {reference} at phi={phi:g} were evaluated on other episode seeds; "
                                      "a paired difference needs the same --seed and --episodes")
                row.append(interval_cell(paired_difference(a[metric].to_numpy(float), b[metric].to_numpy(float), resamples),
                                         signed=True))
            else:
                row.append("-")
        rows.append(row)
    return markdown_table(head, rows)


def plot_shared_svo(items: list[str], out: str | Path, reference: str | None = None,
                    metrics: tuple[str, ...] = ("success", "speed"), resamples: int = 2000) -> None:
    """Fig. 3: `metrics` against phi, one line per item with its 95 % band; the reference dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = _items(items)
    fig, axes = plt.subplots(1, len(metrics), figsize=(5.2 * len(metrics), 3.8), squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        for label, d in data:
            phis = np.array(list(d))
            stats = np.array([bootstrap_mean(d[p][metric].to_numpy(float), resamples) for p in phis])
            style = "--" if label == reference else "-"
            ax.plot(phis, stats[:, 0], style, marker="o", ms=3, label=label)
            ax.fill_between(phis, stats[:, 1], stats[:, 2], alpha=0.15)
        ax.set_xlabel("shared SVO phi (every agent)")
        ax.set_ylabel(f"{metric} (%)")
        ax.grid(alpha=0.3)
    episodes = len(next(iter(data[0][1].values())))
    axes[0][0].legend(fontsize=8)
    fig.suptitle(f"{episodes} episodes per point, 95 % bootstrap bands", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
