"""Does an agent's SVO predict its motion beyond what its observation already shows?

Rolls out a decision policy (true SVOs, deterministic actions) and, for every agent and decision,
stores its observation (its own 10-step history and its neighbours', without the svo column) and its
motion over the next 1 s and 2 s (displacement in its current frame, speed). Two identical MLPs are
trained to predict that motion, one also given the agent's SVO, from two views: the agent's own
10-step history only (what an observer sees of a neighbour) and its full observation; validation episodes are held out (split
by episode). If the SVO adds nothing, the decision policy has no reason to read its neighbours' SVOs:
whatever they would tell it is already in their histories.

Prints the validation error of each (as R^2 per target) and the paired difference of squared errors
with a bootstrap 95 % interval over validation episodes.

Usage: python scripts/svo_predictive.py --checkpoint checkpoints/bottleneck-truesvo-sparse-s0/best.pt \
           --scenario bottleneck --episodes 60 [--json out.json]
"""
from __future__ import annotations

import argparse
import json

import numpy as np
import torch

from sumo_svo.config import EnvConfig
from sumo_svo.env import SVOEnv
from sumo_svo.evaluate import run_episode
from sumo_svo.features import recognition_view
from sumo_svo.learned import load_learned
from sumo_svo.stats import bootstrap_mean

HORIZONS = (4, 8)  # decisions ahead (1 s, 2 s at 0.25 s)
TARGETS = [f"{k}@{h / 4:g}s" for h in HORIZONS for k in ("dx", "dy", "speed")]


def collect(checkpoint: str, scenario: str, episodes: int, seed: int, stride: int, svo: str = "random"):
    from sumo_svo.learned import trained_layout

    env = SVOEnv(EnvConfig(scenario=scenario, n_agents=20, svo=svo, **trained_layout(checkpoint)))
    feats, svo, targets, episode_of = [], [], [], []
    try:
        policy, cfg, _ = load_learned(checkpoint, env)  # with the ego input it records (CoPO's coordination factor)
        net = policy.policy
        for k in range(episodes):
            obs_t, poses_t, active_t = [], [], []

            def keep(e, result):
                obs_t.append(recognition_view(e.obs["vehicles"]).astype(np.float16) * e.obs["vehicles_mask"][..., None])
                poses_t.append(e.dynamics.poses.copy())
                active_t.append(e.active.copy())

            run_episode(env, policy, seed + k, on_step=keep)
            poses, alive = np.stack(poses_t), np.stack(active_t)  # (T+1, N, 4), (T+1, N)
            T = len(poses) - 1
            for t in range(0, T - max(HORIZONS) + 1, stride):
                rows = np.flatnonzero(alive[t] & alive[t + max(HORIZONS)])
                if not len(rows):
                    continue
                x, y, h = poses[t, rows, 0], poses[t, rows, 1], poses[t, rows, 2]
                c, s = np.cos(h), np.sin(h)
                tgt = []
                for hz in HORIZONS:
                    dx, dy = poses[t + hz, rows, 0] - x, poses[t + hz, rows, 1] - y
                    tgt += [c * dx + s * dy, -s * dx + c * dy, poses[t + hz, rows, 3]]
                feats.append(obs_t[t][rows].reshape(len(rows), -1))
                svo.append(env.svo[rows])
                targets.append(np.stack(tgt, axis=1))
                episode_of.append(np.full(len(rows), k))
    finally:
        env.close()
    return (np.concatenate(feats).astype(np.float32), np.concatenate(svo).astype(np.float32),
            np.concatenate(targets).astype(np.float32), np.concatenate(episode_of))


def fit(x: np.ndarray, y: np.ndarray, train: np.ndarray, epochs: int, seed: int) -> np.ndarray:
    """Train an MLP on rows `train`; return its predictions for every row."""
    torch.manual_seed(seed)
    xt, yt = torch.as_tensor(x), torch.as_tensor(y)
    mu, sd = yt[train].mean(0), yt[train].std(0) + 1e-6
    net = torch.nn.Sequential(torch.nn.Linear(x.shape[1], 256), torch.nn.ReLU(), torch.nn.Linear(256, 256),
                              torch.nn.ReLU(), torch.nn.Linear(256, y.shape[1]))
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    idx = torch.as_tensor(np.flatnonzero(train))
    gen = torch.Generator().manual_seed(seed)
    for _ in range(epochs):
        for batch in idx[torch.randperm(len(idx), generator=gen)].split(256):
            loss = (((net(xt[batch]) - (yt[batch] - mu) / sd)) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
    with torch.no_grad():
        return (net(xt) * sd + mu).numpy()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--scenario", default="bottleneck")
    p.add_argument("--episodes", type=int, default=60)
    p.add_argument("--seed", type=int, default=5000, help="episode seeds seed .. seed + episodes - 1")
    p.add_argument("--stride", type=int, default=2, help="keep every k-th decision")
    p.add_argument("--epochs", type=int, default=15)
    p.add_argument("--svo", default="random", help="the episodes' SVO distribution (EnvConfig.svo: random, 0.3, choice:0,1)")
    p.add_argument("--json")
    args = p.parse_args()
    torch.set_num_threads(1)
    x, svo, y, ep = collect(args.checkpoint, args.scenario, args.episodes, args.seed, args.stride, args.svo)
    train = ep < int(0.75 * args.episodes)  # split by episode, never by step
    val = ~train
    svo_col = np.repeat(svo[:, None], 8, axis=1)  # a few copies so the input is not drowned by 1,000 others
    hist = x[:, : x.shape[1] // 17]  # slot 0 only: the agent's own 10-step history, what an observer sees of it
    pred = {"history": fit(hist, y, train, args.epochs, 0),
            "history + svo": fit(np.concatenate([hist, svo_col], 1), y, train, args.epochs, 0),
            "full observation": fit(x, y, train, args.epochs, 0),
            "full observation + svo": fit(np.concatenate([x, svo_col], 1), y, train, args.epochs, 0)}
    var = y[val].var(0)
    out = {"checkpoint": args.checkpoint, "scenario": args.scenario, "samples": int(len(y)), "validation": int(val.sum()),
           "targets": TARGETS}
    print(f"{args.checkpoint} on {args.scenario}: {len(y)} agent-decisions, {val.sum()} in held-out episodes")
    print("| predictor | " + " | ".join(f"R2 {t}" for t in TARGETS) + " |")
    print("|---|" + "---|" * len(TARGETS))
    sq = {}
    for name, pr in pred.items():
        err = (pr[val] - y[val]) ** 2
        sq[name] = err / var  # normalised squared error per target
        r2 = 1 - err.mean(0) / var
        out[name] = r2.tolist()
        print(f"| {name} | " + " | ".join(f"{v:.3f}" for v in r2) + " |")
    # Paired: per validation episode, the mean normalised squared error without minus with the SVO.
    for base in ("history", "full observation"):
        gain = (sq[base] - sq[base + " + svo"]).mean(1)
        per_ep = np.array([gain[ep[val] == e].mean() for e in np.unique(ep[val])])
        m, lo, hi = bootstrap_mean(per_ep)
        out[f"r2_gain {base}"] = (m, lo, hi)
        print(f"R2 gain from the SVO over the {base} (mean over targets, paired by validation episode): "
              f"{m:+.4f} [{lo:+.4f}, {hi:+.4f}]")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
