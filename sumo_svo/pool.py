"""One pool of worker processes for independent jobs (training runs of a grid, evaluation episodes,
rollout collection), with two backends: local processes (the default, no dependency beyond the
standard library) and Ray tasks (`pip install -e '.[ray]'`, `--ray-address` for a cluster).

What holds whatever the backend:
- every task runs in a worker process of its own choosing that runs one task at a time, so each task
  owns its libsumo (libsumo holds one simulation per process); a `fresh` task gets a process that runs
  nothing else (training: its replay memory and torch settings die with it), other tasks may share a
  worker with earlier ones (evaluation and collection chunks, which cache their environment);
- at most `workers` tasks run at a time; outcomes come back as each task ends (`Pool.run` yields
  them), values pickled back to the caller (e.g. CSV rows);
- a task that raises or whose process dies is run once more, then reported failed by name with the
  error's text; a task that stops on SIGINT/SIGTERM (or raises `TaskStopped`) is reported stopped and
  is not retried (its run resumes from its checkpoint);
- a first Ctrl-C in the caller starts nothing new and waits for the running tasks (a training saves a
  checkpoint and stops: the local workers share the terminal's signal; Ray tasks are cancelled, once
  each: a simulated SIGINT in the task, which works for a caller started in the background too, on a
  best-effort basis: a task that misses its cancel runs to its end and is reported done), a
  second one abandons them. SIGTERM to the caller (`kill PID`, or `kill -- -PGID` of its process group)
  is a first Ctrl-C that the caller also passes on to its local workers; in a worker SIGTERM interrupts
  any task as Ctrl-C does (a training's own handler saves first), so every running task is reported
  stopped, not failed. The caller's handler only records the request (`_Signals`) and the pool acts on
  it between steps, so a signal that comes while the caller handles an outcome loses nothing; a worker
  whose caller is gone exits quietly.

Imports nothing of the package but errors: the experiment runner, `eval --workers` and the recognition
collection all build on it.
"""
from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import traceback
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from .errors import ConfigError

ATTEMPTS = 2
"""Tries per task: one retry after a failure."""


class TaskStopped(Exception):
    """Raised by a task that stopped on request after saving its state: resumable, not a failure."""


class _Wake(KeyboardInterrupt):
    """Raised by the pool's signal handler into the caller's blocking wait only, to let `Pool.run` see a stop
    request at once."""


class _Signals:
    """SIGINT and SIGTERM while `Pool.run` runs in the main thread. A first signal only records the request
    (and wakes the caller if it is blocked waiting for a task); `Pool.run` acts on it between steps, so no
    outcome in flight is lost and no state is left half-updated, whatever the caller was doing when it came.
    A second Ctrl-C raises KeyboardInterrupt wherever the caller is: abandon."""

    def __init__(self):
        self.requested: int | None = None  # the first stop signal
        self.forward = False  # a SIGTERM not yet passed on to the workers
        self.abandon = False
        self.waiting = False
        self._old: dict = {}

    def __enter__(self) -> "_Signals":
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                if signal.getsignal(sig) is not signal.SIG_IGN:  # an ignored signal stays ignored (a background job)
                    self._old[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old.clear()

    def _handle(self, signum, frame) -> None:
        if signum == signal.SIGINT and self.requested is not None:
            self.abandon = True
            raise KeyboardInterrupt
        if self.requested is None:
            self.requested = signum
        if signum == signal.SIGTERM:
            self.forward = True
        if self.waiting:
            raise _Wake


@dataclass(frozen=True)
class Task:
    """One job. `fn` must be a module-level function (it is pickled by reference) and `args` picklable."""

    name: str
    fn: Callable[..., Any]
    args: tuple = ()
    log: str | None = None
    """Append the task's stdout and stderr (file-descriptor level, so SUMO's own output too) to this file."""
    fresh: bool = True
    """Run in a process that runs nothing else; False lets a worker run it after other such tasks."""


@dataclass
class Outcome:
    task: Task
    status: str  # "done" | "failed" | "stopped"
    value: Any = None
    error: str = ""
    attempts: int = 1

    @property
    def ok(self) -> bool:
        return self.status == "done"


@contextlib.contextmanager
def _redirected(log: str | None):
    """stdout and stderr of this process (Python's and the C level's) appended to `log`."""
    if not log:
        yield
        return
    os.makedirs(os.path.dirname(os.path.abspath(log)), exist_ok=True)
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    try:
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        yield
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for f in (fd, *saved):
            os.close(f)


def execute(task: Task) -> tuple[str, Any]:
    """Run one task in this process: ("done", value), ("stopped", message) or ("failed", traceback text)."""
    try:
        with _redirected(task.log):
            if task.log:
                print(f"\n[pool] {task.name}", flush=True)
            value = task.fn(*task.args)
        return "done", value
    except (TaskStopped, KeyboardInterrupt) as exc:
        return "stopped", str(exc) or "stopped"
    except BaseException:  # noqa: BLE001 - reported to the caller by name, with the traceback
        return "failed", traceback.format_exc()


class Pool:
    """The scheduling both backends share; a backend starts a task and waits for any one to end."""

    def __init__(self, workers: int):
        if workers < 1:
            raise ConfigError(f"--workers/--jobs {workers}: need at least 1")
        self.workers = workers
        self._signals: _Signals | None = None  # while `run` runs
        self.stop_requested = False
        """A stop signal came during a `run` of this pool (it stays set): a caller that runs phases one after
        another starts no further phase, even when every task of the stopped one ended done."""

    # backend
    def _start(self, task: Task) -> None:
        raise NotImplementedError

    def _wait(self) -> tuple[Task, str, Any]:
        raise NotImplementedError

    def _interrupt(self, terminated: bool = False) -> None:
        """First Ctrl-C (or SIGTERM, `terminated`): ask the running tasks to stop (local workers already
        received a terminal's Ctrl-C)."""

    def _blocking(self, fn: Callable, *args, **kwargs):
        """Call the backend's blocking wait `fn`, during which a stop signal wakes the caller (`_Wake`); the
        backend calls it before it changes any state, so a wake loses nothing."""
        sig = self._signals
        if sig is None:
            return fn(*args, **kwargs)
        sig.waiting = True
        try:
            return fn(*args, **kwargs)
        finally:
            sig.waiting = False

    def _abandon(self) -> None:
        """Second Ctrl-C: end the running tasks now."""

    def close(self) -> None:
        pass

    def __enter__(self) -> "Pool":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def run(self, tasks: Iterable[Task], then: Callable[[Outcome], list[Task]] | None = None) -> Iterator[Outcome]:
        """Run `tasks` (at most `workers` at a time, in order) and yield each outcome as its task ends, after
        its retry. `then(outcome)` of a task that succeeded may return follow-up tasks, started before the
        others still waiting. `tasks` is read lazily (it may be endless: stop iterating when done); tasks
        still running when the caller stops iterating are abandoned."""
        source = iter(tasks)
        waiting: deque[Task] = deque()  # retries and follow-ups: before the rest of `source`
        tries: dict[str, int] = {}
        running = 0
        stopping = False
        sig = self._signals = _Signals().__enter__()

        def take_signals() -> None:
            nonlocal stopping
            if sig.requested is not None and not stopping:
                stopping = self.stop_requested = True
                name = "terminated" if sig.requested == signal.SIGTERM else "interrupted"
                print(f"[pool] {name}: starting nothing new, waiting for the {running} running task(s) to stop "
                      "(Ctrl-C again abandons them)", file=sys.stderr, flush=True)
                self._interrupt(terminated=sig.forward)
                sig.forward = False
            elif sig.forward:  # a SIGTERM after a first Ctrl-C, or a second SIGTERM: pass it on (harmless twice)
                self._interrupt(terminated=True)
                sig.forward = False

        try:
            while True:
                take_signals()
                while not stopping and running < self.workers:
                    task = waiting.popleft() if waiting else next(source, None)
                    if task is None:
                        break
                    tries[task.name] = tries.get(task.name, 0) + 1
                    self._start(task)
                    running += 1
                if not running:
                    return
                try:
                    task, status, value = self._wait()
                except KeyboardInterrupt:
                    if sig.abandon or sig.requested is None:  # a second Ctrl-C (or one from elsewhere): abandon
                        raise
                    continue  # woken by a stop request (Ray may re-raise it as a plain KeyboardInterrupt)
                running -= 1
                if status == "failed" and tries[task.name] < ATTEMPTS and not stopping:
                    last = value.strip().splitlines()[-1] if value.strip() else "no message"
                    print(f"[pool] {task.name}: failed ({last}); retrying once", file=sys.stderr, flush=True)
                    waiting.appendleft(task)
                    continue
                outcome = Outcome(task, status, value if status == "done" else None,
                                  "" if status == "done" else str(value), tries[task.name])
                yield outcome
                if outcome.ok and then is not None and not stopping:
                    waiting.extendleft(reversed(then(outcome) or []))
        finally:
            sig.__exit__(None, None, None)
            self._signals = None
            if running:
                self._abandon()

    def map(self, tasks: list[Task]) -> list[Outcome]:
        """All outcomes, in the order of `tasks`."""
        by_name = {o.task.name: o for o in self.run(tasks)}
        return [by_name[t.name] for t in tasks if t.name in by_name]


# --- local processes ---------------------------------------------------------------------------------

def _raise_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def _worker_main(conn) -> None:
    """A local worker: run the tasks it is sent until told to stop; one that is `fresh` is its last. SIGTERM
    interrupts a task as Ctrl-C does (it is reported stopped; a training's own handler saves first)."""
    signal.signal(signal.SIGTERM, _raise_interrupt)
    while True:
        try:
            task = conn.recv()
        except (EOFError, KeyboardInterrupt):
            return
        if task is None:
            return
        result = execute(task)
        try:
            conn.send(result)
        except (BrokenPipeError, ConnectionResetError):
            return  # the caller is gone (killed): the task's own state (checkpoints) is what remains
        if task.fresh:
            return


class LocalPool(Pool):
    """Worker processes of this machine, started with the spawn method (fresh interpreters: nothing of
    the parent's libsumo, torch or numba state is inherited)."""

    def __init__(self, workers: int):
        super().__init__(workers)
        import multiprocessing as mp

        self._ctx = mp.get_context("spawn")
        self._idle: list = []  # (process, conn) of reusable workers without a task
        self._busy: dict = {}  # conn -> (process, task)

    def _spawn(self):
        parent, child = self._ctx.Pipe()
        proc = self._ctx.Process(target=_worker_main, args=(child,), daemon=True)
        proc.start()
        child.close()
        return proc, parent

    def _start(self, task: Task) -> None:
        if task.fresh or not self._idle:
            while self._idle and len(self._idle) + len(self._busy) >= self.workers:
                self._retire(*self._idle.pop())
            proc, conn = self._spawn()
        else:
            proc, conn = self._idle.pop()
        conn.send(task)
        self._busy[conn] = (proc, task)

    def _retire(self, proc, conn) -> None:
        with contextlib.suppress(OSError):
            conn.send(None)
        proc.join(timeout=10)
        if proc.is_alive():
            proc.terminate()
        conn.close()

    def _wait(self) -> tuple[Task, str, Any]:
        from multiprocessing.connection import wait

        sentinels = {proc.sentinel: conn for conn, (proc, _) in self._busy.items()}
        ready = self._blocking(wait, [*self._busy, *sentinels])
        conn = next((r for r in ready if r in self._busy), None) or sentinels[ready[0]]
        proc, task = self._busy.pop(conn)
        try:
            status, value = conn.recv() if conn.poll() else (None, None)
        except (EOFError, OSError):
            status = None
        if status is None:  # the process died without an answer (a crash, the OOM killer, ...)
            proc.join(timeout=5)
            conn.close()
            return task, "failed", f"its worker process died (exit code {proc.exitcode})"
        if task.fresh:
            proc.join(timeout=30)
            conn.close()
        else:
            self._idle.append((proc, conn))
        return task, status, value

    def _interrupt(self, terminated: bool = False) -> None:
        if terminated:  # unlike a terminal's Ctrl-C, a SIGTERM reached the caller alone: pass it on
            for proc, _ in self._busy.values():
                with contextlib.suppress(OSError):
                    os.kill(proc.pid, signal.SIGTERM)

    def _abandon(self) -> None:
        for conn, (proc, _) in list(self._busy.items()):
            proc.terminate()
            conn.close()
        self._busy.clear()

    def close(self) -> None:
        while self._idle:
            self._retire(*self._idle.pop())
        self._abandon()


# --- Ray ---------------------------------------------------------------------------------------------

def _import_ray():
    try:
        import ray
    except ImportError:
        raise ConfigError("the Ray backend needs ray: pip install -e '.[ray]' (or leave out --ray-address)") from None
    return ray


def _ray_execute(task: Task) -> tuple[str, Any]:
    """`execute` in a Ray worker. Ray cancels a running task by simulating SIGINT in the worker's main thread,
    which Python ignores where SIGINT is ignored: in the workers of a local Ray started by a caller that was
    itself started with `&` from a script or other non-interactive shell (`nohup sumo-svo sweep ... &` in a
    script), or, on a cluster, by such a `ray start`; they inherit SIG_IGN. A task that sets no handler of
    its own (an evaluation; a training sets its own) would then miss its cancel and run to its end, so
    SIGINT raises KeyboardInterrupt here as in a terminal. (A cancel that comes while the task's arguments
    are still being unpickled, before this runs, can still be missed.)"""
    if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGINT) in (signal.SIG_IGN, signal.SIG_DFL):
        signal.signal(signal.SIGINT, signal.default_int_handler)
    return execute(task)


class RayPool(Pool):
    """Ray tasks, one CPU each. `address` None starts a local Ray on this machine (`workers` CPUs); "auto"
    or "HOST:PORT" joins a running cluster (`ray start --head` ...): there the package must be installed
    on every node and the run folders on a file system every node sees at the same path."""

    def __init__(self, workers: int, address: str | None = None):
        super().__init__(workers)
        ray = _import_ray()
        self._ray = ray
        self._owner = not ray.is_initialized()
        if self._owner:
            kw = {"num_cpus": workers} if address is None else {"address": address}
            ray.init(include_dashboard=False, logging_level="WARNING", **kw)
        # max_calls=1: the worker process exits after the task (a fresh process); max_retries=0: retries
        # are ours, the same for both backends.
        self._fresh = ray.remote(num_cpus=1, max_calls=1, max_retries=0)(_ray_execute)
        self._shared = ray.remote(num_cpus=1, max_retries=0)(_ray_execute)
        self._refs: dict = {}  # ObjectRef -> Task
        self._cancelled: set = set()  # the refs already cancelled (each is cancelled once)

    def _start(self, task: Task) -> None:
        ref = (self._fresh if task.fresh else self._shared).remote(task)
        self._refs[ref] = task

    def _wait(self) -> tuple[Task, str, Any]:
        ready, _ = self._blocking(self._ray.wait, list(self._refs), num_returns=1)
        task = self._refs.pop(ready[0])
        self._cancelled.discard(ready[0])
        try:
            status, value = self._ray.get(ready[0])
        except self._ray.exceptions.TaskCancelledError:
            return task, "stopped", "cancelled"
        except self._ray.exceptions.RayError as exc:  # the worker died, the node was lost, ...
            return task, "failed", f"{type(exc).__name__}: {exc}"
        return task, status, value

    def _interrupt(self, terminated: bool = False) -> None:
        # once per task: a second simulated SIGINT would make a training abandon the save the first one
        # started (runs.StopFlag), where a local worker's second SIGTERM changes nothing
        for ref in self._refs:
            if ref not in self._cancelled:
                self._cancelled.add(ref)
                self._ray.cancel(ref)  # a KeyboardInterrupt in the task: a training saves and stops

    def _abandon(self) -> None:
        for ref in self._refs:
            self._ray.cancel(ref, force=True)
        self._refs.clear()

    def close(self) -> None:
        if self._owner and self._ray.is_initialized():
            self._ray.shutdown()


def make_pool(workers: int, ray_address: str | None = None) -> Pool:
    """The local pool, or Ray when a `ray_address` is given: "local" starts one on this machine, "auto" or
    "HOST:PORT" joins a cluster."""
    if ray_address:
        return RayPool(workers, None if ray_address == "local" else ray_address)
    return LocalPool(workers)
