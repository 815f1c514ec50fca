"""Environment throughput, measured in one run so the ratios are comparable on a noisy machine.

(a) bare libsumo: the SUMO work of an episode alone (start, insert the agents, per decision one
    moveToXY and one getPosition per agent and one simulationStep, close);
(b) the full environment step: dynamics at 40 Hz, moveToXY, SUMO step, outcomes, rewards and
    VectorNet observations, driven by the scripted idm policy (its own time is not counted).

Prints decisions/s, agent-decisions/s, simulated agent-seconds per wall second, the cost ratio
(b)/(a) and peak RSS. Then (c) the step cost against the number of live agents: 20 agents with all
live, 20 with half of them finished at the start (removed, as finished agents are), and 10 agents, so
that the cost of finished agents shows (proportional = the half-finished step costs what 10 agents do);
and (d) the same 20-agent step over traci (the backend of a second environment in one process).
The live-agent cases run interleaved `--repeats` times and keep the fastest (this machine is shared).
Usage: python scripts/bench_env.py [--episodes 6] [--repeats 3] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import resource
import time

import numpy as np

from sumo_svo.config import EnvConfig
from sumo_svo.env import SVOEnv
from sumo_svo.policies import IDMPolicy
from sumo_svo.sim import centre_to_sumo, sumo_command


def bare_libsumo(env: SVOEnv, episodes: int, steps: int) -> dict:
    """The same SUMO steps as an episode, with straight-line agent motion computed in numpy."""
    import libsumo

    cfg = env.cfg
    sc = env.scenario
    agent_steps = 0
    env.reset(seed=0)  # borrow the spawn poses and routes of a real episode
    env.bridge.close_simulation()
    poses0, routes, n = env.dynamics.poses.copy(), env.route_index.copy(), env.n
    ids = [f"agent_{i}" for i in range(n)]
    argv = sumo_command(sc, cfg, 1, env.bridge.routes_file)
    t0 = time.perf_counter()
    for ep in range(episodes):
        libsumo.start(argv)
        for vid, r in zip(ids, routes):
            libsumo.vehicle.add(vid, "r_" + sc.routes[int(r)].id, typeID="agent", depart="now", departLane="best", departSpeed="0")
        poses = poses0.copy()
        for _ in range(steps):
            poses[:, 0] += 3.0 * cfg.decision_dt * np.cos(poses[:, 2])
            poses[:, 1] += 3.0 * cfg.decision_dt * np.sin(poses[:, 2])
            x, y, angle = centre_to_sumo(poses, cfg.vehicle.length)
            for i, vid in enumerate(ids):
                libsumo.vehicle.moveToXY(vid, "", -1, float(x[i]), float(y[i]), float(angle[i]), 2)
            libsumo.simulationStep()
            for vid in ids:
                libsumo.vehicle.getPosition(vid)
            agent_steps += n
        libsumo.close()
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "decisions": episodes * steps, "agent_decisions": agent_steps}


def full_env(env: SVOEnv, episodes: int) -> dict:
    policy = IDMPolicy()
    env_time, decisions, agent_steps = 0.0, 0, 0
    for ep in range(episodes):
        t = time.perf_counter()
        env.reset(seed=ep)
        env_time += time.perf_counter() - t
        while not env.done:
            actions = policy(env)
            t = time.perf_counter()
            res = env.step(actions)
            env_time += time.perf_counter() - t
            decisions += 1
            agent_steps += int(res.active.sum())
    return {"wall_s": env_time, "decisions": decisions, "agent_decisions": agent_steps}


def live_cost(scenario: str, n: int, finish: int, episodes: int, steps: int = 40, backend: str = "libsumo") -> dict:
    """ms per env.step over the first `steps` decisions of each episode, with `finish` of the n agents
    finished (deactivated and removed from SUMO) right after the reset; idm drives the others."""
    env = SVOEnv(EnvConfig(scenario=scenario, n_agents=n, sumo_backend=backend))
    policy = IDMPolicy()
    wall, count, live = 0.0, 0, 0
    try:
        for ep in range(episodes):
            env.reset(seed=100 + ep)
            if finish:
                gone = np.arange(n - finish, n)
                env.active[gone] = False
                env.bridge.remove_agents([env.agent_ids[i] for i in gone])
            for _ in range(steps):
                if env.done:
                    break
                actions = policy(env)
                live += int(env.active.sum())
                t = time.perf_counter()
                env.step(actions)
                wall += time.perf_counter() - t
                count += 1
    finally:
        env.close()
    return {"ms_per_step": 1e3 * wall / max(count, 1), "mean_live": live / max(count, 1), "steps": count}


def rates(r: dict, dt: float) -> dict:
    return {
        "decisions_per_s": r["decisions"] / r["wall_s"],
        "agent_decisions_per_s": r["agent_decisions"] / r["wall_s"],
        "sim_agent_seconds_per_s": r["agent_decisions"] * dt / r["wall_s"],
        "ms_per_decision": 1e3 * r["wall_s"] / r["decisions"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=6)
    parser.add_argument("--repeats", type=int, default=3, help="interleaved repeats of the live-agent cases (the fastest is kept)")
    parser.add_argument("--json", help="also write the figures to this JSON file")
    args = parser.parse_args()
    cases = [("bottleneck", 8), ("bottleneck", 20), ("bottleneck", 40), ("merge", 20)]
    results = []
    # Load (or, on a fresh checkout, compile) the numba kernels before anything is timed.
    warm = SVOEnv(EnvConfig(scenario="merge", n_agents=2))
    warm.reset(seed=0)
    warm.step(np.zeros((2, 2)))
    warm.close()
    print(f"{'scenario':10s} {'agents':>6s} | {'bare dec/s':>10s} {'env dec/s':>9s} {'env agent-dec/s':>15s} "
          f"{'sim agent-s/s':>13s} {'ms/dec':>7s} | {'(b)/(a) cost':>12s}")
    for scenario, n in cases:
        env = SVOEnv(EnvConfig(scenario=scenario, n_agents=n))
        try:
            full = rates(full_env(env, args.episodes), env.cfg.decision_dt)
            bare = rates(bare_libsumo(env, args.episodes, env.cfg.horizon), env.cfg.decision_dt)
        finally:
            env.close()
        # Cost per agent-decision, full over bare (agents leave full episodes early, so compare per agent-step).
        ratio = bare["agent_decisions_per_s"] / full["agent_decisions_per_s"]
        results.append({"scenario": scenario, "agents": n, "bare": bare, "env": full, "cost_ratio": ratio})
        print(f"{scenario:10s} {n:6d} | {bare['decisions_per_s']:10.0f} {full['decisions_per_s']:9.0f} "
              f"{full['agent_decisions_per_s']:15.0f} {full['sim_agent_seconds_per_s']:13.0f} {full['ms_per_decision']:7.2f} | {ratio:12.2f}")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak RSS: {peak:.0f} MiB")
    twenty = next(r for r in results if r["scenario"] == "bottleneck" and r["agents"] == 20)
    target = 2000.0
    got = twenty["env"]["sim_agent_seconds_per_s"]
    print(f"target at 20 agents: >= {target:.0f} simulated agent-s per wall s; measured {got:.0f} ({got / target:.2f}x target)")
    print(f"\nstep cost against live agents (merge, first 40 decisions of each episode, idm; fastest of {args.repeats}):")
    cases = {
        "20 agents, all live": ("merge", 20, 0, "libsumo"),
        "20 agents, 10 finished": ("merge", 20, 10, "libsumo"),
        "10 agents, all live": ("merge", 10, 0, "libsumo"),
        "20 agents over traci": ("merge", 20, 0, "traci"),
    }
    # Interleaved repeats, the fastest kept: on a shared machine the minimum is the least disturbed figure.
    runs: dict[str, list[dict]] = {name: [] for name in cases}
    for _ in range(args.repeats):
        for name, (scenario, n, finish, backend) in cases.items():
            runs[name].append(live_cost(scenario, n, finish, args.episodes, backend=backend))
    live = {}
    for name, rs in runs.items():
        best = min(rs, key=lambda r: r["ms_per_step"])
        live[name] = best | {"ms_per_step_all": [r["ms_per_step"] for r in rs]}
        spread = ", ".join(f"{r['ms_per_step']:.3f}" for r in rs)
        print(f"  {name:24s} {best['ms_per_step']:6.3f} ms/step  ({best['mean_live']:.1f} live on average; repeats {spread})")
    half, ten, full20 = live["20 agents, 10 finished"], live["10 agents, all live"], live["20 agents, all live"]
    print(f"  half finished / 10 agents: {half['ms_per_step'] / ten['ms_per_step']:.2f} (1.00 = finished agents cost nothing); "
          f"half finished / all live: {half['ms_per_step'] / full20['ms_per_step']:.2f}; "
          f"traci / libsumo: {live['20 agents over traci']['ms_per_step'] / full20['ms_per_step']:.2f}")
    print(f"  20-agent step: {full20['ms_per_step']:.3f} ms (target <= 1 ms: {full20['ms_per_step'] / 1.0:.2f}x)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"results": results, "live_cost": live, "peak_rss_mib": peak}, fh, indent=2)


if __name__ == "__main__":
    main()
