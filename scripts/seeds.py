"""Methods over training seeds: now `sumo-svo sweep` (sumo_svo/experiments/); this wrapper keeps the old
command line working.

Usage: python scripts/seeds.py --scenario bottleneck --seeds 0 1 2 [--methods truesvo macad] [--reference macad]
           [--steps 100000] [--svo random|choice:0,1] [--episodes 200] [--eval-seed 0] [--jobs 2] [--set k=v ...]
is `sumo-svo sweep --scenarios bottleneck --seeds 0 1 2 ...` (every other option is passed on as it is).
"""
from __future__ import annotations

import sys

from sumo_svo.cli import main as cli_main


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    renamed = ["--scenarios" if a == "--scenario" else a.replace("--scenario=", "--scenarios=", 1) for a in argv]
    return cli_main(["sweep", *renamed])


if __name__ == "__main__":
    sys.exit(main())
