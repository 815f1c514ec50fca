"""Per-episode CSV files: a fixed, declared set of columns, one row written and flushed per episode.

The first line is a `#` comment holding the run's metadata as JSON (package version, git commit,
config, seed, ...); read the files with `pandas.read_csv(path, comment="#")`. On resume, a
half-written last line (a crash mid-write) is dropped and logged, and appends continue.
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from .version import __version__
from .errors import WriteFailedError

EPISODE_COLUMNS = [
    "episode", "scenario", "policy", "seed", "n_agents", "svo_setting", "neighbour_svo",
    "success", "arrived", "crash", "collision", "offroad", "offroute", "wrong_lane", "removed_by_sumo",
    "speed", "steps", "recog_error", "wall_s",
]
"""Rollout/eval rows. Rates are percentages of the episode's agents; speed is the mean normalised speed (%);
`neighbour_svo` the SVO source of the neighbour slots (svo_sources.py; "n/a" for scripted policies);
`recog_error` the episode's recognition error (mean over steps of the mean |phi_hat - phi| over the valid
(agent, neighbour) pairs of the step), empty unless the source estimates SVOs (recog:PATH)."""

STEP_COLUMNS = ["episode", "seed", "n_agents", "step", "recog_error", "pairs"]
"""One row per episode and decision step of a recognition source: the step's mean |phi_hat - phi| over its
`pairs` valid (agent, neighbour) pairs (the data of the error-vs-time curves)."""

AGENT_COLUMNS = [
    "episode", "seed", "agent", "svo", "route", "success", "arrived",
    "collision_step", "offroad_step", "offroute_step", "wrong_lane_step", "arrived_step", "removed_by_sumo_step",
    "speed", "steps", "conflict", "conflict_step",
]
"""One row per agent and episode; *_step is the decision step of the event, -1 when it did not happen;
`conflict` the conflict point the agent's route contests (conflicts.py; empty if none), `conflict_step`
the step it passed it."""


def recognition_errors(estimates: np.ndarray, svo: np.ndarray, who: np.ndarray, slots: np.ndarray) -> np.ndarray:
    """The recognition error of every (observer, neighbour slot) pair: |phi_hat - phi|, NaN where the slot
    holds no learned agent. estimates (n, V) phi_hat per observer row and slot; svo (N,) the true SVOs of
    all agents; who (n, V) the agent index behind each slot (-1 for none or background); slots (n, V) bool,
    the valid pairs. The step's error as the paper defines it is the mean over the valid pairs
    (`errors[slots].mean()`); an episode's, the mean of its per-step means."""
    truth = svo[np.where(slots, who, 0)]
    return np.where(slots, np.abs(estimates - truth), np.nan)


def best_key(success: float, speed: float, min_speed: float) -> tuple[bool, float]:
    """The order best.pt follows (TrainConfig.best_min_speed): fast enough first, then success; the
    first of equal evaluations stays. Here, below the trainer, so that tables can replay the choice."""
    return speed >= min_speed, success


class MetricsWriteError(WriteFailedError):
    """A metrics row could not be written (disk full, read-only, ...), or a file cannot be appended to."""

    def __init__(self, message: str, path: Path, needed_bytes: int | None = None, cause: BaseException | None = None):
        self.message = message
        if cause is not None:
            super().__init__(path, needed_bytes, cause)
        else:
            OSError.__init__(self, f"{message}: {path}")
            self.path, self.needed_bytes, self.cause = path, needed_bytes, None

    def __reduce__(self):
        return (type(self), (self.message, self.path, self.needed_bytes, self.cause))


def git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                             cwd=Path(__file__).resolve().parent, timeout=5)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo): one install rounds differently on another CPU (docs/RESULTS.md,
    "Same seed, another machine"), so outputs, checkpoints and datasets record it."""
    try:
        with open("/proc/cpuinfo") as fh:
            return next((line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")), "unknown")
    except OSError:
        import platform

        return platform.processor() or "unknown"


def run_metadata(**extra) -> dict:
    """What every output file records about the run that wrote it: the package, commit and Python, the CPU,
    and ATEN_CPU_CAPABILITY where it is set (torch's kernels; docs/RESULTS.md, "Same seed, another machine")."""
    meta = {"sumo_svo": __version__, "commit": git_commit(), "python": sys.version.split()[0], "cpu": cpu_model()}
    if os.environ.get("ATEN_CPU_CAPABILITY"):
        meta["aten_cpu_capability"] = os.environ["ATEN_CPU_CAPABILITY"]
    return {**meta, **extra}


def drop_partial_line(path: str | os.PathLike) -> bool:
    """Truncate a last line without its newline (an interrupted write). Returns True if one was dropped."""
    with open(path, "rb+") as fh:
        data = fh.read()
        if not data or data.endswith(b"\n"):
            return False
        cut = data.rfind(b"\n") + 1
        fh.truncate(cut)
    print(f"[sumo-svo] {path}: dropped a half-written last line", file=sys.stderr)
    return True


class CsvLog:
    """Append-only CSV with a metadata comment line and a header; every row is flushed at once."""

    def __init__(self, path: str | os.PathLike, columns: list[str], metadata: dict, resume: bool = False):
        self.path = Path(path)
        self.columns = list(columns)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if resume and self.path.exists() and self.path.stat().st_size > 0:
            self.dropped_partial = drop_partial_line(self.path)
            self._migrate_header()
            self._fh = open(self.path, "a", newline="", encoding="utf-8")
        else:
            self.dropped_partial = False
            self._fh = open(self.path, "w", newline="", encoding="utf-8")
            self._fh.write("# " + json.dumps(metadata, sort_keys=True, default=str) + "\n")
            self._write_line(self.columns)
        self._closed = False

    def _migrate_header(self) -> None:
        """A file written before columns were added: rewrite it (atomically) under today's header, the new
        columns empty in the old rows. Columns that no longer exist are refused rather than dropped."""
        with open(self.path, newline="", encoding="utf-8") as fh:
            lines = fh.readlines()
        comments = [ln for ln in lines if ln.startswith("#")]
        body = [ln for ln in lines if not ln.startswith("#")]
        if not body:
            return
        header = next(csv.reader([body[0]]))
        if header == self.columns:
            return
        gone = [c for c in header if c not in self.columns]
        if gone:
            raise MetricsWriteError(f"cannot append: the file has columns {gone} that this version does not write "
                                    "(move the file away or resume with the version that wrote it)", self.path)
        out = io.StringIO()
        writer = csv.writer(out)
        writer.writerow(self.columns)
        for row in csv.DictReader(body):
            writer.writerow([row.get(c, "") for c in self.columns])
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text("".join(comments) + out.getvalue(), encoding="utf-8")
        os.replace(tmp, self.path)
        print(f"[sumo-svo] {self.path}: added columns {[c for c in self.columns if c not in header]}", file=sys.stderr)

    def _write_line(self, values: list) -> None:
        """One write per row; a row that fails half-way is cut off again, so the file always ends with a
        complete row (a reader never takes a torn row for data)."""
        buf = io.StringIO()
        csv.writer(buf).writerow(values)
        data = buf.getvalue()
        start = None
        try:
            self._fh.flush()
            start = self._fh.tell()
            self._fh.write(data)
            self._fh.flush()
            os.fsync(self._fh.fileno())
        except OSError as exc:
            self._cut_back(start)
            raise MetricsWriteError("", self.path, len(data.encode()), exc) from None

    def _cut_back(self, size: int | None) -> None:
        try:
            self._fh.close()
        except OSError:
            pass  # the buffered part of the failed row could not be flushed either: dropped
        self._closed = True
        if size is None:
            return
        try:
            with open(self.path, "rb+") as fh:
                fh.truncate(size)
        except OSError:
            pass

    def write(self, row: dict) -> None:
        """Write one row; missing columns are an error, floats are rounded to 6 significant digits."""
        if self._closed:
            raise MetricsWriteError("cannot write: the file was closed after a failed write", self.path)
        missing = [c for c in self.columns if c not in row]
        if missing:
            raise KeyError(f"metrics row lacks columns {missing}")
        values = []
        for c in self.columns:
            v = row[c]
            if isinstance(v, float):
                v = "" if math.isnan(v) else float(f"{v:.6g}")
            values.append(v)
        self._write_line(values)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            try:
                self._fh.close()
            except OSError as exc:
                raise MetricsWriteError("", self.path, None, exc) from None

    def __enter__(self) -> "CsvLog":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_rows(path: str | os.PathLike) -> list[dict]:
    """Rows of a metrics CSV as dicts of strings (skipping the metadata comment)."""
    with open(path, newline="", encoding="utf-8") as fh:
        lines = [line for line in fh if not line.startswith("#")]
    return list(csv.DictReader(lines))


def read_metadata(path: str | os.PathLike) -> dict:
    """The metadata comment line of a CSV (a .gz one too, as kept under docs/results), {} without one."""
    if str(path).endswith(".gz"):
        import gzip

        with gzip.open(path, "rt", encoding="utf-8") as fh:
            first = fh.readline()
    else:
        with open(path, encoding="utf-8") as fh:
            first = fh.readline()
    return json.loads(first[1:]) if first.startswith("#") else {}


def truncate_rows(path: str | os.PathLike, keep) -> int:
    """Rewrite a metrics CSV keeping the comment, the header and the rows for which keep(row) is True
    (rows as dicts of strings); atomic. Returns how many rows were dropped."""
    path = Path(path)
    if not path.exists():
        return 0
    with open(path, newline="", encoding="utf-8") as fh:
        lines = fh.readlines()
    comments = [ln for ln in lines if ln.startswith("#")]
    body = [ln for ln in lines if not ln.startswith("#")]
    if not body:
        return 0
    header = next(csv.reader([body[0]]))
    kept, dropped = [body[0]], 0
    for ln in body[1:]:
        if not ln.endswith("\n"):
            dropped += 1  # a half-written last line
            continue
        row = dict(zip(header, next(csv.reader([ln]))))
        if keep(row):
            kept.append(ln)
        else:
            dropped += 1
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("".join(comments + kept), encoding="utf-8")
    os.replace(tmp, path)
    return dropped
