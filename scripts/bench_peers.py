"""Cost per agent-decision of sumo-svo against a peer simulator (highway-env), measured in one run.

Both at 20 learned agents deciding at 4 Hz, no background traffic, policy time excluded:
- sumo-svo: `SVOEnv.step` on the merge (bicycle model + PID at 40 Hz, SUMO step, outcomes, rewards and
  the VectorNet observation of every agent), driven by the idm policy; the first 40 decisions of each
  episode;
- highway-env (`highway-v0`, 4 lanes): 20 controlled vehicles with continuous actions
  (`MultiAgentAction`) and `Kinematics` observations (`MultiAgentObservation`), at its default 15 Hz
  simulation and at 40 Hz like ours; constant actions, 40 decisions per episode.
The observations differ (a 17 x 10-step vehicle history and 46 polylines of 10 points here, a 5 x 5
kinematics table there), so the ratio is a cost per agent-decision of what each simulator gives a learner.

MetaDrive is not measured: it needs the panda3d engine, which this script does not install.
Usage: pip install -e '.[peers]'; python scripts/bench_peers.py [--episodes 3] [--repeats 3] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from bench_env import live_cost  # scripts/ is on sys.path when this script runs

AGENTS, DECISIONS = 20, 40


def ours(episodes: int) -> float:
    """ms per decision of SVOEnv.step (all 20 agents live at the start), as bench_env.py's live-agent case."""
    return live_cost("merge", AGENTS, 0, episodes, steps=DECISIONS)["ms_per_step"]


def highway(episodes: int, frequency: int) -> float:
    """ms per decision of highway-env with AGENTS controlled vehicles simulated at `frequency` Hz."""
    import gymnasium as gym
    import highway_env  # noqa: F401  (registers the environments)

    env = gym.make("highway-v0", disable_env_checker=True, config={
        "controlled_vehicles": AGENTS, "vehicles_count": 0, "lanes_count": 4, "duration": 1000,
        "action": {"type": "MultiAgentAction", "action_config": {"type": "ContinuousAction"}},
        "observation": {"type": "MultiAgentObservation", "observation_config": {"type": "Kinematics"}},
        "simulation_frequency": frequency, "policy_frequency": 4,
    })
    action = tuple(np.array([0.1, 0.0], dtype=np.float32) for _ in range(AGENTS))
    wall, count = 0.0, 0
    try:
        for ep in range(episodes):
            env.reset(seed=ep)
            for _ in range(DECISIONS):
                t = time.perf_counter()
                _, _, terminated, truncated, _ = env.step(action)
                wall += time.perf_counter() - t
                count += 1
                if terminated or truncated:
                    break
    finally:
        env.close()
    return 1e3 * wall / count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=3, help="interleaved repeats; the fastest of each is kept")
    parser.add_argument("--json", help="also write the figures to this JSON file")
    args = parser.parse_args()
    try:
        import highway_env  # noqa: F401
    except ImportError:
        sys.exit("bench_peers.py: highway-env is not installed; run: .venv/bin/pip install -e '.[peers]'")
    ours(1)  # load the compiled kernels before timing
    cases = {"sumo-svo (merge, 40 Hz dynamics)": lambda: ours(args.episodes),
             "highway-env (15 Hz simulation)": lambda: highway(args.episodes, 15),
             "highway-env (40 Hz simulation)": lambda: highway(args.episodes, 40)}
    runs: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(args.repeats):
        for name, fn in cases.items():
            runs[name].append(fn())
    base = min(runs["sumo-svo (merge, 40 Hz dynamics)"])
    print(f"{AGENTS} learned agents, 4 Hz decisions, fastest of {args.repeats}:")
    out = {}
    for name, ms in runs.items():
        best = min(ms)
        out[name] = {"ms_per_decision": best, "ms_per_agent_decision": best / AGENTS, "repeats": ms,
                     "ratio_to_sumo_svo": best / base}
        print(f"  {name:34s} {best:8.2f} ms/decision  {1e3 * best / AGENTS:8.1f} us/agent-decision  "
              f"{best / base:7.1f}x sumo-svo")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
