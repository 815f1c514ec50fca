"""Where a grid's runs stand (`sumo-svo sweep --status`, `sumo-svo reproduce --dry-run`). It only reads:
no lock is taken, no file written, so it is safe beside a sweep that is training.

For each run of the grid, in the grid's order and by the sweep's own rules (sweep.plan):
- where it comes from: its run folder under `runs`, or the committed run under `checkpoints` that the sweep
  would evaluate instead (same recipe), or neither yet;
- its state: finished (the grid's budget reached: the sweep's `train --resume --steps` has nothing to do;
  under `train = false`, the trainer's own rule, keep.unfinished), training (a live process holds its run
  lock), stopped (short of the budget and nothing holds it: the same sweep resumes it from its `latest`
  checkpoint), not started, "trained otherwise" (its folder's recipe is not the grid's: the sweep's resume
  refuses it), skipped (the grid trains nothing and the run is not finished or not there);
- its progress (decisions: a training's last episode in train.csv; a stopped run's `latest` checkpoint,
  where a resume continues), its recent training rate (decisions per second of the wall time of its last
  episodes, evaluations and checkpoint saves between them left out) and, from it, the time left;
- whether its evaluation is done: every `voi/eval-<source>.csv` the sweep would write for it, of the
  checkpoint it evaluates (SHA-256), on the grid's episode seeds, and for a network source of that network
  file (what `voi --reuse` checks besides the environment config). A network source whose file does not
  exist is not evaluated by the sweep (its note says so), so it is left out of this check too.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .grid import Grid, Run, committed_differences, missing_networks, run_sources
from .keep import read_json, unfinished
from ..metrics import read_rows
from ..runs import lock_holder

RATE_EPISODES = 20
"""Episodes of train.csv the training rate is measured over (the most recent ones)."""


@dataclass(frozen=True)
class RunStatus:
    name: str
    state: str  # "finished", "committed", "training", "stopped", "not started", "trained otherwise", "skipped"
    folder: Path | None  # what the sweep trains or evaluates: the run folder or the committed run
    step: int | None = None  # decisions trained
    budget: int | None = None
    rate: float | None = None  # decisions per second over the last RATE_EPISODES episodes
    pid: int | None = None  # the live process that holds the run folder
    evaluated: bool = False
    note: str = ""

    @property
    def pending(self) -> bool:
        """Training the sweep still has to do."""
        return self.state in ("training", "stopped", "not started")

    @property
    def hours_left(self) -> float | None:
        if not self.pending or self.budget is None or not self.rate:
            return None
        return max(self.budget - (self.step or 0), 0) / self.rate / 3600.0


def training_progress(folder: Path) -> tuple[int | None, float | None]:
    """(decisions trained by the last episode, decisions per second of recent wall time) from a run folder's
    train.csv; Nones when it has no episode yet. The rate covers the episodes that record their wall time."""
    path = folder / "train.csv"
    if not path.is_file():
        return None, None
    try:
        rows = [r for r in read_rows(path) if r.get("train_step")]
    except (OSError, ValueError):
        return None, None
    if not rows:
        return None, None
    steps = [int(float(r["train_step"])) for r in rows]
    recent = range(max(1, len(rows) - RATE_EPISODES), len(rows))
    done = wall = 0.0
    for k in recent:  # each episode's decisions over its own wall time
        w = rows[k].get("wall_s")
        if w not in (None, ""):
            done += steps[k] - steps[k - 1]
            wall += float(w)
    return steps[-1], (done / wall if wall > 0 and done > 0 else None)


def _latest_step(folder: Path) -> int | None:
    """The decision count of the checkpoint a resume continues from."""
    from ..checkpoint import latest

    path = latest(folder)
    step = read_json(path.with_suffix(".json")).get("step") if path is not None else None
    return int(step) if step is not None else None


def decisions_left(folder: Path, budget: int) -> int:
    """Decisions a `train --resume --steps budget` of `folder` still has to train: 0 once final.pt holds the
    budget, else the budget less the checkpoint a resume continues from (all of it for a run not started)."""
    if (folder / "final.pt").is_file():
        final = read_json(folder / "final.json").get("step")
        if final is not None and int(final) >= budget:
            return 0
    return max(budget - (_latest_step(folder) or 0), 0) if (folder / "config.json").exists() else budget


def evaluation_done(voi: Path, sources: list[str], checkpoint: Path, grid: Grid) -> bool:
    """Every source's eval CSV in `voi` holds the sweep's evaluation of `checkpoint` (its SHA-256 as its
    manifest records it), on episodes eval_seed .. eval_seed + episodes - 1, and a network source's CSV
    that network file's SHA-256."""
    from ..checkpoint import sha256
    from ..metrics import read_metadata
    from ..voi import slug
    from .grid import NETWORK_SOURCES

    sha = read_json(checkpoint.with_suffix(".json")).get("sha256")
    seeds = list(range(grid.eval_seed, grid.eval_seed + grid.episodes))
    for spec in sources:
        csv = voi / f"eval-{slug(spec)}.csv"
        try:
            meta, rows = read_metadata(csv), read_rows(csv)
        except (OSError, ValueError):
            return False
        if sha is None or meta.get("checkpoint_sha256") != sha:
            return False
        try:
            if [int(r["seed"]) for r in rows] != seeds:
                return False
        except (KeyError, ValueError):
            return False
        prefix, _, path = spec.partition(":")
        if prefix in NETWORK_SOURCES and meta.get("neighbour_svo_sha256") != sha256(Path(path)):
            return False
    return True


def run_status(run: Run, runs: Path, checkpoints: Path, train_config: Callable[[list[str]], Any]) -> RunStatus:
    """The state of one grid run (see the module's docstring)."""
    grid = run.grid
    folder, committed = runs / run.name, checkpoints / run.name
    sources = run_sources(run)
    absent = missing_networks(sources)
    sources = [s for s in sources if s not in absent]
    note = f"not evaluated (no such network file): {', '.join(absent)}" if absent else ""
    want = run.wanted_config(train_config)
    if not (folder / "config.json").exists():
        found = committed_differences(committed, want)
        if found is not None and not found[0]:
            return RunStatus(run.name, "committed", committed, evaluated=evaluation_done(folder / "voi", sources,
                                                                                         committed / "best.pt", grid),
                             note=note)
        if found is not None:
            note = "; ".join(x for x in (f"{committed} was trained otherwise: " + ", ".join(found[0]), note) if x)
        state = "not started" if grid.train else "skipped"
        return RunStatus(run.name, state, None, budget=grid.steps, note=note)
    step, rate = training_progress(folder)
    pid = lock_holder(folder)
    found = committed_differences(folder, want)
    # the budget differs harmlessly when the sweep trains (its resume trains on to --steps), not when it only
    # evaluates what is there (then the folder holds another run than the grid's, as plan() judges it)
    other = {k: v for k, v in found[0].items() if not (grid.train and k == "total_steps")} if found is not None else {}
    if other:
        return RunStatus(run.name, "trained otherwise", folder, step, grid.steps, rate, pid, note="; ".join(
            x for x in ("its recipe is not the grid's: " + ", ".join(f"{k}: {a} -> {b}" for k, (a, b) in other.items())
                        + (" (the sweep's resume refuses it)" if grid.train else " (the sweep skips it)"), note) if x))
    final = read_json(folder / "final.json").get("step") if (folder / "final.pt").is_file() else None
    if grid.train:  # the sweep resumes it with --steps grid.steps: finished once final.pt holds that many
        budget = grid.steps
        finished = final is not None and int(final) >= budget
    else:  # it trains nothing: a run folder counts when finished by its own budget
        budget = read_json(folder / "config.json").get("total_steps")
        finished = unfinished(folder) is None
    if finished:
        step = int(final) if final is not None else step
        state = "finished"
    elif pid is not None:
        state = "training"
    else:
        state = "stopped" if grid.train else "skipped"
        step = _latest_step(folder) if final is None else int(final)
    done = finished and evaluation_done(folder / "voi", sources, folder / "best.pt", grid)
    return RunStatus(run.name, state, folder, step, None if budget is None else int(budget), rate, pid,
                     evaluated=done, note=note)


def grid_status(grid: Grid, runs: Path, checkpoints: Path, train_config: Callable[[list[str]], Any]) -> list[RunStatus]:
    return [run_status(run, Path(runs), Path(checkpoints), train_config) for run in grid.runs()]


def _rel(path: Path | None) -> str:
    if path is None:
        return "-"
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def status_table(rows: list[RunStatus]) -> str:
    """A Markdown table of `rows`, then a line of totals: runs trained and evaluated, and the training time
    the sweep still has to do (at each run's recent rate; one without a rate yet at the mean of the others)."""
    from ..analysis.markdown import markdown_table

    cells = []
    for r in rows:
        progress = "-" if r.step is None else f"{r.step:,}" + (f" / {r.budget:,}" if r.budget else "")
        rate = "-" if r.rate is None else f"{r.rate:.1f}"
        left = "-" if r.hours_left is None else f"{r.hours_left:.1f} h"
        state = r.state + (f" (pid {r.pid})" if r.pid else "")
        where = _rel(r.folder) + (f"; {r.note}" if r.note else "")
        cells.append([r.name, state, progress, rate, left, "yes" if r.evaluated else "no", where])
    table = markdown_table(["run", "state", "decisions", "decisions/s", "left", "evaluated", "from"], cells)
    done = sum(r.state in ("finished", "committed") for r in rows)
    line = f"{done} of {len(rows)} runs trained, {sum(r.evaluated for r in rows)} evaluated"
    rates = [r.rate for r in rows if r.rate]
    pending = [r for r in rows if r.pending]
    if pending and rates:
        mean = sum(rates) / len(rates)
        guessed = [r for r in pending if not r.rate]
        left = sum(r.hours_left or 0.0 for r in pending) + sum(
            max((r.budget or 0) - (r.step or 0), 0) / mean / 3600.0 for r in guessed)
        line += (f"; about {left:.1f} h of training left, summed over the {len(pending)} runs still to train "
                 f"(one at a time; {len(guessed)} without a rate of their own counted at {mean:.1f} decisions/s)")
    return table + "\n\n" + line
