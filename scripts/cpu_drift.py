"""Does a committed evaluation come out the same on this machine, and under which CPU dispatch?

Replays the first episodes of a committed checkpoint's committed evaluation once per environment setting
(each in a subprocess, since the libraries read these variables when they load):

- `native`: as installed (torch, numpy and numba pick this CPU's widest instructions);
- `ATEN_CPU_CAPABILITY=default`: torch's portable kernels;
- `NUMBA_CPU_NAME=generic`: numba compiles the simulation kernels for a generic x86-64, not this CPU;
- `NPY_DISABLE_CPU_FEATURES=X86_V3`: numpy's ufuncs without their AVX2/FMA loops;
- `MKL_CBWR=COMPATIBLE`: MKL's conditional numerical reproducibility (torch's matrix products);

or any comma-joined VAR=VALUE list. Per setting it prints how many episodes match the committed row exactly
(success, crash, steps; then also the mean speed to the CSV's 4 decimals), the change in the means and the
wall time of its replay (one process, one torch thread, the settings one after another).
The measurement behind docs/RESULTS.md, "Same seed, another machine":

    python scripts/cpu_drift.py                          # merge-truesvo-s0, episodes 0-1, native and default
    python scripts/cpu_drift.py --episodes 200 --envs native ATEN_CPU_CAPABILITY=default \
        ATEN_CPU_CAPABILITY=default,NUMBA_CPU_NAME=generic
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
KEYS = ("episode", "success", "crash", "steps", "speed")
VARIABLES = ("ATEN_CPU_CAPABILITY", "NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES", "NPY_DISABLE_CPU_FEATURES", "MKL_CBWR",
             "MKL_ENABLE_INSTRUCTIONS", "ONEDNN_MAX_CPU_ISA", "GLIBC_TUNABLES")

WORKER = r"""
import json, sys
import torch
from sumo_svo.config import EnvConfig
from sumo_svo.env import SVOEnv
from sumo_svo.evaluate import rollout
from sumo_svo.learned import LearnedPolicy, load_policy
path, scenario, spawn, episodes = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
torch.set_num_threads(1)
env = SVOEnv(EnvConfig(scenario=scenario, n_agents=20, spawn=spawn))
try:
    net, cfg = load_policy(path, env=env)
    rows = rollout(env, LearnedPolicy(net, cfg.method), cfg.method, episodes, 0, progress=False)
finally:
    env.close()
print(json.dumps({"torch_cpu": torch.backends.cpu.get_cpu_capability(),
                  "rows": [{k: float(r[k]) for k in %r} for r in rows]}))
""" % (KEYS,)


def parse_setting(spec: str) -> dict[str, str]:
    """'native' -> {}; 'A=x,B=y' -> {'A': 'x', 'B': 'y'} (a clear error for anything else)."""
    if spec == "native":
        return {}
    out = {}
    for part in re.split(r",(?=[A-Za-z_][A-Za-z0-9_]*=)", spec):  # a value may hold commas (GLIBC_TUNABLES)
        name, sep, value = part.partition("=")
        if not sep or not name or not value:
            raise SystemExit(f"cpu_drift: --envs {spec!r}: write native or VAR=VALUE[,VAR=VALUE...]")
        out[name] = value
    return out


def committed_rows(path: Path, n: int) -> list[dict[str, float]]:
    rows = list(csv.DictReader(line for line in open(path) if not line.startswith("#")))
    if len(rows) < n:
        raise SystemExit(f"cpu_drift: {path} holds {len(rows)} episodes; pass --episodes {len(rows)} or fewer")
    return [{k: float(r[k]) for k in KEYS} for r in rows[:n]]


def replay(setting: dict[str, str], checkpoint: Path, scenario: str, spawn: str, episodes: int) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in VARIABLES}
    env.update(setting)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    out = subprocess.run([sys.executable, "-c", WORKER, str(checkpoint), scenario, spawn, str(episodes)],
                         env=env, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"cpu_drift: the replay under {setting or 'native'} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def same_outcomes(g: dict[str, float], w: dict[str, float]) -> bool:
    return all(g[k] == w[k] for k in ("success", "crash", "steps"))


def same(g: dict[str, float], w: dict[str, float]) -> bool:
    return same_outcomes(g, w) and round(g["speed"], 4) == w["speed"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", default="merge-truesvo-s0", help="a committed run under checkpoints/ (default %(default)s)")
    ap.add_argument("--results", default=None,
                    help="its committed evaluation CSV (default docs/results/seeds/<run>/eval-200.csv)")
    ap.add_argument("--spawn", default="sparse", help="the layout that evaluation ran at (default %(default)s)")
    ap.add_argument("--episodes", type=int, default=2)
    ap.add_argument("--envs", nargs="+", default=["native", "ATEN_CPU_CAPABILITY=default"],
                    help="settings to replay under: native, or VAR=VALUE[,VAR=VALUE...] (default: %(default)s)")
    ap.add_argument("--show", type=int, default=2, help="print the first N episodes of each setting (default 2)")
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error("--episodes must be at least 1")
    checkpoint = ROOT / "checkpoints" / args.run / "best.pt"
    results = Path(args.results) if args.results else ROOT / "docs" / "results" / "seeds" / args.run / "eval-200.csv"
    for p in (checkpoint, results):
        if not p.exists():
            ap.error(f"{p} does not exist: pass a committed --run (and --results for its evaluation CSV)")
    settings = [(spec, parse_setting(spec)) for spec in args.envs]
    want = committed_rows(results, args.episodes)
    cpu = "unknown"
    if Path("/proc/cpuinfo").exists():
        cpu = next((ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name")), cpu)
    print(f"cpu: {cpu}; {args.episodes} episodes of {results}")
    summary = ["| setting | torch dispatch | outcomes as committed | also the speed (4 d.p.) | success - committed | "
               "speed - committed | wall s |", "|---|---|---|---|---|---|---|"]
    for spec, setting in settings:
        t0 = time.perf_counter()
        got = replay(setting, checkpoint, args.run.split("-")[0], args.spawn, args.episodes)
        wall = time.perf_counter() - t0
        rows = got["rows"]
        for g, w in list(zip(rows, want))[:args.show]:
            print(f"  {spec}: episode {int(g['episode'])}: speed {g['speed']:.4f} (committed {w['speed']:.4f}), "
                  f"success {g['success']:g} ({w['success']:g}), steps {g['steps']:g} ({w['steps']:g})")
        n_same = sum(same(g, w) for g, w in zip(rows, want))
        n_outcomes = sum(same_outcomes(g, w) for g, w in zip(rows, want))
        d_success = sum(g["success"] - w["success"] for g, w in zip(rows, want)) / len(want)
        d_speed = sum(g["speed"] - w["speed"] for g, w in zip(rows, want)) / len(want)
        summary.append(f"| {spec} | {got['torch_cpu']} | {n_outcomes}/{len(want)} | {n_same}/{len(want)} | {d_success:+.3f} | "
                       f"{d_speed:+.4f} | {wall:.0f} |")
    print("\n".join(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
