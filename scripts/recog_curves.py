"""Recognition error against the number of agents and against the decision step (the paper's Figs. 4-5).

The decision policy drives with true SVOs (deterministic actions); at every decision each recognition
network estimates the SVO of every learned agent in each agent's view, and its error is recorded:
per step the mean |phi_hat - phi| over all valid (agent, neighbour) pairs, per episode the mean of the
per-step means (the paper's definition). Every variant sees the same episodes, so their curves are
paired. Writes one CSV row per (variant, agents, episode, step) and draws two pictures from it.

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

COLUMNS = ["scenario", "variant", "n_agents", "episode", "seed", "step", "error", "pairs"]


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
    log = CsvLog(csv_path, COLUMNS, run_metadata(decision=decision, recog=recog, scenario=scenario, seed=seed))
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
                    truth = e.svo[np.where(slots, who, 0)]
                    for variant, src in sources.items():
                        err = np.abs(src.estimate(e, rows) - truth)[slots]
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


def summary(df: pd.DataFrame) -> str:
    """Per variant and agent count: the mean over episodes of the per-episode error, with its spread."""
    per_ep = df.groupby(["variant", "n_agents", "episode"])["error"].mean().reset_index()
    lines = ["| variant | agents | episodes | recognition error (mean over episodes) |", "|---|---|---|---|"]
    for (v, n), g in per_ep.groupby(["variant", "n_agents"]):
        lines.append(f"| {v} | {n} | {len(g)} | {g['error'].mean():.4f} ± {g['error'].std(ddof=0):.4f} |")
    return "\n".join(lines)


def plot(df: pd.DataFrame, out: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    per_ep = df.groupby(["variant", "n_agents", "episode"])["error"].mean().reset_index()
    for v, g in per_ep.groupby("variant"):
        m = g.groupby("n_agents")["error"].agg(["mean", "sem"])
        a.errorbar(m.index, m["mean"], yerr=1.96 * m["sem"], marker="o", capsize=3, label=v)
    a.axhline(0.25, color="grey", ls="--", lw=1, label="chance (always 0.5)")
    a.set_xlabel("agents in the episode")
    a.set_ylabel("recognition error  mean |phi_hat - phi|")
    a.legend()
    most = df[df["n_agents"] == df["n_agents"].max()]
    for v, g in most.groupby("variant"):
        m = g.groupby("step")["error"].mean()
        b.plot(m.index, m.values, label=v)
    b.axhline(0.25, color="grey", ls="--", lw=1)
    b.set_xlabel(f"decision step ({int(df['n_agents'].max())} agents)")
    b.set_ylabel("recognition error")
    b.legend()
    fig.suptitle(f"{df['scenario'].iloc[0]}: recognition error (95 % intervals over episodes)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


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
                who = e.neighbour_index[rows]
                truth = e.svo[np.where(slots, who, 0)]
                diff = np.abs(src.estimate(e, rows) - truth)
                with np.errstate(invalid="ignore"):
                    err[rows] = np.where(slots.any(1), (diff * slots).sum(1) / np.maximum(slots.sum(1), 1), np.nan)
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
        b.axhline(0.25, color="grey", ls="--", lw=1, label="chance (always 0.5)")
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
        df = pd.read_csv(args.from_csv, comment="#")
    else:
        if not (args.decision and args.recog and args.csv):
            p.error("--decision, --recog and --csv are needed unless --from-csv")
        recog = dict(item.split("=", 1) for item in args.recog)
        df = collect(args.decision, args.scenario, recog, args.agents, args.episodes, args.seed, args.csv)
    print(summary(df))
    if args.plot:
        plot(df, args.plot)


if __name__ == "__main__":
    main()
