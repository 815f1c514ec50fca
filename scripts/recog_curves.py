"""Recognition error against the number of agents and against the decision step (the paper's Figs. 4-5).

The collection is the package's now: `sumo-svo recog-curves` (sumo_svo/recognition/curves.py), which
drives the decision policy in its own training environment (scenario, spawn layout and density, horizon)
and writes the CSV atomically. This script forwards its collecting command lines there unchanged, so the
commands of docs/RESULTS.md still work; it still reprints a CSV (`--from-csv`, = `sumo-svo table
recog-curves` and `sumo-svo plot recog-curves`) and draws the one-episode figure (`--episode-figure`).

Usage:
  python scripts/recog_curves.py --decision checkpoints/bottleneck-truesvo-sparse-s0/best.pt --scenario bottleneck \
      --recog full=checkpoints/recog-bottleneck-full/best.pt wo-map=... wo-attention=... \
      --agents 8 10 12 14 16 18 20 --episodes 200 --csv docs/results/recog-curves-bottleneck.csv \
      --plot docs/recog-bottleneck.png
    (= sumo-svo recog-curves with the same options)
  python scripts/recog_curves.py --from-csv docs/results/recog-curves-bottleneck.csv --plot docs/recog-bottleneck.png
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from sumo_svo.analysis.recognition import CHANCE_ERROR, curves_summary, plot_curves, read_curves
from sumo_svo.metrics import recognition_errors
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
    agent's recognition error over time (mean |phi_hat - phi| over the learned agents in its view)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import torch

    from sumo_svo.env import SVOEnv
    from sumo_svo.evaluate import run_episode
    from sumo_svo.learned import load_learned
    from sumo_svo.recognition.curves import curves_env_config
    from sumo_svo.recognition.source import RecognitionSource
    from sumo_svo.render import draw_map
    from sumo_svo.svo_sources import neighbour_slots

    torch.set_num_threads(1)
    env = SVOEnv(curves_env_config(decision, scenario, n_agents=20))  # the policy's training environment
    scenario = env.scenario.name
    poses, errors = [], []
    try:
        policy, _, _ = load_learned(decision, env)
        src = RecognitionSource(recog_path)

        def probe(e, result) -> None:
            poses.append((e.dynamics.poses.copy(), e.active.copy()))
            rows = np.flatnonzero(e.active)
            err = np.full(e.n, np.nan)
            if len(rows):
                obs = {key: e.obs[key][rows] for key in ("vehicle_type", "vehicles_mask")}
                slots = neighbour_slots(obs)
                diff = recognition_errors(src.estimate(e, rows), e.svo, e.neighbour_index[rows], slots)
                with np.errstate(invalid="ignore"):  # observers without a learned neighbour stay NaN
                    err[rows] = np.where(slots.any(1), np.nansum(diff, 1) / np.maximum(slots.sum(1), 1), np.nan)
            errors.append(err)

        run_episode(env, policy, seed, on_step=probe)
        svo = env.svo.copy()
        err = np.array(errors)
        agent = int(np.argmax(np.isfinite(err).sum(0)))  # the agent with the longest record
        fig, (a, b) = plt.subplots(1, 2, figsize=(13, 4), gridspec_kw={"width_ratios": [2.2, 1]})
        draw_map(a, env.scenario)
        from matplotlib import colormaps

        cmap = colormaps["coolwarm"]
        xy = np.array([p[:, :2] for p, _ in poses])
        alive = np.array([act for _, act in poses])
        for i in range(env.n):
            track = xy[alive[:, i], i]
            a.plot(track[:, 0], track[:, 1], color=cmap(float(svo[i])), lw=2.5 if i == agent else 0.8,
                   alpha=1.0 if i == agent else 0.5, zorder=3 if i == agent else 2)
        a.set_aspect("equal")
        a.set_title(f"{scenario}, seed {seed}: agent_{agent} (phi = {svo[agent]:.2f}) in bold, colour = SVO")
        t = np.arange(len(err)) * env.cfg.decision_dt
        b.plot(t, err[:, agent], color="black")
        b.axhline(CHANCE_ERROR, color="grey", ls="--", lw=1, label="chance (always 0.5)")
        b.set_xlabel("time [s]")
        b.set_ylabel(f"agent_{agent}: mean |phi_hat - phi|")
        b.legend()
        fig.tight_layout()
        fig.savefig(out, dpi=110)
    finally:
        env.close()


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
