"""`sumo-svo sweep --status` and `reproduce --dry-run`: where each run of a grid stands, read from its folder
by the sweep's and the trainer's own rules, without touching anything."""
from __future__ import annotations

import dataclasses
import json
import os
import shutil
from pathlib import Path

import pytest

from sumo_svo.cli import main, train_config_of
from sumo_svo.experiments.grid import Grid
from sumo_svo.experiments.status import grid_status, status_table, training_progress

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "checkpoints"
EVALUATED = ROOT / "docs" / "results" / "stage1" / "bottleneck-truesvo-s0" / "voi"  # 200 episodes from 100000
HEADER = "episode,train_step,wall_s\n"


def a_stopped_run(folder: Path, steps: list[int], walls: list[float | None], latest: int | None = None) -> None:
    """A run folder cut off mid-training: its config (budget 100,000), a train.csv, no final.pt, and a
    `latest` checkpoint at decision `latest` (a resume continues there)."""
    folder.mkdir(parents=True)
    shutil.copy(COMMITTED / "bottleneck-truesvo-s0" / "config.json", folder / "config.json")
    rows = "".join(f"{k},{s},{'' if w is None else w}\n" for k, (s, w) in enumerate(zip(steps, walls)))
    (folder / "train.csv").write_text('# {"commit": "x"}\n' + HEADER + rows)
    if latest is not None:
        (folder / f"ckpt-{latest:09d}.json").write_text(json.dumps({"step": latest}))
        (folder / f"ckpt-{latest:09d}.pt").write_bytes(b"")
        (folder / "latest").write_text(f"ckpt-{latest:09d}.pt")


def test_training_progress_is_the_last_episodes_decisions_over_their_wall_time(tmp_path):
    a_stopped_run(tmp_path / "run", [100, 200, 300, 500], [50.0, 10.0, 10.0, 20.0])
    step, rate = training_progress(tmp_path / "run")
    assert step == 500
    assert rate == pytest.approx((500 - 100) / (10.0 + 10.0 + 20.0))  # the first row only marks where it starts
    a_stopped_run(tmp_path / "gaps", [100, 200, 300, 400], [None, None, 10.0, None])
    assert training_progress(tmp_path / "gaps") == (400, pytest.approx(100 / 10.0))  # only episodes that timed themselves
    assert training_progress(tmp_path / "none") == (None, None)


def statuses(grid: Grid, runs: Path) -> dict:
    return {r.name: r for r in grid_status(grid.validate(), runs, COMMITTED, train_config_of)}


def test_the_status_of_every_state_a_run_can_be_in(tmp_path, capsys):
    runs = tmp_path / "runs"
    # seed 7: never trained nor committed (the test does not depend on which runs the repository holds)
    grid = Grid(methods=["truesvo", "macad"], scenarios=["bottleneck"], seeds=[0, 1, 7], steps=100_000,
                episodes=200, eval_seed=100_000).validate()
    finished = runs / "bottleneck-truesvo-s0"  # trained to its budget here, and evaluated by the sweep
    shutil.copytree(COMMITTED / "bottleneck-truesvo-s0", finished)
    (finished / "voi").mkdir()
    for source in ("true", "noise"):
        shutil.copy(EVALUATED / f"eval-{source}.csv", finished / "voi" / f"eval-{source}.csv")
    a_stopped_run(runs / "bottleneck-truesvo-s1", [1000, 1100, 1300], [5.0, 10.0, 10.0], latest=1000)

    rows = statuses(grid, runs)
    r = rows["bottleneck-truesvo-s0"]
    assert (r.state, r.step, r.budget, r.evaluated, r.hours_left) == ("finished", 100_000, 100_000, True, None)
    r = rows["bottleneck-truesvo-s1"]  # a resume continues from `latest`, not from train.csv's last episode
    assert (r.state, r.step, r.budget, r.pid) == ("stopped", 1000, 100_000, None)
    assert r.rate == pytest.approx(15.0) and r.hours_left == pytest.approx((100_000 - 1000) / 15.0 / 3600)
    assert rows["bottleneck-truesvo-s7"].state == "not started" and rows["bottleneck-truesvo-s7"].folder is None
    r = rows["bottleneck-macad-s0"]  # committed at this recipe: the sweep evaluates it, trains nothing
    assert (r.state, r.folder, r.evaluated) == ("committed", COMMITTED / "bottleneck-macad-s0", False)

    table = status_table(list(rows.values()))
    assert "| bottleneck-truesvo-s1 | stopped | 1,000 / 100,000 | 15.0 | 1.8 h | no |" in table
    assert "3 of 6 runs trained, 1 evaluated" in table  # macad s0, s1 committed
    assert "summed over the 3 runs still to train" in table and "2 without a rate of their own" in table

    # The evaluation must be the sweep's: of that checkpoint, on the grid's episodes.
    assert not statuses(dataclasses.replace(grid, episodes=199), runs)["bottleneck-truesvo-s0"].evaluated
    assert not statuses(dataclasses.replace(grid, eval_seed=0), runs)["bottleneck-truesvo-s0"].evaluated
    # A larger budget: the sweep's `train --resume --steps` trains the finished run on.
    r = statuses(dataclasses.replace(grid, steps=200_000), runs)["bottleneck-truesvo-s0"]
    assert (r.state, r.step, r.budget, r.evaluated) == ("stopped", 100_000, 200_000, False)
    # A grid that trains nothing skips what is not finished, and counts no time for it.
    nothing = statuses(dataclasses.replace(grid, train=False), runs)
    assert [nothing[n].state for n in ("bottleneck-truesvo-s0", "bottleneck-truesvo-s1", "bottleneck-truesvo-s7")] == \
        ["finished", "skipped", "skipped"]
    assert "still to train" not in status_table(list(nothing.values()))
    # A folder of another budget: taken and trained on when the sweep trains, not taken when it only evaluates.
    other = tmp_path / "other"
    shutil.copytree(finished, other / finished.name)
    config = json.loads((finished / "config.json").read_text())
    (other / finished.name / "config.json").write_text(json.dumps({**config, "total_steps": 50_000}))
    assert statuses(grid, other)["bottleneck-truesvo-s0"].state == "finished"
    r = statuses(dataclasses.replace(grid, train=False), other)["bottleneck-truesvo-s0"]
    assert r.state == "trained otherwise" and "total_steps: 50000 -> 100000" in r.note and "skips it" in r.note
    # Another recipe in the run folder: the sweep's resume refuses it.
    r = statuses(dataclasses.replace(grid, recipes={"default": ["sac.batch_size=64"]}), runs)["bottleneck-truesvo-s0"]
    assert r.state == "trained otherwise" and "sac.batch_size: 256 -> 64" in r.note
    # A network source that does not exist: the sweep evaluates the others and notes it.
    noted = statuses(dataclasses.replace(grid, sources={"truesvo": ["recog:nowhere/best.pt"]}), runs)
    r = noted["bottleneck-truesvo-s0"]
    assert r.evaluated and "no such network file): recog:nowhere/best.pt" in r.note

    (runs / "bottleneck-truesvo-s1" / ".lock").write_text(str(os.getpid()))  # a live process trains there
    r = statuses(grid, runs)["bottleneck-truesvo-s1"]
    assert (r.state, r.pid, r.step) == ("training", os.getpid(), 1300)  # its live progress: the last episode
    (finished / "final.pt").unlink()  # no final checkpoint: not finished, whatever train.csv says
    r = statuses(grid, runs)["bottleneck-truesvo-s0"]
    assert r.state == "stopped" and not r.evaluated

    before = sorted((p, p.stat().st_mtime_ns) for p in runs.rglob("*"))
    grid_file = tmp_path / "grid.toml"
    grid_file.write_text('methods = ["truesvo", "macad"]\nscenarios = ["bottleneck"]\nseeds = [0, 1, 7]\n')
    assert main(["sweep", "--grid", str(grid_file), "--runs", str(runs), "--checkpoints", str(COMMITTED), "--status"]) == 0
    out = capsys.readouterr().out
    assert f"| bottleneck-truesvo-s1 | training (pid {os.getpid()}) | 1,300 / 100,000 |" in out
    assert sorted((p, p.stat().st_mtime_ns) for p in runs.rglob("*")) == before  # it only reads


def test_reproduce_dry_run_says_what_the_suite_still_lacks(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)  # the suite's checkpoint paths are relative to the checkout
    # A suite of its own, so the test does not depend on which runs and networks the repository holds: seed 7
    # is never trained, and the networks named are never made.
    suite = tmp_path / "suite.toml"
    suite.write_text("""[table1]
methods = ["macad", "truesvo"]
scenarios = ["bottleneck"]
seeds = [0, 7]
[table1.sources]
truesvo = ["recog:checkpoints/recog-{scenario}-never/best.pt"]
[fig3]
methods = ["macad"]
[figs45]
method = "truesvo"
[figs45.variants]
full = "checkpoints/recog-{scenario}-never/best.pt"
""")
    runs = tmp_path / "runs"
    assert main(["reproduce", "--suite", str(suite), "--dry-run", "--runs", str(runs)]) == 0
    out = capsys.readouterr().out
    assert "Table I's runs:" in out and "| bottleneck-macad-s0 | committed |" in out
    assert "| bottleneck-macad-s7 | skipped |" in out  # without --train the suite trains nothing
    # a network not made yet: its source is left out of the run's evaluation, and the figures say how to make it
    assert "| bottleneck-truesvo-s0 | committed |" in out
    assert "not evaluated (no such network file): recog:checkpoints/recog-bottleneck-never/best.pt" in out
    assert "Figs. 4-5, bottleneck: recognition networks missing: ['checkpoints/recog-bottleneck-never/best.pt']" in out
    assert ("`make recog-bottleneck SEED=0 VARIANTS=full DECISION=checkpoints/bottleneck-truesvo-s0/best.pt`, "
            "then `sumo-svo keep runs/recog-bottleneck-s0-full`") in out
    assert "fig3 bottleneck-macad-s0" in out  # what is ready
    assert not runs.exists()  # a dry run writes nothing


def test_reproduce_draws_no_figure_from_a_run_still_training(tmp_path, capsys, monkeypatch):
    """A run under --runs that is training (or stopped part-way) has a best.pt, but a provisional one: Fig. 3
    waits for it, and says why."""
    monkeypatch.chdir(ROOT)
    suite = tmp_path / "suite.toml"
    suite.write_text('[table1]\nmethods = ["macad"]\nscenarios = ["bottleneck"]\nseeds = [0, 7]\n'
                     '[fig3]\nmethods = ["macad"]\nseed = 7\n[figs45]\nmethod = "macad"\n')
    runs = tmp_path / "runs"
    assert main(["reproduce", "--suite", str(suite), "--dry-run", "--runs", str(runs)]) == 0
    assert "Fig. 3, bottleneck: no bottleneck-macad-s7 to draw" in capsys.readouterr().out
    (runs / "bottleneck-macad-s7").mkdir(parents=True)
    (runs / "bottleneck-macad-s7" / "best.pt").write_bytes(b"")  # a training's provisional best, no final.pt yet
    assert main(["reproduce", "--suite", str(suite), "--dry-run", "--runs", str(runs)]) == 0
    out = capsys.readouterr().out
    assert ("Fig. 3, bottleneck: bottleneck-macad-s7 is not finished (a decision run without final.pt; its best.pt "
            "is provisional), not drawn yet") in out
    assert "fig3 bottleneck-macad-s7" not in out
    # The same name committed: drawn from it, and said so (the table of this --runs will not be of it)
    committed = tmp_path / "committed" / "bottleneck-macad-s7"
    committed.mkdir(parents=True)
    (committed / "best.pt").write_bytes(b"")
    assert main(["reproduce", "--suite", str(suite), "--dry-run", "--runs", str(runs),
                 "--checkpoints", str(tmp_path / "committed")]) == 0
    out = capsys.readouterr().out
    assert "fig3 bottleneck-macad-s7" in out
    assert (f"Fig. 3, bottleneck: bottleneck-macad-s7 drawn from the committed {committed}: bottleneck-macad-s7 "
            "is not finished (a decision run without final.pt; its best.pt is provisional)") in out
