"""Train Stable-Baselines3 PPO on sumo-svo's PettingZoo view through SuperSuit (shared parameters: every
agent is one slot of a vector environment).

    .venv/bin/pip install -e '.[sb3]'
    .venv/bin/python examples/sb3_ppo.py --timesteps 20000 --out runs/sb3-ppo-bottleneck

`pad_finished=True` keeps all possible agents in every step (zero observations once finished), which
SuperSuit's vector conversion needs; it is sumo-svo's built-in form of SuperSuit's `black_death_v3`.
The SVO-mixed reward each agent gets is the environment's (README, Reward).
"""
from __future__ import annotations

import argparse
import time

import supersuit as ss
from stable_baselines3 import PPO
from stable_baselines3.common.utils import set_random_seed

import sumo_svo


def make_vec_env(scenario: str, n_agents: int, max_cycles: int, seed: int, copies: int = 1):
    env = sumo_svo.parallel_env(scenario=scenario, n_agents=n_agents, max_cycles=max_cycles, pad_finished=True)
    # SuperSuit's vector wrappers reset without a seed: seed the environment's stream once here, and
    # every later (unseeded) reset continues it (gymnasium semantics), so a run replays from its seed.
    env.reset(seed=seed)
    env = ss.pettingzoo_env_to_vec_env_v1(env)
    # num_cpus=0: the copies live in this process (each after the first runs SUMO over traci);
    # num_cpus=k > 0 pickles the environment into k worker processes, each with its own libsumo.
    return ss.concat_vec_envs_v1(env, copies, num_cpus=0, base_class="stable_baselines3")


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="bottleneck")
    p.add_argument("--agents", type=int, default=20)
    p.add_argument("--max-cycles", type=int, default=100)
    p.add_argument("--timesteps", type=int, default=20_000, help="agent-transitions")
    p.add_argument("--n-steps", type=int, default=128, help="PPO rollout length per agent slot")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", help="save the trained model here (.zip)")
    args = p.parse_args(argv)
    set_random_seed(args.seed)  # PPO(seed=...) would call VecEnv.seed(), which SuperSuit's ConcatVecEnv lacks
    env = make_vec_env(args.scenario, args.agents, args.max_cycles, args.seed)
    model = PPO("MultiInputPolicy", env, n_steps=args.n_steps, batch_size=256, n_epochs=2, verbose=0, device="cpu")
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.timesteps)
    wall = time.perf_counter() - t0
    if args.out:
        model.save(args.out)
    env.close()
    summary = {"timesteps": int(model.num_timesteps), "wall_s": round(wall, 1),
               "agent_transitions_per_s": round(model.num_timesteps / wall, 1)}
    print(summary)
    return summary


if __name__ == "__main__":
    main()
