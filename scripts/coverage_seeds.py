"""How often each over-seeds interval of two methods' difference covers the truth, in a simulated regime
like this project's (a few training seeds whose own luck dominates, 200 shared evaluation episodes).

Each trial draws two methods with the same true mean: per run, a seed effect ~ N(0, seed_sd), per
episode a shared effect ~ N(0, episode_sd) that every run plays, and the run's own noise ~ N(0, noise_sd)
per episode. The intervals compared (sumo_svo.stats, 95 %): the crossed bootstrap that resamples each
method's seeds apart (`seeds_difference`, the tables' first interval), the seed-index pairing the tables
used before 2026-12-17 evening (`paired_seeds_difference`), and Welch's t interval on the seed means
(`seed_t_interval`, the tables' `t [...]`).

Usage: python scripts/coverage_seeds.py [--trials 300] [--resamples 1000] [--seeds 2 3] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sumo_svo.stats import paired_seeds_difference, seed_t_interval, seeds_difference  # noqa: E402


def coverage(k: int, trials: int, resamples: int, seed_sd: float, episode_sd: float, noise_sd: float,
             episodes: int, rng: np.random.Generator) -> dict[str, float]:
    hits = {"bootstrap, seeds apart": 0, "bootstrap, seeds paired by index": 0, "Welch t on seed means": 0}
    for trial in range(trials):
        shared = rng.normal(0, episode_sd, episodes)
        a = [shared + rng.normal(0, seed_sd) + rng.normal(0, noise_sd, episodes) for _ in range(k)]
        b = [shared + rng.normal(0, seed_sd) + rng.normal(0, noise_sd, episodes) for _ in range(k)]
        for name, (_, lo, hi) in (("bootstrap, seeds apart", seeds_difference(a, b, resamples, seed=trial)),
                                  ("bootstrap, seeds paired by index", paired_seeds_difference(a, b, resamples, seed=trial)),
                                  ("Welch t on seed means", seed_t_interval(a, b, paired=False))):
            hits[name] += lo <= 0.0 <= hi
    return {name: 100.0 * h / trials for name, h in hits.items()}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=300)
    p.add_argument("--resamples", type=int, default=1000)
    p.add_argument("--seeds", type=int, nargs="+", default=[2, 3])
    p.add_argument("--seed-sd", type=float, default=5.0, help="spread of a training seed's own luck (points)")
    p.add_argument("--episode-sd", type=float, default=30.0, help="spread of the shared episode effect (points)")
    p.add_argument("--noise-sd", type=float, default=30.0, help="a run's own per-episode noise (points)")
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--json", help="write the numbers here too")
    args = p.parse_args()
    rng = np.random.default_rng(0)
    rows = {k: coverage(k, args.trials, args.resamples, args.seed_sd, args.episode_sd, args.noise_sd, args.episodes, rng)
            for k in args.seeds}
    names = list(next(iter(rows.values())))
    print(f"coverage (%) of nominal 95 % intervals, {args.trials} trials, seed sd {args.seed_sd}, episode sd "
          f"{args.episode_sd}, noise sd {args.noise_sd}, {args.episodes} episodes")
    print("| seeds a side | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(names))
    for k, row in rows.items():
        print(f"| {k} | " + " | ".join(f"{row[n]:.1f}" for n in names) + " |")
    if args.json:
        Path(args.json).write_text(json.dumps({"args": vars(args), "coverage": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
