"""Methods over training seeds (`make seeds`): train or resume every run, evaluate each best.pt on the same
episodes, and write the over-seeds tables.

Usage: python scripts/seeds.py --scenario bottleneck --seeds 0 1 2 [--methods truesvo macad] [--reference macad]
           [--steps 100000] [--svo random|choice:0,1] [--episodes 200] [--eval-seed 0] [--jobs 2] [--set k=v ...]

- Run folders: runs/<scenario>-<method><tag>-s<seed> (tag "" under svo=random, "-choice01" for choice:0,1).
  A folder with a config.json is resumed (`sumo-svo train --resume`; nothing to do when it is complete).
  A run missing there whose folder is committed under checkpoints/ (best.pt, config.json) is evaluated from
  there instead of trained again, but only when it was trained with this recipe: the same config hash
  (what is learned; bookkeeping such as eval_episodes and the best.pt rule apart, which are printed) and
  budget. For a method that learns from its own reward alone (MACAD) the settings that only mix rewards
  (env.reward.neighbour_distance, own_penalty, include_self, no_neighbour) do not count.
- Up to --jobs processes at a time (one SUMO each; libsumo runs one per process), each with one torch
  thread when jobs > 1. A run's evaluation starts as soon as its training ends, so an interrupted
  sitting keeps every finished seed's numbers; a failed task does not stop the others, the script
  exits 1 at the end naming its log.
- Evaluation: `sumo-svo voi --reuse` on EPISODES episodes from EVAL_SEED with the method's own training
  source (TrueSVO: `true` and `noise`, its value of information), into <run>/voi/; <run>/eval-<EPISODES>.csv
  is the copy of the method's own-source evaluation, refreshed each time (voi re-evaluates when best.pt
  changed).
- Tables (runs/seeds-<scenario><tag>.md, written atomically): sumo_svo.analysis's over-seeds table of the
  methods with --reference (default: the last method), and, for methods trained with `true` neighbour
  SVOs, `true` against `noise` over the seeds.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MIXING_KEYS = ("neighbour_distance", "own_penalty", "include_self", "no_neighbour")
STOPPED = 130  # `sumo-svo train` stopped by SIGINT/SIGTERM after saving a checkpoint (resumable, not a failure)


def rel(path: Path) -> str:
    try:
        return str(path.relative_to(ROOT))
    except ValueError:
        return str(path)


def tag_of(svo: str) -> str:
    return "" if svo == "random" else "-" + svo.replace(":", "").replace(",", "")


def wanted_config(scenario: str, method: str, seed: int, steps: int, svo: str, sets: list[str]):
    """The TrainConfig `sumo-svo train` builds from these arguments."""
    from sumo_svo.cli import build_parser, train_config

    argv = ["train", "--scenario", scenario, "--method", method, "--seed", str(seed), "--steps", str(steps), "--svo", svo]
    for s in sets:
        argv += ["--set", s]
    return train_config(build_parser().parse_args(argv))


def learns_own_reward_only(method: str) -> bool:
    import numpy as np

    from sumo_svo.methods import get_method

    terms = {k: np.array([float(i)]) for i, k in enumerate(("mixed", "own", "neighbour_mean"))}
    return get_method(method).reward(terms) is terms["own"]


def committed_differences(folder: Path, want) -> tuple[dict, dict] | None:
    """None when `folder` holds no committed run; else (what-is-learned differences, bookkeeping
    differences), each {dotted key: (saved, wanted)}."""
    from sumo_svo.config import TrainConfig
    from sumo_svo.runs import BOOKKEEPING, config_diff as _config_diff

    if not ((folder / "best.pt").exists() and (folder / "config.json").exists()):
        return None
    saved = TrainConfig.from_saved(json.loads((folder / "config.json").read_text())).to_dict()
    now = want.to_dict()
    diff = _config_diff(saved, now)
    ignore = {"save_buffer", "env.gui", "env.fcd_output", "env.sumo_backend"}
    if learns_own_reward_only(want.method):
        ignore |= {f"env.reward.{k}" for k in MIXING_KEYS}
    learned = {k: v for k, v in diff.items() if k not in ignore and k not in BOOKKEEPING}
    kept = {k: v for k, v in diff.items() if k in BOOKKEEPING and k not in ("device", "threads", "tensorboard")}
    return learned, kept


@dataclass
class Task:
    name: str
    cmd: list[str]
    log: Path
    then: list["Task"] = field(default_factory=list)  # started when this one succeeds
    after: callable = None  # run in this process when it succeeds


def run_tasks(tasks: list[Task], jobs: int) -> list[Task]:
    """Run the tasks (and their follow-ups) with at most `jobs` at a time; returns the ones that did not
    finish (failed, or stopped with a checkpoint: exit STOPPED)."""
    ready, running, failed = list(tasks), {}, []
    while ready or running:
        while ready and len(running) < jobs:
            t = ready.pop(0)
            t.log.parent.mkdir(parents=True, exist_ok=True)
            fh = open(t.log, "a", encoding="utf-8")
            fh.write(f"\n$ {' '.join(t.cmd)}\n")
            fh.flush()
            print(f"[seeds] {t.name}: started (log {t.log})", flush=True)
            running[t.name] = (t, subprocess.Popen(t.cmd, stdout=fh, stderr=subprocess.STDOUT, cwd=ROOT), fh)
        time.sleep(2.0)
        for name, (t, proc, fh) in list(running.items()):
            if proc.poll() is None:
                continue
            fh.close()
            del running[name]
            if proc.returncode == STOPPED:
                print(f"[seeds] {name}: stopped (exit {STOPPED}: a checkpoint was written; the same command resumes it)", flush=True)
                failed.append(t)
                continue
            if proc.returncode != 0:
                print(f"[seeds] {name}: FAILED (exit {proc.returncode}); see {t.log}", flush=True)
                failed.append(t)
                continue
            if t.after is not None:
                try:
                    t.after()
                except OSError as exc:  # e.g. the evaluation CSV to copy is missing
                    print(f"[seeds] {name}: FAILED after it ended ({exc}); see {t.log}", flush=True)
                    failed.append(t)
                    continue
            print(f"[seeds] {name}: done", flush=True)
            ready[:0] = t.then
    return failed


def copy_atomic(src: Path, dst: Path) -> None:
    tmp = dst.with_name(dst.name + ".tmp")
    shutil.copyfile(src, tmp)
    os.replace(tmp, dst)


def main(argv: list[str] | None = None) -> int:
    from sumo_svo.checkpoint import atomic_write_bytes
    from sumo_svo.methods import get_method
    from sumo_svo.voi import slug

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", required=True)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--methods", nargs="+", default=["truesvo", "macad"])
    p.add_argument("--reference", default=None, help="the table's reference method (default: the last of --methods)")
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--svo", default="random")
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--eval-seed", type=int, default=0)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="training overrides (sumo-svo train --set)")
    p.add_argument("--runs", default="runs")
    p.add_argument("--checkpoints", default="checkpoints")
    p.add_argument("--resamples", type=int, default=10_000)
    args = p.parse_args(argv)
    if args.jobs < 1:
        p.error(f"--jobs {args.jobs}: need at least 1")
    for m in args.methods:
        get_method(m)  # a clear error for an unknown name
    reference = args.reference or args.methods[-1]
    if reference not in args.methods:
        p.error(f"--reference {reference!r}: not one of --methods {args.methods}")
    tag = tag_of(args.svo)
    runs, committed = ROOT / args.runs, ROOT / args.checkpoints
    cli = [sys.executable, "-m", "sumo_svo.cli"]
    threads = ["--set", "threads=1"] if args.jobs > 1 else []

    tasks, notes = [], []
    for seed in args.seeds:
        for m in args.methods:
            name = f"{args.scenario}-{m}{tag}-s{seed}"
            run, ck = runs / name, committed / name
            want = wanted_config(args.scenario, m, seed, args.steps, args.svo, args.set)
            source = run
            if not (run / "config.json").exists():
                found = committed_differences(ck, want)
                if found is not None and not found[0]:
                    source = ck
                    if found[1]:
                        notes.append(f"{name}: evaluated from {rel(ck)} (selected with "
                                     + ", ".join(f"{k}={a}" for k, (a, _) in found[1].items()) + ")")
                    print(f"[seeds] {name}: using the committed {rel(ck)}", flush=True)
                elif found is not None:
                    print(f"[seeds] {name}: {rel(ck)} was trained otherwise "
                          f"({', '.join(f'{k}: {a} -> {b}' for k, (a, b) in found[0].items())}); training into {rel(run)}",
                          flush=True)
            sources = ["true", "noise"] if get_method(m).training_source == "true" else [get_method(m).training_source]
            voi = run / "voi"
            evaluation = Task(
                f"{name} evaluation",
                [*cli, "voi", "--checkpoint", str(source / "best.pt"), "--scenario", args.scenario, "--svo", args.svo,
                 "--episodes", str(args.episodes), "--agents", "20", "--seed", str(args.eval_seed), "--sources", *sources,
                 "--reuse", "--out", str(voi), "--quiet", "--resamples", str(args.resamples)],
                runs / f"{name}.log",
                after=lambda voi=voi, run=run, s=sources[0]: copy_atomic(voi / f"eval-{slug(s)}.csv", run / f"eval-{args.episodes}.csv"))
            if source is run:
                train = [*cli, "train", "--scenario", args.scenario, "--method", m, "--seed", str(seed), "--steps",
                         str(args.steps), "--svo", args.svo, "--out", str(run), "--resume", "--quiet", *threads]
                for s in args.set:
                    train += ["--set", s]
                tasks.append(Task(f"{name} training", train, runs / f"{name}.log", then=[evaluation]))
            else:
                tasks.append(evaluation)
    failed = run_tasks(tasks, args.jobs)

    from sumo_svo.analysis.seeds import seeds_table

    def csvs(method: str, rel: str) -> str:
        return ",".join(str(runs / f"{args.scenario}-{method}{tag}-s{s}" / rel) for s in args.seeds)

    missing = [str(runs / f"{args.scenario}-{m}{tag}-s{s}" / f"eval-{args.episodes}.csv") for m in args.methods for s in args.seeds
               if not (runs / f"{args.scenario}-{m}{tag}-s{s}" / f"eval-{args.episodes}.csv").exists()]
    if missing:
        print(f"[seeds] no table: evaluations missing ({', '.join(missing)})", file=sys.stderr)
        return 1
    parts = [seeds_table([f"{m}={csvs(m, f'eval-{args.episodes}.csv')}" for m in args.methods],
                         ["success", "crash", "speed"], reference=reference, resamples=args.resamples)]
    for m in args.methods:
        if get_method(m).training_source == "true":
            parts.append(seeds_table([f"{m}, true SVOs={csvs(m, 'voi/eval-true.csv')}", f"{m}, noise={csvs(m, 'voi/eval-noise.csv')}"],
                                     ["success", "crash", "speed"], reference=f"{m}, true SVOs", resamples=args.resamples))
    text = "\n\n".join(parts) + ("\n\n" + "\n".join(f"- {n}" for n in notes) if notes else "") + "\n"
    out = runs / f"seeds-{args.scenario}{tag}.md"
    atomic_write_bytes(out, text.encode())
    print(text)
    print(f"[seeds] tables: {rel(out)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
