"""Input salience: how strongly does a decision policy's action depend on its SVO inputs?

Rolls out the policy (true SVOs, deterministic actions) and, at every decision, takes the gradient of
the deterministic action (tanh of the mean, both components) with respect to the SVO value of each
vehicle slot. Reports the mean absolute gradient for the ego's own slot and for the learned-agent
neighbour slots (per neighbour and summed over the neighbours in view), and the same for a control
input with no meaning for the task: the `known` flag's gradient is reported beside it.

Usage: python scripts/svo_attribution.py --checkpoint checkpoints/bottleneck-truesvo-sparse-s0/best.pt \
           --scenario bottleneck --episodes 10 [--json out.json]
"""
from __future__ import annotations

import argparse
import json

import numpy as np
import torch

from sumo_svo.config import EnvConfig
from sumo_svo.env import SVOEnv
from sumo_svo.evaluate import run_episode
from sumo_svo.features import AGENT
from sumo_svo.learned import load_learned


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--scenario", default="bottleneck")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=7000)
    p.add_argument("--svo", default="random", help="the episodes' SVO distribution (EnvConfig.svo: random, 0.3, choice:0,1)")
    p.add_argument("--json")
    args = p.parse_args()
    torch.set_num_threads(1)
    from sumo_svo.learned import trained_layout

    env = SVOEnv(EnvConfig(scenario=args.scenario, n_agents=20, svo=args.svo, **trained_layout(args.checkpoint)))
    ego_g, nbr_g, nbr_sum, known_g = [], [], [], []
    try:
        policy, cfg, _ = load_learned(args.checkpoint, env)  # with the ego input it records (CoPO's coordination factor)
        net = policy.policy

        def probe(e, result) -> None:
            rows, obs = policy.inputs(e)
            if not len(rows):
                return
            svo_in = obs["svo_in"].clone().requires_grad_(True)
            obs = dict(obs, svo_in=svo_in)
            # The actor reads the shared encoder's features detached (training); attribute through it here.
            feat = net.encoder(obs)
            action, _ = net.actor(feat, deterministic=True)
            grad, = torch.autograd.grad(action.abs().sum(), svo_in)  # d|a_speed| + d|a_steer| per input
            g = grad.abs().numpy()
            nbr = (obs["vehicle_type"].numpy() == AGENT) & obs["vehicles_mask"].numpy().any(-1)
            ego_g.extend(g[:, 0, 0])
            nbr_g.extend(g[..., 0][nbr])
            nbr_sum.extend((g[..., 0] * nbr).sum(1))
            known_g.extend(g[..., 1][nbr])

        for k in range(args.episodes):
            run_episode(env, policy, args.seed + k, on_step=probe)
    finally:
        env.close()
    out = {"checkpoint": args.checkpoint, "scenario": args.scenario, "decisions": len(ego_g),
           "ego_svo": float(np.mean(ego_g)), "neighbour_svo_each": float(np.mean(nbr_g)),
           "neighbour_svo_sum": float(np.mean(nbr_sum)), "neighbour_known_each": float(np.mean(known_g))}
    print(f"{args.checkpoint} on {args.scenario}: {len(ego_g)} agent-decisions; mean |d action / d input|:")
    print(f"  own SVO {out['ego_svo']:.4f} | one neighbour's SVO {out['neighbour_svo_each']:.4f} | all neighbours' SVOs "
          f"{out['neighbour_svo_sum']:.4f} | one neighbour's known flag {out['neighbour_known_each']:.4f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
