"""Draw every spawn layout of a scenario: the network and one box per spawn slot, a panel per layout.

Usage: python scripts/draw_layouts.py --scenario bottleneck --out docs/layouts-bottleneck.png
"""
from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from sumo_svo import geometry  # noqa: E402
from sumo_svo.config import VehicleConfig  # noqa: E402
from sumo_svo.render import draw_map  # noqa: E402
from sumo_svo.scenario import load_scenario  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="bottleneck")
    p.add_argument("--out", required=True)
    args = p.parse_args()
    sc = load_scenario(args.scenario)
    vehicle = VehicleConfig()
    names = sorted(sc.layouts, key=lambda n: (n != sc.default_layout, n))
    wide = (sc.bounds[2] - sc.bounds[0]) > 2 * (sc.bounds[3] - sc.bounds[1])
    fig, axes = plt.subplots(len(names), 1, figsize=(11, 1.9 * len(names))) if wide else \
        plt.subplots(1, len(names), figsize=(4.2 * len(names), 4.4))
    for ax, name in zip(np.atleast_1d(axes), names):
        slots = sc.spawn_slots(name)
        draw_map(ax, sc)
        for box in geometry.box_corners(slots.xy, slots.heading, vehicle.length, vehicle.width):
            ax.add_patch(Polygon(box, closed=True, facecolor="tab:blue", edgecolor="black", lw=0.4, zorder=3))
        tag = " (default)" if name == sc.default_layout else ""
        ax.set_title(f"{sc.name}: layout '{name}'{tag}, {slots.capacity} slots", fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlim(sc.bounds[0] - 2, sc.bounds[2] + 2)
        ax.set_ylim(sc.bounds[1] - 2, sc.bounds[3] + 2)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
