"""The experiment machinery: the pool (local processes and Ray give the same outcomes), the run grid and
its reuse rule, a sweep that trains, evaluates and resumes, and `eval --workers` giving the rows of one
worker. Ray tests run where the `ray` extra is installed (`pip install -e '.[ray]'`, as CI does)."""
from __future__ import annotations

import csv
import json
import math
import operator
import os
import subprocess
from pathlib import Path

import pytest

from sumo_svo.cli import main, train_config_of
from sumo_svo.errors import ConfigError
from sumo_svo.experiments.grid import Grid, Run, committed_differences, learns_own_reward_only, svo_tag
from sumo_svo.experiments.sweep import Commands
from sumo_svo.pool import LocalPool, Task, make_pool

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = Commands(main, train_config_of)
TINY_SET = ["model.d_vehicle=12", "model.d_svo=4", "model.point_hidden=8", "model.heads=2", "model.head_hidden=32",
            "sac.learning_starts=40", "sac.batch_size=32", "sac.buffer_size=5000", "env.horizon=20", "env.n_agents=4",
            "eval_episodes=1", "eval_agents=4", "checkpoint_every=25", "save_buffer=false"]


def ray_or_skip():
    try:
        import ray
    except ImportError:
        pytest.skip("ray is not installed: pip install -e '.[ray]' to run the Ray backend's tests")
    return ray


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray for the module's tests (the pools join it and leave it running)."""
    ray = ray_or_skip()
    if not ray.is_initialized():
        ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING")
    yield "local"
    ray.shutdown()


def rows(path: Path) -> list[dict]:
    """A CSV's rows without the column that times the episode (the one thing a worker count changes)."""
    with open(path, newline="", encoding="utf-8") as fh:
        body = [ln for ln in fh if not ln.startswith("#")]
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(body)]


def pool_outcomes(pool, log: Path) -> dict:
    tasks = [Task("ok", math.sqrt, (4.0,)), Task("bad", operator.truediv, (1, 0)), Task("dies", os._exit, (3,)),
             Task("log", subprocess.call, (["echo", "to the log"],), log=str(log), fresh=False)]
    seen = list(pool.run(tasks, then=lambda o: [Task("then", math.sqrt, (9.0,))] if o.task.name == "ok" else []))
    return {o.task.name: (o.status, o.value, o.attempts) for o in seen}


def test_the_local_pool_runs_follow_ups_retries_a_failure_once_and_names_it(tmp_path):
    with LocalPool(2) as pool:
        got = pool_outcomes(pool, tmp_path / "t.log")
    assert got == {"ok": ("done", 2.0, 1), "then": ("done", 3.0, 1), "bad": ("failed", None, 2),
                   "dies": ("failed", None, 2), "log": ("done", 0, 1)}  # a dead worker process is a failure too
    assert "to the log" in (tmp_path / "t.log").read_text()  # the task's own output (fd level) goes to its log
    import signal

    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:  # a background job (`make test &`): workers ignore SIGINT too
        pytest.skip("SIGINT is ignored in this process (run in the background), so no task can be stopped by it")
    with LocalPool(1) as pool:  # SIGINT in a task: stopped (resumable), not retried
        [stopped] = pool.run([Task("stop", signal.raise_signal, (signal.SIGINT,))])
    assert (stopped.status, stopped.attempts) == ("stopped", 1)


def saving_task(folder: str) -> None:
    """A pool task shaped like a training: on SIGTERM it saves, then stops (resumable)."""
    import signal
    import time

    from sumo_svo.pool import TaskStopped

    asked = []
    signal.signal(signal.SIGTERM, lambda *_: asked.append(1))
    Path(folder, "started").write_text("")
    deadline = time.monotonic() + 60
    while not asked and time.monotonic() < deadline:
        time.sleep(0.01)
    Path(folder, "saved").write_text(str(len(asked)))
    raise TaskStopped("saved")


def test_sigterm_to_the_caller_stops_the_local_workers_after_they_save(tmp_path):
    """`kill PID` of a sweep: the caller passes SIGTERM on to its workers, waits for them and reports them
    stopped (before, the caller died at once and its workers' answers hit a broken pipe)."""
    import signal
    import threading
    import time

    def kill_when_started():
        while not (tmp_path / "started").exists():
            time.sleep(0.01)
        os.kill(os.getpid(), signal.SIGTERM)

    before = signal.getsignal(signal.SIGTERM)
    threading.Thread(target=kill_when_started, daemon=True).start()
    with LocalPool(1) as pool:
        outcomes = list(pool.run([Task("train", saving_task, (str(tmp_path),)), Task("next", math.sqrt, (4.0,))]))
    assert [(o.task.name, o.status, o.attempts) for o in outcomes] == [("train", "stopped", 1)]  # nothing new starts
    assert (tmp_path / "saved").read_text() == "1"  # it got the signal and saved
    assert signal.getsignal(signal.SIGTERM) is before  # the caller's own handling is back

    # A task with no handler of its own (an evaluation) is stopped too, not failed; and a SIGTERM that comes
    # while the caller is busy with an outcome (outside the pool's wait) loses nothing: the outcome in hand is
    # kept, the running task is stopped, nothing new starts.
    import time as _time

    with LocalPool(2) as pool:
        tasks = [Task("quick", math.sqrt, (4.0,)), Task("long", _time.sleep, (60,)), Task("never", math.sqrt, (1.0,))]
        seen = []
        for o in pool.run(tasks):
            seen.append((o.task.name, o.status))
            if o.task.name == "quick":
                os.kill(os.getpid(), signal.SIGTERM)  # the caller is busy here, not waiting
                _time.sleep(0.2)
    assert seen == [("quick", "done"), ("long", "stopped")]

    # A stop whose running tasks all end done still counts: the pool remembers it, so a caller that runs
    # phases one after another (reproduce) starts no next phase.
    with LocalPool(1) as pool:
        seen = []
        for o in pool.run([Task("quick", math.sqrt, (4.0,)), Task("never", math.sqrt, (1.0,))]):
            seen.append((o.task.name, o.status))
            os.kill(os.getpid(), signal.SIGTERM)
            _time.sleep(0.2)
        assert seen == [("quick", "done")] and pool.stop_requested


def interrupted_saving_task(folder: str) -> None:
    """A pool task shaped like a training under Ray: a cancel arrives as KeyboardInterrupt (raised between
    Python steps, as in a training's loop; one long C call would defer it); it saves, then stops."""
    import time

    from sumo_svo.pool import TaskStopped

    Path(folder, "started").write_text("")
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline:
            time.sleep(0.01)
    except KeyboardInterrupt:
        Path(folder, "saved").write_text("1")
        raise TaskStopped("saved") from None


def test_sigterm_to_the_caller_cancels_the_ray_tasks_which_save_and_stop(tmp_path, local_ray):
    """`kill PID` of a sweep on Ray: the caller cancels its running tasks (a KeyboardInterrupt in each, as a
    Ctrl-C gives a local worker), reports them stopped, starts nothing new and gets its own handling back.
    Also when the caller runs in the background with SIGINT ignored, which its Ray workers inherit (the
    task here sets no SIGINT handler of its own: pool._ray_execute gives it Python's)."""
    import signal
    import threading
    import time

    def kill_when_started():
        while not (tmp_path / "started").exists():
            time.sleep(0.01)
        os.kill(os.getpid(), signal.SIGTERM)

    import sys

    from ray import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the Ray worker cannot import this test module
    before = signal.getsignal(signal.SIGTERM)
    threading.Thread(target=kill_when_started, daemon=True).start()
    with make_pool(1, local_ray) as pool:
        outcomes = list(pool.run([Task("train", interrupted_saving_task, (str(tmp_path),)),
                                  Task("next", math.sqrt, (4.0,))]))
    cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert [(o.task.name, o.status, o.attempts) for o in outcomes] == [("train", "stopped", 1)]
    assert (tmp_path / "saved").read_text() == "1"  # the outcome comes once the task's handler has saved
    assert signal.getsignal(signal.SIGTERM) is before


BACKGROUND_RAY_SWEEP = """
import os, signal, sys, threading, time
from pathlib import Path
from sumo_svo.pool import Task, TaskStopped, make_pool

folder = sys.argv[1]

def wait(seconds):  # Python steps between short waits, so a simulated SIGINT is taken at once
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        time.sleep(0.01)

def task(folder):  # sets no SIGINT handler of its own; on the cancel it "saves" for 3 s, then stops
    Path(folder, "started").write_text("")
    try:
        wait(60)
    except KeyboardInterrupt:
        Path(folder, "saving").write_text("")
        wait(3)  # a second cancel here would abandon the save
        Path(folder, "saved").write_text("")
        raise TaskStopped("saved") from None

def kill_twice():
    for mark in ("started", "saving"):
        while not Path(folder, mark).exists():
            time.sleep(0.01)
        os.kill(os.getpid(), signal.SIGTERM)

signal.signal(signal.SIGINT, signal.SIG_IGN)  # as `cmd &` from a script leaves it, before Ray starts
threading.Thread(target=kill_twice, daemon=True).start()
with make_pool(1, "local") as pool:
    print([(o.task.name, o.status) for o in pool.run([Task("wait", task, (folder,))])])
"""


def test_a_ray_sweep_started_in_the_background_still_stops_its_tasks(tmp_path):
    """`sumo-svo sweep --ray-address local ... &` from a script: SIGINT is ignored in the caller, and so in the
    Ray workers it starts; Ray's cancel (a simulated SIGINT) must still stop a task that sets no handler,
    and a second SIGTERM to the caller must not cancel it again."""
    ray_or_skip()
    import sys

    try:
        out = subprocess.run([sys.executable, "-c", BACKGROUND_RAY_SWEEP, str(tmp_path)], capture_output=True,
                             text=True, timeout=180, cwd=ROOT)
    except subprocess.TimeoutExpired as exc:
        pytest.fail(f"the background Ray sweep did not end: {exc.stdout}\n{exc.stderr}")
    assert "[('wait', 'stopped')]" in out.stdout, out.stdout + out.stderr
    assert (tmp_path / "saved").exists(), "a second SIGTERM cancelled the task again, in the middle of its save"


def test_the_ray_pool_gives_the_local_pools_outcomes(tmp_path, local_ray):
    with make_pool(2, local_ray) as pool:
        assert type(pool).__name__ == "RayPool"
        got = pool_outcomes(pool, tmp_path / "t.log")
    assert got == {"ok": ("done", 2.0, 1), "then": ("done", 3.0, 1), "bad": ("failed", None, 2),
                   "dies": ("failed", None, 2), "log": ("done", 0, 1)}
    assert "to the log" in (tmp_path / "t.log").read_text()


def test_a_grid_file_expands_into_named_runs_and_bad_files_say_what_is_wrong(tmp_path):
    f = tmp_path / "grid.toml"
    f.write_text('methods = ["truesvo", "macad"]\nscenarios = ["merge"]\nseeds = [0, 1]\nsvo = "choice:0,1"\n'
                 '[recipes.default]\n[recipes.d15]\nset = ["env.reward.neighbour_distance=15"]\n')
    grid = Grid.from_toml(f).validate()
    names = [r.name for r in grid.runs()]
    assert names[:2] == ["merge-truesvo-choice01-s0", "merge-macad-choice01-s0"] and len(names) == 8
    assert "merge-macad-choice01-d15-s1" in names  # the committed runs' names: <scenario>-<method><svo tag>-<recipe>-s<seed>
    assert svo_tag("random") == "" and svo_tag("choice:0,1") == "-choice01"
    f.write_text('method = ["truesvo"]\n')
    with pytest.raises(ValueError, match="unknown keys \\['method'\\]"):
        Grid.from_toml(f)
    with pytest.raises(ValueError, match="reference 'ownsvo'"):
        Grid(reference="ownsvo").validate()


def test_sweep_methods_that_leave_out_the_grids_reference_fall_back_to_the_last_method(tmp_path, capsys):
    from sumo_svo.cli import main

    f = tmp_path / "grid.toml"
    f.write_text('methods = ["copo", "copo-fixed"]\nscenarios = ["merge"]\nseeds = [0]\nreference = "copo"\n')
    # no committed checkpoints (the repository's merge-copo-fixed-s0 would be used as is, not trained)
    none = ["--checkpoints", str(tmp_path / "no-checkpoints")]
    assert main(["sweep", "--grid", str(f), "--methods", "copo-fixed", "--runs", str(tmp_path / "runs"), "--dry-run", *none]) == 0
    out = capsys.readouterr()
    assert "reference 'copo' is not among --methods" in out.err and "merge-copo-fixed-s0 training" in out.out
    # an explicit --reference that is not run is still an error
    assert main(["sweep", "--grid", str(f), "--methods", "copo-fixed", "--reference", "copo", "--dry-run",
                 "--runs", str(tmp_path / "runs")]) != 0
    assert "reference 'copo': not one of the methods ['copo-fixed']" in capsys.readouterr().err


def test_a_committed_run_is_reused_only_for_the_same_recipe(tmp_path):
    def want(method="truesvo", steps=100, sets=()):
        return Run("bottleneck", method, 0, "r", Grid(methods=[method], steps=steps, recipes={"r": list(sets)})) \
            .wanted_config(COMMANDS.train_config)

    def committed(name, cfg):
        folder = tmp_path / name
        folder.mkdir()
        (folder / "best.pt").write_bytes(b"")
        (folder / "config.json").write_text(json.dumps(cfg.to_dict()))
        return folder

    assert committed_differences(tmp_path / "absent", want()) is None
    learned, kept = committed_differences(committed("same", want(sets=["eval_episodes=20"])), want())
    assert learned == {} and kept == {"eval_episodes": (20, 50)}  # bookkeeping differs: reused, and said so
    assert "total_steps" in committed_differences(committed("budget", want()), want(steps=200))[0]  # trained anew
    d50 = want(sets=["env.reward.neighbour_distance=50"])
    assert "env.reward.neighbour_distance" in committed_differences(committed("d50", d50), want())[0]
    # MACAD learns its own reward: a setting that only mixes rewards does not make its run another recipe
    macad_d50 = want("macad", sets=["env.reward.neighbour_distance=50"])
    assert committed_differences(committed("macad", macad_d50), want("macad"))[0] == {}
    assert learns_own_reward_only("macad") and not learns_own_reward_only("truesvo")
    # CoPO's stored reward is its own, but its critics learn the neighbour and global terms: mixing matters
    assert not learns_own_reward_only("copo") and not learns_own_reward_only("copo-fixed")


def test_a_grid_that_trains_nothing_skips_what_is_neither_there_nor_committed(tmp_path):
    from sumo_svo.experiments.grid import run_sources
    from sumo_svo.experiments.sweep import plan

    # the bottleneck's committed runs of the layout before 2026-12-17 (their configs name no layout: sparse)
    grid = Grid(methods=["macad", "truesvo"], seeds=[0], steps=100_000, episodes=2, train=False,
                recipes={"sparse": ["env.spawn=sparse"]},
                sources={"truesvo": ["constant:0.5", "recog:checkpoints/recog-{scenario}-sparse-full/best.pt", "noise"]}).validate()
    p = plan(grid, COMMANDS, tmp_path / "runs", ROOT / "checkpoints", 1, 100)
    assert p.skipped == [] and [t.name for t in p.tasks] == ["bottleneck-macad-sparse-s0 evaluation",
                                                             "bottleneck-truesvo-sparse-s0 evaluation"]
    truesvo = [r for r in grid.runs() if r.method == "truesvo"][0]
    assert run_sources(truesvo) == ["true", "noise", "constant:0.5", "recog:checkpoints/recog-bottleneck-sparse-full/best.pt"]
    assert p.tasks[1].args[1][p.tasks[1].args[1].index("--sources") + 1:][:4] == run_sources(truesvo)
    # a network not trained (or not kept) yet: the other sources are evaluated, the missing one is noted
    grid.sources = {"truesvo": ["constant:0.5", "recog:checkpoints/recog-{scenario}-nowhere/best.pt"]}
    p = plan(grid.validate(), COMMANDS, tmp_path / "runs", ROOT / "checkpoints", 1, 100)
    argv = p.tasks[1].args[1]
    assert argv[argv.index("--sources") + 1:][:3] == ["true", "noise", "constant:0.5"] and "--reuse" == argv[argv.index("--sources") + 4]
    assert p.tasks[1].args[4] == ["eval-true.csv", "eval-noise.csv", "eval-constant-0.5.csv"]
    assert any("recog:checkpoints/recog-bottleneck-nowhere/best.pt not evaluated: no such network file" in n for _, n in p.notes)
    assert "--reuse-from" not in argv
    # kept evaluations (docs/results/stage1 by `sumo-svo keep --results`): each run's voi is told where its are
    kept = tmp_path / "kept"
    (kept / "bottleneck-truesvo-sparse-s0" / "voi").mkdir(parents=True)
    p = plan(grid.validate(), COMMANDS, tmp_path / "runs", ROOT / "checkpoints", 1, 100, reuse_from=kept)
    macad, truesvo = (t.args[1] for t in p.tasks)
    assert "--reuse-from" not in macad  # nothing kept for it
    assert truesvo[truesvo.index("--reuse-from") + 1] == str((kept / "bottleneck-truesvo-sparse-s0" / "voi").resolve())
    grid.sources = {}
    grid.methods, grid.sources = ["ownsvo", "macad"], {}
    p = plan(grid.validate(), COMMANDS, tmp_path / "runs", tmp_path / "nothing", 1, 100)
    assert p.tasks == [] and p.skipped == ["bottleneck-ownsvo-sparse-s0", "bottleneck-macad-sparse-s0"]
    # the default recipe is the scenario's default layout: the bottleneck's ownsvo and MACAD there are committed,
    # CoPO is not (a checkpoints folder of those two alone, so the test does not depend on what the
    # repository commits later)
    import shutil

    ckpts = tmp_path / "checkpoints"
    for name in ("bottleneck-ownsvo-s0", "bottleneck-macad-s0"):
        shutil.copytree(ROOT / "checkpoints" / name, ckpts / name)
    grid.recipes, grid.methods = {"default": []}, ["ownsvo", "macad", "copo"]
    p = plan(grid.validate(), COMMANDS, tmp_path / "runs", ckpts, 1, 100)
    assert [t.name for t in p.tasks] == ["bottleneck-ownsvo-s0 evaluation", "bottleneck-macad-s0 evaluation"]
    assert p.skipped == ["bottleneck-copo-s0"]
    assert all("not trained" in note for _, note in p.notes)
    # A run folder of its own is used as it is: finished, it is evaluated (no training task, not even a
    # resume); cut off before its budget, it is listed, not trained further.
    shutil.copytree(ROOT / "checkpoints" / "bottleneck-ownsvo-s0", tmp_path / "runs" / "bottleneck-ownsvo-s0")
    (tmp_path / "runs" / "bottleneck-copo-s0").mkdir(parents=True)
    shutil.copy(ROOT / "checkpoints" / "bottleneck-ownsvo-s0" / "config.json", tmp_path / "runs" / "bottleneck-copo-s0")
    p = plan(grid.validate(), COMMANDS, tmp_path / "runs", ckpts, 1, 100)
    assert [t.name for t in p.tasks] == ["bottleneck-ownsvo-s0 evaluation", "bottleneck-macad-s0 evaluation"]
    assert str(tmp_path / "runs" / "bottleneck-ownsvo-s0" / "best.pt") in p.tasks[0].args[1]
    assert p.skipped == ["bottleneck-copo-s0"]
    assert any("bottleneck-copo-s0: not evaluated" in n and "without final.pt" in n for _, n in p.notes)
    # ... and one trained with another recipe (here another budget) is not taken for the grid's run
    config = json.loads((tmp_path / "runs" / "bottleneck-ownsvo-s0" / "config.json").read_text())
    (tmp_path / "runs" / "bottleneck-ownsvo-s0" / "config.json").write_text(json.dumps({**config, "total_steps": 50_000}))
    p = plan(grid.validate(), COMMANDS, tmp_path / "runs", ckpts, 1, 100)
    assert "bottleneck-ownsvo-s0" in p.skipped
    assert any("bottleneck-ownsvo-s0: not evaluated" in n and "trained otherwise" in n for _, n in p.notes)
    with pytest.raises(ConfigError, match=r"\[sources\] copo"):
        Grid(methods=["macad"], sources={"copo": ["noise"]}).validate()


def test_a_sweep_finishes_the_trainings_it_began_first(tmp_path):
    """Trainings stopped part-way first (fewest decisions left first), then those not started in the grid's
    order, then a finished run's and a committed run's evaluations (minutes each), which fill the workers left free."""
    import shutil

    from sumo_svo.experiments.sweep import plan

    ckpts, runs = tmp_path / "checkpoints", tmp_path / "runs"
    shutil.copytree(ROOT / "checkpoints" / "bottleneck-macad-s0", ckpts / "bottleneck-macad-s0")
    # seed 0 of ownsvo is finished, seed 1 stopped at 40,000 decisions, seed 2 not started; MACAD seed 0 is committed
    shutil.copytree(ROOT / "checkpoints" / "bottleneck-ownsvo-s0", runs / "bottleneck-ownsvo-s0")
    stopped = runs / "bottleneck-ownsvo-s1"
    stopped.mkdir()
    shutil.copy(runs / "bottleneck-ownsvo-s0" / "config.json", stopped)
    (stopped / "ckpt-40000.pt").write_bytes(b"")
    (stopped / "ckpt-40000.json").write_text(json.dumps({"step": 40_000}))
    (stopped / "latest").write_text("ckpt-40000.pt")
    further = runs / "bottleneck-macad-s2"  # stopped at 70,000: fewer left than seed 1 of ownsvo, so before it
    further.mkdir()
    shutil.copy(stopped / "config.json", further)
    (further / "ckpt-70000.pt").write_bytes(b"")
    (further / "ckpt-70000.json").write_text(json.dumps({"step": 70_000}))
    (further / "latest").write_text("ckpt-70000.pt")
    grid = Grid(methods=["macad", "ownsvo"], seeds=[0, 1, 2], steps=100_000, episodes=2).validate()
    p = plan(grid, COMMANDS, runs, ckpts, 2, 100)
    assert [t.name for t in p.tasks] == [
        "bottleneck-macad-s2 training", "bottleneck-ownsvo-s1 training",  # 30,000 then 60,000 left
        "bottleneck-macad-s1 training", "bottleneck-ownsvo-s2 training",  # not started: the grid's order
        "bottleneck-macad-s0 evaluation", "bottleneck-ownsvo-s0 training"]  # nothing left to train: the grid's order
    assert p.follow_ups["bottleneck-ownsvo-s0 training"][0].name == "bottleneck-ownsvo-s0 evaluation"
    from sumo_svo.experiments.status import decisions_left

    assert decisions_left(runs / "bottleneck-ownsvo-s0", 100_000) == 0
    assert decisions_left(stopped, 100_000) == 60_000 and decisions_left(runs / "nothing", 100_000) == 100_000


@pytest.mark.sumo
def test_a_sweep_trains_evaluates_then_resumes_with_nothing_to_do(tmp_path, capsys):
    runs = tmp_path / "runs"
    argv = ["sweep", "--methods", "macad", "--seeds", "0", "--steps", "50", "--episodes", "2", "--agents", "4",
            "--runs", str(runs), "--checkpoints", str(tmp_path / "none"), "--resamples", "200", "--jobs", "1",
            *[x for s in TINY_SET for x in ("--set", s)]]
    assert main(argv) == 0, (runs / "bottleneck-macad-s0.log").read_text()
    run = runs / "bottleneck-macad-s0"
    assert len(rows(run / "eval-2.csv")) == 2 and (run / "best.pt").exists()
    assert "macad (seed 0)" in (runs / "seeds-bottleneck.md").read_text()
    before = (run / "voi" / "eval-none.csv").read_text()
    capsys.readouterr()
    assert main(argv) == 0  # the finished run: train --resume has nothing to do, voi --reuse reuses
    assert (run / "voi" / "eval-none.csv").read_text() == before


@pytest.mark.sumo
def test_a_sweep_of_committed_runs_gives_the_same_rows_on_ray_as_on_local_processes(tmp_path, local_ray):
    grid = tmp_path / "sparse.toml"  # the bottleneck's committed TrueSVO and MACAD runs of the earlier layout
    grid.write_text('[recipes.sparse]\nset = ["env.spawn=sparse"]\n')

    def sweep(runs: Path, *extra: str) -> Path:
        argv = ["sweep", "--grid", str(grid), "--methods", "truesvo", "macad", "--seeds", "0", "--episodes", "2",
                "--agents", "8", "--runs", str(runs), "--checkpoints", str(ROOT / "checkpoints"), "--resamples", "200", *extra]
        assert main(argv) == 0
        return runs

    local, ray = sweep(tmp_path / "local"), sweep(tmp_path / "ray", "--ray-address", local_ray)
    for name in ("bottleneck-truesvo-sparse-s0/eval-2.csv", "bottleneck-truesvo-sparse-s0/voi/eval-noise.csv",
                 "bottleneck-macad-sparse-s0/eval-2.csv"):
        assert len(rows(local / name)) == 2 and rows(local / name) == rows(ray / name), name
    assert not (local / "bottleneck-truesvo-sparse-s0" / "best.pt").exists()  # the committed checkpoints were evaluated as they are


@pytest.mark.sumo
def test_eval_with_workers_gives_the_rows_of_one_worker(tmp_path):
    ck = str(ROOT / "checkpoints" / "bottleneck-truesvo-sparse-s0" / "best.pt")
    base = ["eval", "--checkpoint", ck, "--episodes", "4", "--agents", "8", "--seed", "5", "--quiet"]
    assert main([*base, "--csv", str(tmp_path / "one.csv"), "--agents-csv", str(tmp_path / "one-agents.csv")]) == 0
    assert main([*base, "--csv", str(tmp_path / "two.csv"), "--agents-csv", str(tmp_path / "two-agents.csv"),
                 "--workers", "2"]) == 0
    one = rows(tmp_path / "one.csv")
    assert [r["episode"] for r in one] == ["0", "1", "2", "3"] and [r["seed"] for r in one] == ["5", "6", "7", "8"]
    assert rows(tmp_path / "two.csv") == one
    assert rows(tmp_path / "two-agents.csv") == rows(tmp_path / "one-agents.csv")
    meta = [p.read_text().splitlines()[0] for p in (tmp_path / "one.csv", tmp_path / "two.csv")]
    assert meta[0] == meta[1]  # the same metadata line: seed, config, checkpoint and its hash


@pytest.mark.sumo
def test_eval_on_ray_gives_the_rows_of_one_worker(tmp_path, local_ray):
    ck = str(ROOT / "checkpoints" / "bottleneck-macad-s0" / "best.pt")
    base = ["eval", "--checkpoint", ck, "--episodes", "4", "--agents", "8", "--seed", "2", "--quiet"]
    assert main([*base, "--csv", str(tmp_path / "one.csv")]) == 0
    assert main([*base, "--csv", str(tmp_path / "ray.csv"), "--workers", "2", "--ray-address", local_ray]) == 0
    assert rows(tmp_path / "ray.csv") == rows(tmp_path / "one.csv") and len(rows(tmp_path / "one.csv")) == 4


def test_scripts_seeds_is_the_sweep_under_its_old_options(capsys):
    import importlib.util

    spec = importlib.util.spec_from_file_location("seeds_wrapper", ROOT / "scripts" / "seeds.py")
    seeds = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(seeds)
    assert seeds.main(["--scenario", "merge", "--seeds", "0", "--methods", "macad", "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "merge-macad-s0 evaluation: sumo-svo voi --checkpoint" in out  # the committed run of the same recipe, evaluated


@pytest.mark.parametrize("path", sorted((ROOT / "grids").glob("*.toml")), ids=lambda p: p.name)
def test_every_committed_grid_file_is_valid(path):
    """The grids the README and RESULTS cite load and validate (the suite file has its own reader)."""
    if path.name == "reproduce.toml":
        from sumo_svo.experiments.reproduce import Suite

        assert Suite.from_toml(path).validate().table1.eval_seed == 100000
        return
    grid = Grid.from_toml(path).validate()
    assert grid.runs() and grid.eval_seed >= 50000  # held out from every training episode


def test_every_chunk_of_a_parallel_evaluation_scores_the_network_it_began_with(monkeypatch, tmp_path):
    # The parent hashes the recog network once (the CSVs record it); a worker whose copy differs (the file
    # replaced between chunks) stops with the reason instead of mixing two networks in one CSV.
    from types import SimpleNamespace

    from sumo_svo.experiments import episodes

    policy = SimpleNamespace(source=SimpleNamespace(fingerprint="b" * 64))
    monkeypatch.setattr(episodes, "_policy", lambda *args: (None, policy))
    with pytest.raises(ConfigError, match="the network file changed since this evaluation began"):
        episodes.eval_chunk({}, "best.pt", "recog:net.pt", "cpu", 1, 0, 0, 1, (True, False, False),
                            {"neighbour_svo_sha256": "a" * 64})
    seen = {}

    class Pool:
        workers = 1

        def run(self, tasks):
            seen["metadata"] = tasks[0].args[-1]
            return iter(())

    net = tmp_path / "net.pt"
    net.write_bytes(b"weights")
    from sumo_svo.checkpoint import sha256

    episodes.parallel_eval(Pool(), {}, "best.pt", f"recog:{net}", 1, 0, None, metadata={"x": 1})
    assert seen["metadata"] == {"x": 1, "neighbour_svo_sha256": sha256(net)}
