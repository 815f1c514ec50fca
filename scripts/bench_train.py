"""Training speed on this machine, measured in one run for every model preset:

- SAC updates per second at batch 256 (random transitions of real bottleneck episodes);
- policy inference time for 20 agents (one forward, stochastic actions);
- environment agent-steps per second during collection with the policy in the loop;
- the real training loop (`Trainer`, default config): decisions per second once updates run, read
  from its own train.csv (episodes that started after the first update), and the time the default
  100,000-decision budget takes at that rate.

Usage: python scripts/bench_train.py [--presets small paper-fast paper] [--json out.json]
Targets (issue 3): >= 20 updates/s at batch 256 on 2 cores, inference < 5 ms for 20 agents.
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from sumo_svo.config import EnvConfig, ModelConfig, TrainConfig
from sumo_svo.env import SVOEnv
from sumo_svo.tensors import policy_inputs as to_torch
from sumo_svo.rl.buffer import ReplayBuffer, fill_with_random_episodes
from sumo_svo.rl.sac import SAC


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--presets", nargs="+", default=["small", "paper-fast", "paper"])
    parser.add_argument("--updates", type=int, default=20)
    parser.add_argument("--loop-decisions", type=int, default=600,
                        help="decisions of the training-loop measurement after the first update (0 = skip it)")
    parser.add_argument("--json")
    args = parser.parse_args()
    torch.set_num_threads(2)
    device = torch.device("cpu")
    env = SVOEnv(EnvConfig(scenario="bottleneck", n_agents=20))
    buf = ReplayBuffer(20_000, env.cfg.observation, "truesvo")
    fill_with_random_episodes(env, buf, episodes=3, steer_scale=0.1)
    results = []
    print(f"replay memory: {buf.bytes_per_row} bytes per agent-transition "
          f"({buf.bytes_per_row * 1e6 / 2**30:.2f} GiB per 10^6)")
    print(f"{'preset':11s} {'params':>8s} | {'updates/s @256':>14s} | {'infer 20 agents ms':>18s} | {'collect agent-steps/s':>21s}")
    for name in args.presets:
        cfg = TrainConfig(env=env.cfg, model=ModelConfig.preset(name))
        torch.manual_seed(0)
        sac = SAC(cfg, env.features.static_table(), device)
        rng = np.random.default_rng(0)
        sac.update(buf.sample(256, rng, device))  # warm-up
        t = time.perf_counter()
        for _ in range(args.updates):
            sac.update(buf.sample(256, rng, device))
        ups = args.updates / (time.perf_counter() - t)

        obs, _ = env.reset(seed=100)
        batch = to_torch(obs, "truesvo", device)
        sac.act(batch)
        t = time.perf_counter()
        for _ in range(30):
            sac.act(batch)
        infer_ms = 1e3 * (time.perf_counter() - t) / 30

        # Collection: environment + policy for whole episodes, no updates.
        agent_steps, t = 0, time.perf_counter()
        for ep in range(3):
            obs, _ = env.reset(seed=200 + ep)
            while not env.done:
                live = np.flatnonzero(env.active)
                act = np.zeros((env.n, 2))
                act[live] = sac.act(to_torch(obs, "truesvo", device, rows=live))
                res = env.step(act)
                obs = res.obs
                agent_steps += int(res.active.sum())
        collect_rate = agent_steps / (time.perf_counter() - t)
        params = sum(p.numel() for p in sac.policy.parameters())
        results.append({"preset": name, "params": params, "updates_per_s": ups, "inference_ms_20": infer_ms,
                        "collect_agent_steps_per_s": collect_rate})
        print(f"{name:11s} {params:8d} | {ups:14.1f} | {infer_ms:18.2f} | {collect_rate:21.0f}")
    env.close()
    print("targets: >= 20 updates/s at batch 256, < 5 ms inference for 20 agents")
    loop = training_loop_rate(args.loop_decisions) if args.loop_decisions else None
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"bytes_per_transition": buf.bytes_per_row, "results": results, "training_loop": loop}, fh, indent=2)


def training_loop_rate(decisions: int) -> dict | None:
    """Run the default `make train-bottleneck` configuration past its first update and time it.

    The first update waits for sac.learning_starts transitions; random agents crash within seconds,
    so that takes ~900 decisions. This measurement starts updates after 1,000 transitions instead (the
    cost of a decision once updates run does not depend on when they started) and counts only the
    episodes that began after an update had happened. Episode wall times leave out resets, periodic
    evaluations and checkpoints, so the budget estimate is a lower bound (a few % in real runs)."""
    import tempfile

    import pandas as pd

    from sumo_svo.rl.trainer import Trainer

    cfg = TrainConfig()
    cfg.threads = 2
    cfg.eval_every, cfg.eval_episodes, cfg.checkpoint_every, cfg.save_buffer = 0, 1, 10**9, False
    cfg.sac.learning_starts = 1000
    cfg.total_steps = 400 + decisions + 2 * cfg.env.horizon
    with tempfile.TemporaryDirectory() as out:
        Trainer(cfg, out, progress=False).run()
        rows = pd.read_csv(f"{out}/train.csv", comment="#")
    learning = rows[rows["updates"].shift(1, fill_value=0) > 0]  # the previous episode already updated
    measured = int(learning["steps"].sum())
    if measured < decisions // 2:
        print(f"training loop: only {measured} decisions ran with updates (wanted {decisions}); not reported")
        return None
    rate = float(measured / learning["wall_s"].sum())
    hours = TrainConfig().total_steps / rate / 3600
    print(f"training loop (default config, bottleneck, updates on): {rate:.1f} decisions/s over {measured} decisions "
          f"-> the {TrainConfig().total_steps:,}-decision budget takes >= {hours:.2f} h (target < 2 h)")
    return {"decisions_per_s": rate, "decisions": measured, "budget_hours_lower_bound": hours}


if __name__ == "__main__":
    main()
