"""One line per checkpoint from `sumo-svo voi` reports (voi.json): the value-of-information summary of
docs/RESULTS.md, computed from the reports, never typed in.

Usage: python scripts/voi_summary.py LABEL=docs/results/voi/RUN [LABEL=...]
"""
from __future__ import annotations

import json
import sys
from pathlib import Path


def cell(v) -> str:
    return f"{v[0]:+.1f} [{v[1]:+.1f}, {v[2]:+.1f}]"


def main(argv: list[str]) -> None:
    head = ["run", "success / speed with `true` (%)", "success: noise - true", "speed: noise - true",
            "success: constant:0.5 - true", "success: none - true", "speed gap top - bottom SVO bin",
            "lower SVO passes first (%)"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for item in argv:
        label, folder = item.rsplit("=", 1) if "=" in item else (Path(item).name, item)
        rep = json.loads((Path(folder) / "voi.json").read_text())
        src = rep["sources"]
        t = src[rep["reference"]]
        row = [label, f"{t['success'][0]:.1f} / {t['speed'][0]:.1f}"]
        row.append(cell(src["noise"]["success_diff"]) if "noise" in src else "")
        row.append(cell(src["noise"]["speed_diff"]) if "noise" in src else "")
        row.append(cell(src["constant:0.5"]["success_diff"]) if "constant:0.5" in src else "")
        row.append(cell(src["none"]["success_diff"]) if "none" in src else "")
        row.append(cell(t["speed_gap"]))
        y = t["lower_svo_first"]
        row.append(f"{100 * y[0]:.1f} [{100 * y[1]:.1f}, {100 * y[2]:.1f}] ({t['contested_pairs']} pairs)")
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
