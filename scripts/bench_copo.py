"""CoPO's update cost against SAC's, measured in one run (issue 20: its extra critics and the LCF meta-step
should cost under 1.6x).

Both learners get the default model and one replay memory filled with random-action episodes of the
bottleneck; blocks of updates alternate (SAC, CoPO, SAC, ...) so that load on the machine hits both alike.
Prints updates per second of each and the ratio.

Usage: python scripts/bench_copo.py [--updates 200] [--blocks 4] [--batch 256] [--threads 1] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--updates", type=int, default=200, help="updates per block")
    ap.add_argument("--blocks", type=int, default=4, help="blocks per learner, alternating")
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()

    from sumo_svo.config import TrainConfig
    from sumo_svo.env import SVOEnv
    from sumo_svo.methods import get_method
    from sumo_svo.rl.buffer import ReplayBuffer, fill_with_random_episodes
    from sumo_svo.rl.learner import build_learner

    torch.set_num_threads(args.threads)
    learners, buffers = {}, {}
    env = SVOEnv(TrainConfig().env)
    try:
        for method in ("macad", "copo"):
            from sumo_svo.config import apply_overrides
            from sumo_svo.methods import training_env_settings

            cfg = apply_overrides(TrainConfig(method=method), training_env_settings(get_method(method), "bottleneck")).validate()
            cfg.sac.batch_size = args.batch
            learner = build_learner(get_method(method), cfg, env.features.static_table(), torch.device("cpu"))
            buf = ReplayBuffer(20_000, cfg.env.observation, method, learner.transition_fields)
            if learner.transition_fields:  # CoPO's per-transition LCF draws
                rng = np.random.default_rng(0)
                for ep in range(6):
                    rows = buf.start_episode(env.reset(seed=ep)[0])
                    extras = learner.episode_extras(env, rng)
                    while not env.done:
                        actions = rng.uniform(-1, 1, (env.n, 2)) * [1.0, 0.2]
                        buf.add_step(rows, actions, env.step(actions), extras=extras)
            else:
                fill_with_random_episodes(env, buf, 6, seed=0)
            learners[method], buffers[method] = learner, buf
    finally:
        env.close()

    rng = np.random.default_rng(1)
    times = {m: 0.0 for m in learners}
    for m, learner in learners.items():  # warm-up
        for _ in range(5):
            learner.update(buffers[m].sample(args.batch, rng, torch.device("cpu")))
    for _ in range(args.blocks):
        for m, learner in learners.items():
            batches = [buffers[m].sample(args.batch, rng, torch.device("cpu")) for _ in range(args.updates)]
            t = time.perf_counter()
            for b in batches:
                learner.update(b)
            times[m] += time.perf_counter() - t
    n = args.updates * args.blocks
    rates = {m: n / t for m, t in times.items()}
    out = {"batch": args.batch, "threads": args.threads, "updates": n, "updates_per_s": rates,
           "copo_cost_vs_sac": rates["macad"] / rates["copo"]}
    for m, r in rates.items():
        print(f"{m:6s} {r:7.1f} updates/s (batch {args.batch}, {args.threads} thread(s); sampling excluded)")
    print(f"CoPO costs {out['copo_cost_vs_sac']:.2f}x SAC per update (target < 1.6x)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
