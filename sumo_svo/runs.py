"""Run folders: what every long job that writes into one (decision training, recognition training, the
experiment runner) shares: the lock that keeps two jobs out of one folder, the graceful stop on
SIGINT/SIGTERM, and the config hash and diff that decide whether a saved run is the same recipe.

Imports nothing of the package but errors: trainers and the runner build on it, never the reverse.
"""
from __future__ import annotations

import hashlib
import json
import os
import signal
import sys
import threading
from pathlib import Path
from typing import Any, Callable

from .errors import OutputDirLockedError

BOOKKEEPING = ("eval_every", "eval_episodes", "eval_agents", "best_min_speed", "checkpoint_every", "device", "threads",
               "tensorboard")
"""TrainConfig fields that change how a run is watched and stored, not what it learns."""

LEARNER_SECTIONS = {"copo": ("copo",)}
"""TrainConfig sections that only some methods' learners read: {section: the methods that read it}. For
every other method the section does not define what is learned (a run of TrueSVO is the same run whatever
copo.lcf_update_every says). tests/test_learner.py checks this against the registry's learners."""


def learned_config(cfg: Any) -> dict:
    """The TrainConfig as a dict without the sections its method's learner does not read."""
    d = dict(cfg if isinstance(cfg, dict) else cfg.to_dict())
    for section, readers in LEARNER_SECTIONS.items():
        if d.get("method") not in readers:
            d.pop(section, None)
    return d


def config_hash(cfg: Any) -> str:
    """Hash of everything that defines what is learned (budget, bookkeeping and the sections of other
    methods' learners excluded). `cfg` is a TrainConfig (anything with `to_dict()`) or its dict."""
    d = learned_config(cfg)
    for key in ("total_steps", *BOOKKEEPING):
        d.pop(key, None)
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


def config_diff(saved: dict, now: dict, prefix: str = "") -> dict[str, tuple]:
    """{"env.reward.alive": (saved, now), ...}: the leaves that differ, by dotted path."""
    out: dict[str, tuple] = {}
    for key in sorted(set(saved) | set(now)):
        a, b = saved.get(key), now.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            out.update(config_diff(a, b, f"{prefix}{key}."))
        elif a != b:
            out[f"{prefix}{key}"] = (a, b)
    return out


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class RunLock:
    """An O_CREAT|O_EXCL lock file holding the owner's pid; a stale lock of a dead pid is reclaimed."""

    def __init__(self, folder: Path):
        self.path = Path(folder) / ".lock"
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
                os.write(fd, str(os.getpid()).encode())
                os.close(fd)
                return
            except FileExistsError:
                try:
                    pid = int(self.path.read_text().strip() or 0)
                except (OSError, ValueError):
                    pid = 0
                if pid and _pid_alive(pid) and pid != os.getpid():
                    raise OutputDirLockedError(f"{folder} is locked by pid {pid} (a run writing there); use another --out") from None
                self.path.unlink(missing_ok=True)  # stale: its owner is gone
        raise OutputDirLockedError(f"cannot lock {folder}")

    def release(self) -> None:
        """Remove the lock file if it is still this process's (a job that reclaimed it keeps its own)."""
        try:
            if int(self.path.read_text().strip() or 0) == os.getpid():
                self.path.unlink(missing_ok=True)
        except (OSError, ValueError):
            pass


def lock_holder(folder: Path) -> int | None:
    """The pid of the live process that holds `folder`'s run lock (this process included), or None; it
    only looks, and never takes or removes the lock."""
    try:
        pid = int((Path(folder) / ".lock").read_text().strip() or 0)
    except (OSError, ValueError):
        return None
    return pid if pid and _pid_alive(pid) else None


def locked_setup(folder: Path, setup: Callable[[], None]) -> RunLock:
    """Create `folder`, lock it for this run and call `setup()`; if setup fails, the lock is released and
    the error raised. Returns the lock (release it when the run ends)."""
    folder.mkdir(parents=True, exist_ok=True)
    lock = RunLock(folder)
    try:
        setup()
    except BaseException:
        lock.release()
        raise
    return lock


class StopFlag:
    """Turns SIGINT/SIGTERM into a graceful stop; a second SIGINT raises KeyboardInterrupt."""

    def __init__(self, unit: str = "decision"):
        self.unit = unit  # what the job finishes before it saves ("decision", "update")
        self.requested = False
        self._old = {}

    def __enter__(self) -> "StopFlag":
        if threading.current_thread() is threading.main_thread():  # signal handlers live in the main thread only
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, frame) -> None:
        if self.requested and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.requested = True
        print(f"\n[sumo-svo] {signal.Signals(signum).name}: finishing this {self.unit}, then saving a checkpoint", file=sys.stderr, flush=True)

    def __exit__(self, *exc) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)
