"""Train and evaluate a run grid on a pool (`sumo-svo sweep`), resuming whatever was started before.

- Run folders: <runs>/<run name> (grid.py). A folder with a config.json is resumed (`sumo-svo train
  --resume`: nothing to do when it is complete). A run missing there whose folder is committed under
  <checkpoints>/ (best.pt, config.json) is evaluated from there instead of trained again, but only when
  it was trained with this recipe: the same learned config and budget (grid.committed_differences;
  bookkeeping differences such as eval_episodes are printed and noted under the tables).
- Every training is one pool task in a process of its own (one SUMO each), with one torch thread when
  several run at a time; a run's evaluation is queued as soon as its training ends, so an interrupted
  sitting keeps every finished run's numbers. The trainings with decisions left start first: those a
  stopped sitting left part-way, the fewest decisions left first, then those not started, in the grid's
  order; then the minutes-long evaluations of finished and committed runs, which fill the workers the
  trainings leave free. Finishing what was begun first: a campaign of several sittings then has whole
  runs (to keep, evaluate and read) after each one, and never more runs part-way (each with a replay
  memory of about 2 GB on disk) than workers; with one budget for every training the order changes the
  sweep's end by at most the part a stopped run had left (an earlier rule, most decisions left first,
  put every stopped run last, so a sweep resumed with one worker began a fresh run instead). A failed task is
  retried once, then reported by name with its log, and stops nothing else; a training stopped by Ctrl-C
  with a checkpoint is reported as stopped (the same command resumes it).
- Evaluation: `sumo-svo voi --reuse` of best.pt on `episodes` episodes from `eval_seed` (the same seeds
  for every run: paired) with the method's own training source (TrueSVO: `true` and `noise`, its value
  of information), into <run>/voi/; the task sends the CSVs' text back and <run>/eval-<episodes>.csv is
  written from that of the method's own source.
- Tables (<runs>/seeds-[<grid file's stem>-]<scenario><svo tag>[-<recipe>].md, written atomically): the over-seeds table of
  the methods against the reference, and `true` against `noise` for the methods trained with true SVOs.

Exit status: 0 when everything finished, 1 when a task failed or a table could not be made, 130 when
nothing failed but a training was stopped (resumable).
"""
from __future__ import annotations

import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .grid import Grid, Run, committed_differences, missing_networks, run_sources, svo_tag
from .keep import unfinished
from .status import decisions_left
from ..pool import Outcome, Pool, Task, TaskStopped

STOPPED = 130
"""`sumo-svo train`'s exit status when it stopped on SIGINT/SIGTERM after saving a checkpoint."""


def _say(text: str) -> None:
    print(f"[sweep] {text}", flush=True)


@dataclass(frozen=True)
class Commands:
    """The CLI entry points a sweep drives, handed over by the CLI (this layer sits below it)."""

    main: Callable[[list[str]], int]
    """`sumo_svo.cli.main`: run in the workers (a module-level function, pickled by reference)."""
    train_config: Callable[[list[str]], Any]
    """A `sumo-svo train ...` argv -> the TrainConfig that command trains (for the reuse check)."""


def _cli(main: Callable[[list[str]], int], argv: list[str], cwd: str) -> int:
    if not os.path.isdir(cwd):
        raise ConfigError(f"this worker has no folder {cwd}: on a cluster, the checkout and the run folders must "
                          "be on a file system every node sees at the same path")
    os.chdir(cwd)
    print("$ sumo-svo " + " ".join(argv), flush=True)
    return main(argv)


def train_task(main: Callable[[list[str]], int], argv: list[str], cwd: str) -> None:
    """Pool task: `sumo-svo train ...` in this worker process."""
    rc = _cli(main, argv, cwd)
    if rc == STOPPED:
        raise TaskStopped("stopped with a checkpoint (exit 130); the same command resumes it")
    if rc != 0:
        raise RuntimeError(f"sumo-svo train exited with status {rc}")


def evaluate_task(main: Callable[[list[str]], int], argv: list[str], cwd: str, out: str,
                  files: list[str]) -> dict[str, str]:
    """Pool task: `sumo-svo voi ...` in this worker; returns {file name: CSV text} of `files` in `out`."""
    rc = _cli(main, argv, cwd)
    if rc != 0:
        raise RuntimeError(f"sumo-svo voi exited with status {rc}")
    return {name: (Path(out) / name).read_text(encoding="utf-8") for name in files}


@dataclass
class Plan:
    """What the sweep will do: the first tasks, the evaluation that follows each training, notes."""

    tasks: list[Task]
    follow_ups: dict[str, list[Task]]
    evaluations: dict[str, tuple[Run, Path]]  # task name -> (run, where eval-<episodes>.csv goes)
    notes: list[tuple[str, str]]  # (table group, note)
    skipped: list[str]  # runs neither present nor trained (grid.train false)


def _rel(path: Path, base: Path | None = None) -> str:
    """`path` relative to `base` (default the current folder) when inside it, else as given."""
    try:
        return str(path.resolve().relative_to((base or Path.cwd()).resolve()))
    except ValueError:
        return str(path)


def plan(grid: Grid, commands: Commands, runs: Path, checkpoints: Path, workers: int, resamples: int,
         reuse_from: Path | None = None) -> Plan:
    """The tasks of a sweep, with the reuse rules applied (see the module's docstring). `reuse_from`: a folder
    of kept evaluations (docs/results/stage1: <run>/voi/), which each evaluation takes where they hold exactly it
    (`sumo-svo voi --reuse-from`)."""
    from ..voi import slug

    runs, checkpoints = runs.resolve(), checkpoints.resolve()
    cwd = os.getcwd()
    threads = 1 if workers > 1 else None
    tasks, follow_ups, evaluations, notes, skipped = [], {}, {}, [], []
    for run in grid.runs():
        folder, committed = runs / run.name, checkpoints / run.name
        source = folder
        if not (folder / "config.json").exists():
            found = committed_differences(committed, run.wanted_config(commands.train_config))
            if found is not None and not found[0]:
                source = committed
                if found[1]:
                    notes.append((run.group, f"{run.name}: evaluated from {_rel(committed)} (selected with "
                                  + ", ".join(f"{k}={a}" for k, (a, _) in found[1].items()) + ")"))
                _say(f"{run.name}: using the committed {_rel(committed)}")
            elif found is not None:
                _say(f"{run.name}: {_rel(committed)} was trained otherwise ("
                     + ", ".join(f"{k}: {a} -> {b}" for k, (a, b) in found[0].items()) + f"); training into {_rel(folder)}")
        if source is folder and not grid.train and (folder / "config.json").exists():
            # the grid trains nothing: its own run folder is evaluated only if finished, with the grid's recipe
            why = unfinished(folder)
            found = committed_differences(folder, run.wanted_config(commands.train_config))
            if why is None and found is not None and found[0]:
                why = "trained otherwise: " + ", ".join(f"{k}: {a} -> {b}" for k, (a, b) in found[0].items())
            if why is not None:
                notes.append((run.group, f"{run.name}: not evaluated, {_rel(folder)} is {why} (the grid trains "
                                         "nothing: resume or retrain it with the grid's train = true)"))
                _say(f"{run.name}: skipped ({why})")
                skipped.append(run.name)
                continue
        if source is folder and not grid.train and not (folder / "config.json").exists():
            notes.append((run.group, f"{run.name}: not trained (no run folder, no committed run of this recipe; "
                                     "train it with the grid's train = true, e.g. `make reproduce TRAIN=1`)"))
            _say(f"{run.name}: skipped (nothing to evaluate, and the grid trains nothing)")
            skipped.append(run.name)
            continue
        sources = run_sources(run)
        absent = missing_networks(sources)
        if absent:  # the other sources are still evaluated; the missing network's row waits for it
            sources = [s for s in sources if s not in absent]
            notes.append((run.group, f"{run.name}: {', '.join(absent)} not evaluated: no such network file (train it "
                                     f"with `make recog-{Path(run.scenario).name} SEED={run.seed}` (VARIANTS= the "
                                     "variants it lacks) and keep it there with `sumo-svo keep`)"))
            _say(f"{run.name}: not evaluating {', '.join(absent)} (no such network file)")
        voi = folder / "voi"
        # --svo only when the grid names one: under the default (random) a method whose own SVO distribution is
        # part of it (copo-fixed) is evaluated under that distribution (cli._default_svo), the others on random.
        svo = ["--svo", grid.svo] if grid.svo != "random" else []
        argv = ["voi", "--checkpoint", str(source / "best.pt"), "--scenario", run.scenario, *svo,
                "--episodes", str(grid.episodes), "--agents", str(grid.agents), "--seed", str(grid.eval_seed),
                "--sources", *sources, "--reuse", "--out", str(voi), "--quiet", "--resamples", str(resamples)]
        if reuse_from is not None and (Path(reuse_from) / run.name / "voi").is_dir():
            argv += ["--reuse-from", str((Path(reuse_from) / run.name / "voi").resolve())]
        # The recipe's environment settings hold for its evaluation too (the spawn layout, density, horizon, ...).
        argv += [x for s in run.sets if s.startswith("env.") for x in ("--set", s[len("env."):])]
        log = str(runs / f"{run.name}.log")
        evaluation = Task(f"{run.name} evaluation", evaluate_task, (commands.main, argv, cwd, str(voi), [f"eval-{slug(s)}.csv" for s in sources]),
                          log=log)
        evaluations[evaluation.name] = (run, folder / f"eval-{grid.episodes}.csv")
        if source is folder and grid.train:  # resumes it (nothing to do when it is complete)
            training = Task(f"{run.name} training", train_task, (commands.main, run.train_argv(folder, threads), cwd), log=log)
            left = decisions_left(folder, grid.steps)
            # started part-way: fewest left first; not started: the grid's order; nothing left: with the evaluations
            tasks.append(((0, left) if 0 < left < grid.steps else (1, 0) if left else (2, 0), training))
            follow_ups[training.name] = [evaluation]
        else:
            tasks.append(((2, 0), evaluation))
    tasks.sort(key=lambda t: t[0])  # stable: ties in the grid's order
    return Plan([t for _, t in tasks], follow_ups, evaluations, notes, skipped)


def run_sweep(grid: Grid, commands: Commands, pool: Pool, runs: str | Path = "runs",
              checkpoints: str | Path = "checkpoints", resamples: int = 10_000, reuse_from: str | Path | None = None) -> int:
    """Train and evaluate every run of `grid` on `pool`, then write the tables; returns the exit status.
    `reuse_from`: kept evaluations the evaluations may take (plan)."""
    from ..checkpoint import atomic_write_bytes

    grid = grid.validate()
    runs, checkpoints = Path(runs), Path(checkpoints)
    runs.mkdir(parents=True, exist_ok=True)
    p = plan(grid, commands, runs, checkpoints, pool.workers, resamples, Path(reuse_from) if reuse_from else None)
    _say(f"{len(grid.runs())} runs, {len(p.tasks)} task(s) to start on {pool.workers} worker(s) ({type(pool).__name__})")
    failed, stopped = [], []

    def then(outcome: Outcome) -> list[Task]:
        return p.follow_ups.get(outcome.task.name, [])

    for outcome in pool.run(p.tasks, then):
        name, log = outcome.task.name, outcome.task.log
        if outcome.status == "stopped":
            _say(f"{name}: stopped ({outcome.error}); see {log}")
            stopped.append(name)
            continue
        if not outcome.ok:
            last = outcome.error.strip().splitlines()[-1] if outcome.error.strip() else "no message"
            _say(f"{name}: FAILED after {outcome.attempts} tries ({last}); see {log}")
            failed.append(name)
            continue
        if name in p.evaluations:
            run, dst = p.evaluations[name]
            first = next(iter(outcome.value))  # the method's own training source comes first
            data = outcome.value[first].encode("utf-8")
            if not (dst.is_file() and dst.read_bytes() == data):  # a reused evaluation leaves its copy as it was
                atomic_write_bytes(dst, data)
        _say(f"{name}: done")

    status = tables(grid, runs, p.notes, resamples, p.skipped)
    if failed:
        _say(f"{len(failed)} task(s) failed: {', '.join(failed)}")
        return 1
    if stopped:
        _say(f"{len(stopped)} task(s) stopped: {', '.join(stopped)}; run the same command again to resume")
        return STOPPED
    return status


def tables(grid: Grid, runs: Path, notes: list[tuple[str, str]], resamples: int, skipped: list[str] = ()) -> int:
    """The over-seeds tables of each scenario and recipe, of the methods none of whose runs was `skipped`;
    1 when one could not be made."""
    from ..analysis.seeds import runner_tables
    from ..checkpoint import atomic_write_bytes

    status = 0
    for scenario in grid.scenarios:
        for recipe in grid.recipes:
            run0 = Run(scenario, grid.methods[0], grid.seeds[0], recipe, grid)
            tag = svo_tag(grid.svo) + ("" if recipe == "default" else f"-{recipe}")
            methods = [m for m in grid.methods
                       if not any(Run(scenario, m, seed, recipe, grid).name in skipped for seed in grid.seeds)]
            if not methods:
                continue
            reference = grid.reference if grid.reference in methods else None
            try:
                text = runner_tables(runs, Path(scenario).name, methods, grid.seeds, tag=tag, episodes=grid.episodes,
                                     reference=reference, resamples=resamples)
            except ConfigError as exc:
                print(f"[sweep] no table for {run0.group}: {exc}", file=sys.stderr, flush=True)
                status = 1
                continue
            mine = [n for group, n in notes if group == run0.group]
            text += ("\n\n" + "\n".join(f"- {n}" for n in mine) if mine else "") + "\n"
            out = runs / (f"seeds-{grid.name}-{run0.group}.md" if grid.name else f"seeds-{run0.group}.md")
            atomic_write_bytes(out, text.encode("utf-8"))
            print(text, flush=True)
            _say(f"tables: {_rel(out)}")
    return status
