"""Markdown tables from per-episode CSVs (a thin wrapper over sumo_svo.analysis; the same tables as
`sumo-svo table episodes | seeds | by-step | peak-vs-end | by-svo`, kept because docs/RESULTS.md cites
these command lines).

Usage: python scripts/results_table.py docs/results/rollout-*.csv [--metrics success crash arrived speed]
       python scripts/results_table.py --group truesvo=a-s0.csv,a-s1.csv,a-s2.csv --group macad=b-s0.csv,b-s1.csv,b-s2.csv
           [--reference macad]   (over training seeds: each seed's row, then the mean with a 95 % interval from a
           two-level bootstrap over seeds and their episodes; with --reference, each group's difference from it,
           paired by evaluation episode, by seed only where both groups are the same checkpoints, with the t
           interval on the seed means beside it)
       python scripts/results_table.py --by-step runs/<run>/eval.csv ...   (the in-training evaluations, per step)
       python scripts/results_table.py --by-step --peak-vs-end runs/<run>/eval.csv ...   (late degradation: the
           evaluation best.pt holds against the last one, one row per run)
       python scripts/results_table.py --by-svo AGENTS.csv ...   (per-agent CSVs from --agents-csv: success
       and speed per SVO bin; the offroad share counts agents that left the road)
"""
from __future__ import annotations

import argparse

from sumo_svo.analysis.seeds import seeds_table
from sumo_svo.analysis.tables import DEFAULT_METRICS, episode_table, peak_table, step_table, svo_table
from sumo_svo.config import ConfigError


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
    parser.add_argument("--metrics", nargs="+", default=DEFAULT_METRICS)
    parser.add_argument("--group", action="append", help="LABEL=csv,csv,...: one evaluation CSV per training seed")
    parser.add_argument("--reference", help="with --group: the group the others are compared with (paired)")
    args, _ = parser.parse_known_args()
    try:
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
            print(episode_table(args.csv, args.metrics, args.labels))
    except ConfigError as exc:
        raise SystemExit(f"error: {exc}") from None


if __name__ == "__main__":
    main()
