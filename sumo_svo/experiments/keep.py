"""`sumo-svo keep`: a finished run folder into the repository, where the sweep and the README find it.

A run folder (`runs/<group>/<name>/`) holds gigabytes of replay memory and intermediate checkpoints; what
is committed is small: the selected and the last checkpoint with their manifests, the run's config and its
two CSV logs, under `checkpoints/<name>/` (the sweep evaluates a run it finds there instead of training it
again, when the recipe is the same). With `--results DIR`, the run's evaluations (`eval-*.csv` and the
value-of-information folder `voi/`) go to `DIR/<name>/`, where docs/RESULTS.md cites them.

It never loses data: a run that a job still writes (its folder locked) or that has no selected checkpoint
is refused; a destination file that differs from the run's is refused unless `force`; every file is
written atomically (a reader sees the old or the new file). Keeping the same run twice changes nothing.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from ..checkpoint import atomic_write_bytes
from ..errors import ConfigError
from ..runs import RunLock

CHECKPOINT_FILES = ("best.pt", "best.json", "final.pt", "final.json", "config.json", "eval.csv", "train.csv")
"""What a kept run carries (those of them that the run has: a recognition run has no final.pt)."""

RESULT_PATTERNS = ("eval-*.csv", "voi/*")
"""A run's evaluations, into the results folder."""


@dataclass
class Kept:
    """What `keep_run` did: destination paths written, and those already equal to the run's."""

    name: str
    written: list[Path] = field(default_factory=list)
    unchanged: list[Path] = field(default_factory=list)


def _is_decision_run(folder: Path) -> bool:
    try:
        config = json.loads((folder / "config.json").read_text())
    except (OSError, ValueError):
        return False
    return "method" in config and "sac" in config


def _plan(folder: Path, checkpoints: Path, results: Path | None) -> list[tuple[Path, Path]]:
    pairs = [(folder / f, checkpoints / folder.name / f) for f in CHECKPOINT_FILES if (folder / f).is_file()]
    if results is not None:
        for pattern in RESULT_PATTERNS:
            pairs += [(p, results / folder.name / p.relative_to(folder)) for p in sorted(folder.glob(pattern))
                      if p.is_file() and not p.name.endswith(".tmp")]
    return pairs


def keep_run(folder: str | Path, checkpoints: str | Path = "checkpoints", results: str | Path | None = None,
             force: bool = False, unfinished: bool = False) -> Kept:
    """Copy the run in `folder` to `checkpoints/<name>/` (and its evaluations to `results/<name>/`); see the
    module docstring for what is refused."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError(f"{folder}: no such run folder")
    for needed in ("config.json", "best.pt"):
        if not (folder / needed).is_file():
            raise ConfigError(f"{folder} has no {needed}: it is not a run folder with a selected checkpoint "
                              "(train it first, or resume it with the command that started it)")
    if _is_decision_run(folder) and not (folder / "final.pt").is_file() and not unfinished:
        raise ConfigError(f"{folder} is unfinished (no final.pt): resume it with the command that started it, "
                          "or keep it as it is with --unfinished")
    lock = RunLock(folder)  # refuses while a job writes there (OutputDirLockedError names its pid)
    try:
        pairs = _plan(folder, Path(checkpoints), None if results is None else Path(results))
        kept = Kept(folder.name)
        conflicts = []
        for src, dst in pairs:
            if dst.is_file():
                if dst.read_bytes() == src.read_bytes():
                    kept.unchanged.append(dst)
                    continue
                if not force:
                    conflicts.append(dst)
        if conflicts:
            shown = ", ".join(str(p) for p in conflicts[:4]) + (f" and {len(conflicts) - 4} more" if len(conflicts) > 4 else "")
            raise ConfigError(f"keeping {folder} would replace files that differ from the run's: {shown}. Keep it "
                              "under another name (rename the run folder), or replace them with --force")
        for src, dst in pairs:
            if dst in kept.unchanged:
                continue
            dst.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(dst, src.read_bytes())
            os.utime(dst, (src.stat().st_atime, src.stat().st_mtime))
            kept.written.append(dst)
        return kept
    finally:
        lock.release()
