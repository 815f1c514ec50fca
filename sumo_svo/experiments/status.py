"""Where a grid's runs stand (`sumo-svo sweep --status`, `sumo-svo reproduce --dry-run`). It only reads:
no lock is taken, no file written, so it is safe beside a sweep that is training.

For each run of the grid, in the sweep's own order and by its own rules (sweep.plan):
- where it comes from: its run folder under `runs`, or the committed run under `checkpoints` that the sweep
  would evaluate instead (same recipe), or neither yet;
- its state: finished (keep.unfinished, the trainer's own rule), training (a live process holds its run
  lock), stopped (a folder short of its budget that nothing holds: the same sweep resumes it), not started;
- its progress (the last episode's decision count in train.csv against the budget), the recent training
  rate (decisions per second of wall time over its last episodes) and, from it, the time left;
- whether its evaluation is there: every `voi/eval-<source>.csv` the sweep writes for it.
"""
from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .grid import Grid, Run, committed_differences, run_sources
from .keep import unfinished
from ..metrics import read_rows
from ..runs import lock_holder

RATE_EPISODES = 20
"""Episodes of train.csv the training rate is measured over (the most recent ones)."""


@dataclass(frozen=True)
class RunStatus:
    name: str
    state: str  # "finished", "committed", "training", "stopped", "not started"
    folder: Path | None  # what the sweep trains or evaluates: the run folder or the committed run
    step: int | None = None  # decisions trained (train.csv's last episode)
    budget: int | None = None
    rate: float | None = None  # decisions per second over the last RATE_EPISODES episodes
    pid: int | None = None  # the live process that holds the run folder
    evaluated: bool = False
    note: str = ""

    @property
    def hours_left(self) -> float | None:
        if self.step is None or self.budget is None or not self.rate or self.state not in ("training", "stopped"):
            return None
        return max(self.budget - self.step, 0) / self.rate / 3600.0


def training_progress(folder: Path) -> tuple[int | None, float | None]:
    """(decisions trained, decisions per second of recent wall time) from a run folder's train.csv; Nones
    when it has no episode yet."""
    path = folder / "train.csv"
    if not path.is_file():
        return None, None
    try:
        rows = [r for r in read_rows(path) if r.get("train_step")]
    except (OSError, ValueError):
        return None, None
    if not rows:
        return None, None
    step = int(float(rows[-1]["train_step"]))
    recent = rows[-(RATE_EPISODES + 1):]
    rate = None
    if len(recent) >= 2:
        wall = sum(float(r.get("wall_s") or 0.0) for r in recent[1:])
        done = step - int(float(recent[0]["train_step"]))
        rate = done / wall if wall > 0 and done > 0 else None
    return step, rate


def _budget(folder: Path) -> int | None:
    try:
        return int(json.loads((folder / "config.json").read_text())["total_steps"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def run_status(run: Run, runs: Path, checkpoints: Path, train_config: Callable[[list[str]], Any]) -> RunStatus:
    """The state of one grid run (see the module's docstring)."""
    from ..voi import slug

    folder, committed = runs / run.name, checkpoints / run.name
    evals = [folder / "voi" / f"eval-{slug(s)}.csv" for s in run_sources(run)]
    evaluated = all(p.is_file() for p in evals)
    if not (folder / "config.json").exists():
        found = committed_differences(committed, run.wanted_config(train_config))
        if found is not None and not found[0]:
            return RunStatus(run.name, "committed", committed, evaluated=evaluated)
        note = "" if found is None else f"{committed} was trained otherwise: " + ", ".join(found[0])
        return RunStatus(run.name, "not started", None, budget=run.grid.steps, note=note)
    step, rate = training_progress(folder)
    pid = lock_holder(folder)
    why = unfinished(folder)
    if why is None:  # the trained budget, not the last episode's end
        try:
            step = int(json.loads((folder / "final.json").read_text())["step"])
        except (OSError, ValueError, KeyError, TypeError):
            pass
    if why is None and pid is None:
        state = "finished"
    else:
        state = "training" if pid is not None else "stopped"
    return RunStatus(run.name, state, folder, step, _budget(folder), rate, pid,
                     evaluated=evaluated and state == "finished")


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
    """A Markdown table of `rows`, then a line of totals: runs finished, the time left of the unfinished
    ones (at each one's recent rate; a run not started counts at the mean rate of the others)."""
    from ..analysis.markdown import markdown_table

    cells = []
    for r in rows:
        progress = "-" if r.step is None else f"{r.step:,}" + (f" / {r.budget:,}" if r.budget else "")
        rate = "-" if r.rate is None else f"{r.rate:.1f}"
        left = "-" if r.hours_left is None else f"{r.hours_left:.1f} h"
        state = r.state + (f" (pid {r.pid})" if r.pid else "")
        cells.append([r.name, state, progress, rate, left, "yes" if r.evaluated else "no", _rel(r.folder)
                      + (f"; {r.note}" if r.note else "")])
    table = markdown_table(["run", "state", "decisions", "decisions/s", "left", "evaluated", "from"], cells)
    done = sum(r.state in ("finished", "committed") for r in rows)
    rates = [r.rate for r in rows if r.rate]
    left = sum(r.hours_left or 0.0 for r in rows)
    unstarted = [r for r in rows if r.state == "not started"]
    line = f"{done} of {len(rows)} runs trained, {sum(r.evaluated for r in rows)} evaluated"
    if rates:
        mean = sum(rates) / len(rates)
        left += sum((r.budget or 0) / mean / 3600.0 for r in unstarted)
        line += (f"; about {left:.1f} h of training left at the runs' recent rates (one run at a time; "
                 f"{len(unstarted)} not started counted at {mean:.1f} decisions/s)")
    return table + "\n\n" + line
