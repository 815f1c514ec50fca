"""Where one SAC update's time goes: torch profiler table of `small` updates at batch 256 on one thread.

Usage: python scripts/profile_update.py [--preset small] [--threads 1] [--rows 25]
Prints the mean time of an update and the operators by self CPU time (docs/RESULTS.md, "Training speed").
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from torch.profiler import ProfilerActivity, profile

from sumo_svo.config import EnvConfig, ModelConfig, TrainConfig
from sumo_svo.env import SVOEnv
from sumo_svo.rl.buffer import ReplayBuffer, fill_with_random_episodes
from sumo_svo.rl.sac import SAC


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", default="small")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--rows", type=int, default=25)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    env = SVOEnv(EnvConfig(scenario="bottleneck", n_agents=20))
    buf = ReplayBuffer(20_000, env.cfg.observation, "truesvo")
    fill_with_random_episodes(env, buf, episodes=2, steer_scale=0.1)
    torch.manual_seed(0)
    sac = SAC(TrainConfig(env=env.cfg, model=ModelConfig.preset(args.preset)), env.features.static_table(), torch.device("cpu"))
    env.close()
    batch = buf.sample(256, np.random.default_rng(0), torch.device("cpu"))
    for _ in range(3):
        sac.update(batch)
    t = time.perf_counter()
    for _ in range(10):
        sac.update(batch)
    print(f"{args.preset}: {(time.perf_counter() - t) * 100:.1f} ms per update at batch 256 on {args.threads} thread(s)")
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(5):
            sac.update(batch)
    print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=args.rows))


if __name__ == "__main__":
    main()
