"""Recognition error against the number of agents and against the decision step (the paper's Figs. 4-5).

The collection is the package's now: `sumo-svo recog-curves` (sumo_svo/recognition/curves.py), which
drives the decision policy in its own training environment (scenario, spawn layout and density, horizon)
and writes the CSV atomically. This script forwards its collecting command lines there unchanged, so the
commands of docs/RESULTS.md still work; it still reprints a CSV (`--from-csv`, = `sumo-svo table
recog-curves` and `sumo-svo plot recog-curves`) and draws the one-episode figure (`--episode-figure`).

Usage:
  python scripts/recog_curves.py --decision checkpoints/bottleneck-truesvo-sparse-s0/best.pt --scenario bottleneck \
      --recog full=checkpoints/recog-bottleneck-sparse-full/best.pt wo-map=... wo-attention=... \
      --agents 8 10 12 14 16 18 20 --episodes 200 --csv docs/results/recog-curves-bottleneck.csv \
      --plot docs/recog-bottleneck.png
    (= sumo-svo recog-curves with the same options)
  python scripts/recog_curves.py --from-csv docs/results/recog-curves-bottleneck.csv --plot docs/recog-bottleneck.png
"""
from __future__ import annotations

import argparse
import sys

from sumo_svo.analysis.recognition import curves_summary, plot_curves, read_curves
from sumo_svo.recognition.curves import DEFAULT_AGENTS, DEFAULT_EPISODES, DEFAULT_SEED


def collect_command(args: argparse.Namespace) -> list[str]:
    """The `sumo-svo recog-curves` argv of this script's collecting command line."""
    argv = ["recog-curves", "--decision", args.decision, "--recog", *args.recog, "--agents", *map(str, args.agents),
            "--episodes", str(args.episodes), "--seed", str(args.seed), "--csv", args.csv]
    if args.scenario:
        argv += ["--scenario", args.scenario]
    if args.plot:
        argv += ["--plot", args.plot]
    return argv


def episode_figure(decision: str, scenario: str, recog_path: str, seed: int, out: str) -> None:
    """The paper's Fig. 5: one episode top-down, one agent's trajectory highlighted, and beside it that
    agent's recognition error over time (mean |phi_hat - phi| over the learned agents in its view). The
    package's now: `sumo-svo recog-curves --episode-csv` traces the episode to a CSV (beside `out`, as
    OUT.csv) and `sumo-svo plot recog-episode` draws it."""
    from pathlib import Path

    from sumo_svo.recognition.curves import collect_episode_trace, curves_env_config, draw_episode_csv

    trace = Path(out).with_suffix(".csv")
    cfg = curves_env_config(decision, scenario, n_agents=20)  # the policy's training environment
    collect_episode_trace(cfg, decision, "full", recog_path, seed, trace)
    draw_episode_csv(trace, out)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--decision")
    p.add_argument("--scenario", help="default: the decision checkpoint's training scenario")
    p.add_argument("--recog", nargs="+", default=[], help="VARIANT=PATH of each recognition checkpoint")
    p.add_argument("--agents", nargs="+", type=int, default=DEFAULT_AGENTS)
    p.add_argument("--episodes", type=int, default=DEFAULT_EPISODES, help="episodes per agent count")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED)
    p.add_argument("--csv")
    p.add_argument("--from-csv")
    p.add_argument("--plot")
    p.add_argument("--episode-figure", help="draw one episode (seed --seed) with one agent's error over time to this file; "
                                             "uses the first --recog checkpoint")
    args = p.parse_args()
    if args.episode_figure:
        episode_figure(args.decision, args.scenario, args.recog[0].split("=", 1)[-1], args.seed, args.episode_figure)
        return 0
    if args.from_csv:
        df = read_curves(args.from_csv)
        print(curves_summary(df))
        if args.plot:
            plot_curves(df, args.plot)
        return 0
    if not (args.decision and args.recog and args.csv):
        p.error("--decision, --recog and --csv are needed unless --from-csv")
    from sumo_svo.cli import main as cli_main

    argv = collect_command(args)
    print(f"[recog_curves.py] the collection is `sumo-svo {' '.join(argv)}` now; running it", file=sys.stderr)
    return cli_main(argv)


if __name__ == "__main__":
    raise SystemExit(main())
