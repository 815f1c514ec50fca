"""Per-episode evaluation cost of each method, measured in one run (issue 20, "Speed").

What an evaluation of each method costs beyond the environment is its acting: one deterministic forward
per decision for the live agents, plus whatever fills the SVO slots. So every method acts on the *same*
states: MACAD drives 20-agent episodes (seeds SEED + k) of one scenario, and at every decision each
method's policy is called on that state, in turn (the order rotating from decision to decision), and
timed (its action unused); the environment step is timed once. Methods: MACAD and TrueSVO from their committed checkpoints, Recog = the TrueSVO checkpoint
with the committed recognition network filling the neighbours' SVO slots, and ownsvo, CoPO and copo-fixed
from checkpoints trained here for a few decisions at the default model (their cost, not their skill).
Prints per decision the environment step and each method's acting time, and the cost of a full-horizon
episode (environment + acting) with its ratio to MACAD's.

Usage: python scripts/bench_eval.py [--scenario bottleneck] [--episodes 5] [--seed 0]
       [--train-steps 60] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def tiny_run(method: str, scenario: str, steps: int, folder: Path) -> Path:
    """A checkpoint of `method` at the default model, trained `steps` decisions (its cost, not its skill)."""
    from sumo_svo.cli import main

    out = folder / method
    sets = ["sac.learning_starts=40", "sac.batch_size=32", "sac.buffer_size=5000", "eval_episodes=1", "eval_agents=4",
            "save_buffer=false", f"checkpoint_every={steps}"]
    argv = ["train", "--scenario", scenario, "--method", method, "--steps", str(steps), "--out", str(out), "--quiet"]
    if main(argv + [x for s in sets for x in ("--set", s)]) != 0:
        raise SystemExit(f"training the {method} checkpoint failed")
    return out / "final.pt"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="bottleneck")
    ap.add_argument("--episodes", type=int, default=5, help="episodes driven by MACAD")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--train-steps", type=int, default=60)
    ap.add_argument("--decision", help="TrueSVO checkpoint (default: the committed one of the scenario)")
    ap.add_argument("--macad", help="MACAD checkpoint (default: the committed one of the scenario)")
    ap.add_argument("--recog", help="recognition checkpoint (default: checkpoints/recog-SCENARIO-full/best.pt)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()

    import torch

    from sumo_svo.env import SVOEnv
    from sumo_svo.evaluate import checkpoint_policy, run_episode
    from sumo_svo.recognition import source as _recog  # noqa: F401 (registers recog:PATH)
    from sumo_svo.svo_sources import parse_source

    torch.set_num_threads(1)
    sc = args.scenario
    # The committed TrueSVO/MACAD pair with a recognition network of the same data: on the bottleneck the
    # runs of its earlier layout (checkpoints/bottleneck-*-sparse-s0), on the merge its default ones.
    committed = lambda m: ROOT / "checkpoints" / f"{sc}-{m}{'-sparse' if sc == 'bottleneck' else ''}-s0" / "best.pt"  # noqa: E731
    decision = Path(args.decision or committed("truesvo"))
    macad = Path(args.macad or committed("macad"))
    recog = Path(args.recog or ROOT / "checkpoints" / f"recog-{sc}-full" / "best.pt")
    for path in (decision, macad, recog):
        if not path.exists():
            raise SystemExit(f"{path} is missing: pass --decision/--macad/--recog with existing checkpoints")
    with tempfile.TemporaryDirectory() as tmp:
        checkpoints = {"macad": (macad, None), "truesvo": (decision, None), "recog": (decision, f"recog:{recog}")}
        for m in ("ownsvo", "copo", "copo-fixed"):
            checkpoints[m] = (tiny_run(m, sc, args.train_steps, Path(tmp)), None)
        env = SVOEnv(scenario=sc, n_agents=20, spawn="sparse")  # the committed pair's layout
        try:
            policies = {}
            for name, (path, source) in checkpoints.items():
                policy, _ = checkpoint_policy(env, str(path))
                policies[name] = policy.with_source(parse_source(source)) if source else policy
            run_episode(env, policies["macad"], args.seed)  # warm-up: numba kernels, torch
            env.reset(seed=args.seed)
            for policy in policies.values():  # each network's first forward, Recog's lazy load
                policy.reset(args.seed)
                policy(env)
            names = list(policies)
            acting = {m: 0.0 for m in policies}
            env_s, decisions = 0.0, 0
            for k in range(args.episodes):
                seed = args.seed + k
                env.reset(seed=seed)
                for policy in policies.values():
                    policy.reset(seed)
                while not env.done:
                    actions = {}
                    first = decisions % len(names)  # the calling order rotates, so no method always goes first
                    for name in names[first:] + names[:first]:
                        policy = policies[name]
                        t0 = time.perf_counter()
                        actions[name] = policy(env)
                        acting[name] += time.perf_counter() - t0
                    t0 = time.perf_counter()
                    env.step(actions["macad"])
                    env_s += time.perf_counter() - t0
                    decisions += 1
            horizon = env.cfg.horizon
        finally:
            env.close()
    env_ms = 1000 * env_s / decisions
    act_ms = {m: 1000 * acting[m] / decisions for m in acting}
    episode = {m: horizon * (env_ms + act_ms[m]) for m in acting}
    result = {m: {"acting_ms_per_decision": act_ms[m], "episode_ms_at_horizon": episode[m],
                  "episode_vs_macad": episode[m] / episode["macad"]} for m in acting}
    print(f"{sc}, 20 agents, {args.episodes} episodes driven by MACAD ({decisions} decisions), one torch thread")
    print(f"environment step: {env_ms:.2f} ms per decision")
    print(f"{'method':<11} {'acting ms/decision':>18} {'episode ms (' + str(horizon) + ' decisions)':>26} {'vs MACAD':>8}")
    for m, r in result.items():
        print(f"{m:<11} {r['acting_ms_per_decision']:>18.2f} {r['episode_ms_at_horizon']:>26.0f} {r['episode_vs_macad']:>7.2f}x")
    if args.json:
        from sumo_svo.checkpoint import atomic_write_bytes

        atomic_write_bytes(Path(args.json), (json.dumps({"scenario": sc, "env_ms_per_decision": env_ms, "decisions": decisions, "methods": result}, indent=1) + "\n").encode())


if __name__ == "__main__":
    main()
