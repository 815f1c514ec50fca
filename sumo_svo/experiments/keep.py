"""`sumo-svo keep`: a finished run folder into the repository, where the sweep and the README find it.

A run folder (`runs/<group>/<name>/`) holds gigabytes of replay memory and intermediate checkpoints; what
is committed is small: the selected and the last checkpoint with their manifests, the run's config and its
two CSV logs, under `checkpoints/<name>/` (the sweep evaluates a run it finds there instead of training it
again, when the recipe is the same). With `--results DIR`, the run's evaluations (`eval-*.csv` and the
value-of-information folder `voi/`) go to `DIR/<name>/`, where docs/RESULTS.md cites them. A folder where
the sweep only evaluated a committed run (no config.json, a `voi/` of `checkpoints/<name>/best.pt`, by its
SHA-256) keeps just those evaluations.

It never loses data and never mixes two runs:
- refused: a run that a live process holds (its run lock: a training resuming there; the lock is only
  looked at, never taken or removed), a folder without `config.json` and `best.pt`, an unfinished run (a
  decision run without `final.pt`; a recognition run short of its budget and not stopped early), and with
  `--results`, a `voi/` folder whose report is older than its CSVs (an evaluation under way or cut off);
- a new destination folder is written whole beside its place and renamed into it; an existing one that
  holds the same run (every common file equal) only gains the files it lacks; one whose files differ is
  refused unless `force`, which replaces the folder whole (the old one is moved aside, then removed), so
  no folder ever holds files of two runs. Keeping the same run twice changes nothing.
"""
from __future__ import annotations

import filecmp
import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ConfigError, OutputDirLockedError
from ..metrics import read_rows
from ..runs import lock_holder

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


def read_json(path: Path) -> dict:
    """A JSON file (a checkpoint's manifest, a run's config) as a dict; {} when it is missing or unreadable."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


def unfinished(folder: Path) -> str | None:
    """Why the run in `folder` is not finished, or None when it is."""
    from ..recognition.load import RECOG_KIND

    if read_json(folder / "best.json").get("kind") == RECOG_KIND:  # its train.csv: a row per validation
        config = read_json(folder / "config.json")
        budget, patience = int(config.get("updates", 0)), int(config.get("patience", 0))
        if not (folder / "train.csv").is_file():
            return "a recognition run with no train.csv"
        rows = read_rows(folder / "train.csv")
        done = int(rows[-1]["updates"]) if rows else 0
        best, since_best = float("inf"), 0
        for r in rows:  # the trainer's own rule (recognition/train.py): only a strictly lower error is a new best
            if float(r["val_mae"]) < best:
                best, since_best = float(r["val_mae"]), 0
            else:
                since_best += 1
        if done >= budget or 0 < patience <= since_best:  # the budget reached, or stopped early
            return None
        return f"a recognition run at {done} of its {budget} updates, not stopped early"
    if not (folder / "final.pt").is_file():
        return "a decision run without final.pt"
    budget, step = read_json(folder / "config.json").get("total_steps"), read_json(folder / "final.json").get("step")
    if budget is not None and step is not None and int(step) < int(budget):  # resumed with a larger budget since
        return f"a decision run whose final.pt is at {step} of its {budget} decisions"
    return None


def _plan(folder: Path, checkpoints: Path, results: Path | None) -> list[tuple[Path, Path, Path]]:
    """(source file, destination folder, path inside it) of everything to keep."""
    name = folder.name
    pairs = [(folder / f, checkpoints / name, Path(f)) for f in CHECKPOINT_FILES if (folder / f).is_file()]
    if results is not None:
        voi = folder / "voi"
        if voi.is_dir():
            report = voi / "voi.md"
            csvs = sorted(voi.glob("*.csv"))
            if csvs and (not report.is_file() or any(p.stat().st_mtime_ns > report.stat().st_mtime_ns for p in csvs)):
                raise ConfigError(f"{voi}: its report voi.md is missing or older than its CSVs, so an evaluation is under "
                                  "way or was cut off; let it finish (the sweep's command resumes it), then keep the run")
        for pattern in RESULT_PATTERNS:
            pairs += [(p, results / name, p.relative_to(folder)) for p in sorted(folder.glob(pattern))
                      if p.is_file() and not p.name.endswith(".tmp")]
    return pairs


def _copy(src: Path, dst: Path) -> None:
    """Copy a file with its times, flushed to disk before it is renamed into place."""
    shutil.copy2(src, dst)
    with open(dst, "rb+") as fh:
        os.fsync(fh.fileno())


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()


def _leftovers(dest: Path) -> tuple[Path, Path]:
    """The staging and the moved-aside paths of `dest`, after undoing what an earlier, cut-off keep left: a
    folder moved aside and not replaced goes back in place; a staged copy and a replaced folder are removed."""
    stage, aside = dest.parent / f".{dest.name}.keep-tmp", dest.parent / f".{dest.name}.keep-old"
    if aside.exists() and not dest.exists():
        aside.rename(dest)
    for path in (stage, aside):
        _remove(path)
    return stage, aside


def _write_whole(dest: Path, files: list[tuple[Path, Path]]) -> None:
    """Write `files` ((source, path inside dest)) as a new folder `dest`: staged beside it, then renamed in;
    an existing `dest` is moved aside first and removed last."""
    stage, aside = _leftovers(dest)
    for src, rel in files:
        (stage / rel).parent.mkdir(parents=True, exist_ok=True)
        _copy(src, stage / rel)
    if dest.exists():
        dest.rename(aside)
    stage.rename(dest)
    _remove(aside)


def _add_missing(dest: Path, files: list[tuple[Path, Path]]) -> None:
    """Add files a folder that holds the same run lacks, each written beside its place and renamed in."""
    for src, rel in files:
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.parent / f".{target.name}.keep-tmp"
        _copy(src, tmp)
        tmp.replace(target)


def _check_evaluates(folder: Path, committed: Path) -> None:
    """A folder where the sweep evaluated a committed run holds that run's evaluations only if every eval CSV
    names the committed best.pt's SHA-256; refuse it otherwise (the checkpoint was replaced since)."""
    from ..metrics import read_metadata

    sha = read_json(committed / "best.json").get("sha256")
    for csv in sorted([*folder.glob("voi/eval-*.csv"), *folder.glob("eval-*.csv")]):
        if read_metadata(csv).get("checkpoint_sha256") != sha:
            raise ConfigError(f"{csv} is not an evaluation of the committed {committed / 'best.pt'} (another SHA-256): "
                              "evaluate it again (the sweep's command does), then keep its evaluations")


def keep_run(folder: str | Path, checkpoints: str | Path = "checkpoints", results: str | Path | None = None,
             force: bool = False, allow_unfinished: bool = False) -> Kept:
    """Copy the run in `folder` to `checkpoints/<name>/` (and its evaluations to `results/<name>/`); see the
    module docstring for what is refused."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError(f"{folder}: no such run folder")
    pid = lock_holder(folder)
    if pid is not None:
        raise OutputDirLockedError(f"{folder} is held by the live process {pid} (a job writing there): wait for it to "
                                   "end, or stop it (it saves a checkpoint), then keep the run")
    committed = Path(checkpoints) / folder.name
    if not (folder / "config.json").is_file() and results is not None and (committed / "best.pt").is_file() \
            and (folder / "voi").is_dir():
        _check_evaluates(folder, committed)  # a sweep's evaluation folder of a committed run: its CSVs only
    else:
        for needed in ("config.json", "best.pt"):
            if not (folder / needed).is_file():
                raise ConfigError(f"{folder} has no {needed}: it is not a run folder with a selected checkpoint "
                                  "(train it first, or resume it with the command that started it)")
        why = unfinished(folder)
        if why and not allow_unfinished:
            raise ConfigError(f"{folder} is unfinished ({why}): resume it with the command that started it, or keep "
                              "it as it is with --unfinished")
    kept = Kept(folder.name)
    by_dest: dict[Path, list[tuple[Path, Path]]] = {}
    for src, dest, rel in _plan(folder, Path(checkpoints), None if results is None else Path(results)):
        by_dest.setdefault(dest, []).append((src, rel))
    conflicts, work = [], []
    for dest, files in by_dest.items():
        _leftovers(dest)
        if not dest.exists():
            work.append((dest, files, "whole", []))
            continue
        if not dest.is_dir():
            conflicts.append(dest)
            work.append((dest, files, "whole", []))
            continue
        same = [(s, r) for s, r in files if (dest / r).is_file() and filecmp.cmp(s, dest / r, shallow=False)]
        differ = [dest / r for s, r in files if (dest / r).exists() and (s, r) not in same]
        if not same and any(dest.iterdir()):  # a folder that shares no file with this run is another's
            differ = differ or [dest]
        conflicts += differ
        work.append((dest, files, "whole" if differ else "add", same))  # whole: replaced (with force)
    if conflicts and not force:
        shown = ", ".join(str(p) for p in conflicts[:4]) + (f" and {len(conflicts) - 4} more" if len(conflicts) > 4 else "")
        raise ConfigError(f"keeping {folder} would replace files that differ from the run's: {shown}. Keep it under "
                          "another name (rename the run folder), or replace the kept folder whole with --force")
    if conflicts:  # forced: every destination is written anew, so none keeps files of another run
        work = [(dest, files, "whole", []) for dest, files, _, _ in work]
    for dest, files, how, same in work:
        dest.parent.mkdir(parents=True, exist_ok=True)
        if how == "whole":
            _write_whole(dest, files)
            kept.written += [dest / r for _, r in files]
        else:
            missing = [(s, r) for s, r in files if (s, r) not in same]
            _add_missing(dest, missing)
            kept.written += [dest / r for _, r in missing]
            kept.unchanged += [dest / r for _, r in same]
    if lock_holder(folder) is not None:  # a job started there while we copied: say so rather than trust the copy
        raise OutputDirLockedError(f"{folder}: a job started writing there while it was being kept; keep it again "
                                   "when that job has ended")
    return kept
