"""Recognition error against the number of agents and against the decision step (the paper's Figs. 4-5).

The decision policy drives with true SVOs (deterministic actions); at every decision each recognition
network estimates the SVO of every learned agent in each agent's view, and its error is recorded:
per step the mean |phi_hat - phi| over all valid (agent, neighbour) pairs, per episode the mean of the
per-step means (the paper's definition, sumo_svo.metrics.recognition_errors). Every variant sees the
same episodes, so their curves are paired. Writes one CSV row per (variant, agents, episode, step); the
summary table and the two pictures come from sumo_svo.analysis.recognition (`sumo-svo table recog-curves`,
`sumo-svo plot recog-curves` read the CSV alone). This script collects, so it runs the environment.

Usage:
  python scripts/recog_curves.py --decision checkpoints/bottleneck-truesvo-s0/best.pt --scenario bottleneck \
      --recog full=checkpoints/recog-bottleneck-full/best.pt wo-map=... wo-attention=... \
      --agents 8 10 12 14 16 18 20 --episodes 200 --csv docs/results/recog-curves-bottleneck.csv \
      --plot docs/recog-bottleneck.png
  python scripts/recog_curves.py --from-csv docs/results/recog-curves-bottleneck.csv --plot docs/recog-bottleneck.png
"""
from __future__ import annotations

import argparse

import numpy as np
import pandas as pd

from sumo_svo.analysis.recognition import CHANCE_ERROR, CURVE_COLUMNS, curves_summary, plot_curves, read_curves
from sumo_svo.metrics import recognition_errors


def collect(decision: str, scenario: str, recog: dict[str, str], agents: list[int], episodes: int, seed: int,
            csv_path: str) -> pd.DataFrame:
    import torch

    from sumo_svo.config import EnvConfig
    from sumo_svo.env import SVOEnv
    from sumo_svo.evaluate import run_episode
    from sumo_svo.learned import LearnedPolicy, load_policy
    from sumo_svo.metrics import CsvLog, run_metadata
    from sumo_svo.recognition.source import RecognitionSource
    from sumo_svo.svo_sources import neighbour_slots

    torch.set_num_threads(1)
    env = SVOEnv(EnvConfig(scenario=scenario, n_agents=20))
    log = CsvLog(csv_path, CURVE_COLUMNS, run_metadata(decision=decision, recog=recog, scenario=scenario, seed=seed))
    try:
        net, cfg = load_policy(decision, "cpu", env)
        policy = LearnedPolicy(net, cfg.method)
        sources = {v: RecognitionSource(p) for v, p in recog.items()}
        for n in agents:
            for k in range(episodes):
                rows_out = []

                def probe(e, result, n=n, k=k) -> None:
                    rows = np.flatnonzero(e.active)
                    if not len(rows):
                        return
                    obs = {key: e.obs[key][rows] for key in ("vehicle_type", "vehicles_mask")}
                    slots = neighbour_slots(obs)
                    if not slots.any():
                        return
                    who = e.neighbour_index[rows]
                    for variant, src in sources.items():
                        err = recognition_errors(src.estimate(e, rows), e.svo, who, slots)[slots]
                        rows_out.append({"scenario": scenario, "variant": variant, "n_agents": n, "episode": k,
                                         "seed": seed + k, "step": int(e.t), "error": float(err.mean()),
                                         "pairs": int(slots.sum())})

                run_episode(env, policy, seed + k, on_step=probe, n_agents=n)
                for r in rows_out:
                    log.write(r)
    finally:
        log.close()
        env.close()
    return pd.read_csv(csv_path, comment="#")


def episode_figure(decision: str, scenario: str, recog_path: str, seed: int, out: str) -> None:
    """The paper's Fig. 5: one episode top-down, one agent's trajectory highlighted, and beside it that
    agent's recognition error over time (mean |phi_hat - phi| over the learned agents in its view)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import torch

    from sumo_svo.config import EnvConfig
    from sumo_svo.env import SVOEnv
    from sumo_svo.evaluate import run_episode
    from sumo_svo.learned import LearnedPolicy, load_policy
    from sumo_svo.recognition.source import RecognitionSource
    from sumo_svo.render import draw_map
    from sumo_svo.svo_sources import neighbour_slots

    torch.set_num_threads(1)
    env = SVOEnv(EnvConfig(scenario=scenario, n_agents=20))
    poses, errors = [], []
    try:
        net, cfg = load_policy(decision, "cpu", env)
        policy = LearnedPolicy(net, cfg.method)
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


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--decision")
    p.add_argument("--scenario", default="bottleneck")
    p.add_argument("--recog", nargs="+", default=[], help="VARIANT=PATH of each recognition checkpoint")
    p.add_argument("--agents", nargs="+", type=int, default=[8, 10, 12, 14, 16, 18, 20])
    p.add_argument("--episodes", type=int, default=200, help="episodes per agent count")
    p.add_argument("--seed", type=int, default=20_000)
    p.add_argument("--csv")
    p.add_argument("--from-csv")
    p.add_argument("--plot")
    p.add_argument("--episode-figure", help="draw one episode (seed --seed) with one agent's error over time to this file; "
                                             "uses the first --recog checkpoint")
    args = p.parse_args()
    if args.episode_figure:
        episode_figure(args.decision, args.scenario, args.recog[0].split("=", 1)[-1], args.seed, args.episode_figure)
        return
    if args.from_csv:
        df = read_curves(args.from_csv)
    else:
        if not (args.decision and args.recog and args.csv):
            p.error("--decision, --recog and --csv are needed unless --from-csv")
        recog = dict(item.split("=", 1) for item in args.recog)
        df = collect(args.decision, args.scenario, recog, args.agents, args.episodes, args.seed, args.csv)
    print(curves_summary(df))
    if args.plot:
        plot_curves(df, args.plot)


if __name__ == "__main__":
    main()
