"""The value-of-information summary: one line per `sumo-svo voi` report (voi.json), the reference
source's success and speed, the paired differences of the controls from it, the speed gap between the top
and bottom SVO bins and how often the lower-SVO agent of a contested pair passes first."""
from __future__ import annotations

import json
from pathlib import Path

from ..config import ConfigError
from .markdown import interval_cell, markdown_table

CONTROLS = [("noise", "success_diff"), ("noise", "speed_diff"), ("constant:0.5", "success_diff"), ("none", "success_diff")]
"""The (source, difference) cells of the summary, in column order; a report without the source leaves it empty."""


def parse_report(item: str) -> tuple[str, Path]:
    """'LABEL=FOLDER' (or a bare FOLDER, labelled by its name) -> (label, folder holding voi.json)."""
    label, folder = item.rsplit("=", 1) if "=" in item else (Path(item).name, item)
    return label, Path(folder)


def read_report(folder: str | Path) -> dict:
    path = Path(folder) / "voi.json"
    if not path.exists():
        raise ConfigError(f"{path}: no such report; `sumo-svo voi --out {folder}` writes it")
    return json.loads(path.read_text())


def voi_summary(items: list[str]) -> str:
    """Items 'LABEL=FOLDER' of voi reports -> the summary table, one row per report."""
    head = ["run", "success / speed with `true` (%)", "success: noise - true", "speed: noise - true",
            "success: constant:0.5 - true", "success: none - true", "speed gap top - bottom SVO bin",
            "lower SVO passes first (%)"]
    rows = []
    for item in items:
        label, folder = parse_report(item)
        report = read_report(folder)
        sources = report["sources"]
        ref = sources[report["reference"]]
        row = [label, f"{ref['success'][0]:.1f} / {ref['speed'][0]:.1f}"]
        row += [interval_cell(sources[s][key], signed=True) if s in sources else "" for s, key in CONTROLS]
        row.append(interval_cell(ref["speed_gap"], signed=True))
        first = [100 * v for v in ref["lower_svo_first"]]
        row.append(f"{interval_cell(first)} ({ref['contested_pairs']} pairs)")
        rows.append(row)
    return markdown_table(head, rows)
