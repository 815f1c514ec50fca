"""Stage-2 throughput, measured in one run: dataset collection (samples/s at 1 and 2 workers), recognition
training (samples/s), and the inference of one decision with Recog for 20 agents (recognition forward +
decision forward, the target being < 5 ms on this CPU).

Usage: python scripts/bench_recog.py --decision checkpoints/bottleneck-truesvo-sparse-s0/best.pt \
           [--recog checkpoints/recog-bottleneck-sparse-full/best.pt] [--samples 20000] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import torch


def collect_rate(decision: str, samples: int, workers: int) -> float:
    from sumo_svo.recognition.collect import collect

    tmp = Path(tempfile.mkdtemp(prefix="bench_recog_"))
    try:
        t = time.perf_counter()
        collect(decision, "bottleneck", samples, tmp / "d", workers=workers, episodes_per_shard=2, progress=False)
        return samples / (time.perf_counter() - t)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def train_rate(data: str, updates: int) -> float:
    from sumo_svo.config import RecognitionModelConfig, RecognitionTrainConfig
    from sumo_svo.recognition.train import RecognitionTrainer

    tmp = Path(tempfile.mkdtemp(prefix="bench_recog_"))
    try:
        cfg = RecognitionTrainConfig(model=RecognitionModelConfig.preset("small"), updates=updates, eval_every=10**9)
        trainer = RecognitionTrainer(cfg, data, tmp / "run", progress=False)
        t = time.perf_counter()
        trainer.run()
        return updates * cfg.batch_size / (time.perf_counter() - t)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def inference_ms(decision: str, recog: str, repeats: int = 50) -> dict:
    from sumo_svo.config import EnvConfig
    from sumo_svo.env import SVOEnv
    from sumo_svo.learned import LearnedPolicy, load_policy
    from sumo_svo.recognition.source import RecognitionSource

    env = SVOEnv(EnvConfig(scenario="bottleneck", n_agents=20))
    try:
        net, cfg = load_policy(decision, "cpu", env)
        policy = LearnedPolicy(net, cfg.method, source=RecognitionSource(recog))
        env.reset(seed=0)
        for _ in range(10):
            env.step(policy(env))
        rows = np.flatnonzero(env.active)
        times = {"recognition": [], "decision with recog": []}
        for _ in range(repeats):
            t = time.perf_counter()
            policy.source.estimate(env, rows)
            times["recognition"].append(time.perf_counter() - t)
            t = time.perf_counter()
            policy(env)  # recognition forward + decision forward
            times["decision with recog"].append(time.perf_counter() - t)
        return {k: 1e3 * float(np.median(v)) for k, v in times.items()} | {"agents": int(len(rows))}
    finally:
        env.close()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--decision", default="checkpoints/bottleneck-truesvo-sparse-s0/best.pt")
    p.add_argument("--recog", default="checkpoints/recog-bottleneck-sparse-full/best.pt")
    p.add_argument("--data", help="a dataset folder for the training rate (default: one collected here)")
    p.add_argument("--samples", type=int, default=20_000)
    p.add_argument("--updates", type=int, default=300)
    p.add_argument("--json")
    args = p.parse_args()
    torch.set_num_threads(1)
    out = {"collect_samples_per_s": {w: collect_rate(args.decision, args.samples, w) for w in (1, 2)}}
    data = args.data
    tmp = None
    if data is None:
        from sumo_svo.recognition.collect import collect

        tmp = Path(tempfile.mkdtemp(prefix="bench_recog_"))
        collect(args.decision, "bottleneck", args.samples, tmp / "d", episodes_per_shard=2, progress=False)
        data = str(tmp / "d")
    try:
        out["train_samples_per_s"] = train_rate(data, args.updates)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    out["inference_ms_20_agents"] = inference_ms(args.decision, args.recog)
    c = out["collect_samples_per_s"]
    print(f"collection: {c[1]:.0f} samples/s with 1 worker, {c[2]:.0f} with 2 ({c[2] / c[1]:.2f}x)")
    print(f"recognition training (small, batch 128, 1 thread): {out['train_samples_per_s']:.0f} samples/s")
    inf = out["inference_ms_20_agents"]
    print(f"inference, {inf['agents']} live agents: recognition {inf['recognition']:.2f} ms, recognition + decision "
          f"{inf['decision with recog']:.2f} ms (target < 5 ms: {inf['decision with recog'] / 5:.2f}x)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
