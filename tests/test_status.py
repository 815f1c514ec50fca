"""`sumo-svo sweep --status`: where each run of a grid stands, read from its folder by the sweep's and the
trainer's own rules, without touching anything."""
from __future__ import annotations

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
HEADER = "episode,train_step,wall_s\n"


def a_stopped_run(folder: Path, steps: list[int], walls: list[float]) -> None:
    """A run folder cut off mid-training: its config (budget 100,000) and a train.csv, no final.pt."""
    folder.mkdir(parents=True)
    shutil.copy(COMMITTED / "bottleneck-truesvo-s0" / "config.json", folder / "config.json")
    rows = "".join(f"{k},{s},{w}\n" for k, (s, w) in enumerate(zip(steps, walls)))
    (folder / "train.csv").write_text('# {"commit": "x"}\n' + HEADER + rows)


def test_training_progress_is_the_last_episodes_decisions_over_their_wall_time(tmp_path):
    a_stopped_run(tmp_path / "run", [100, 200, 300, 500], [50.0, 10.0, 10.0, 20.0])
    step, rate = training_progress(tmp_path / "run")
    assert step == 500
    assert rate == pytest.approx((500 - 100) / (10.0 + 10.0 + 20.0))  # the first row only marks where it starts
    assert training_progress(tmp_path / "none") == (None, None)


def test_the_status_of_every_state_a_run_can_be_in(tmp_path, capsys):
    runs = tmp_path / "runs"
    grid = Grid(methods=["truesvo", "macad"], scenarios=["bottleneck"], seeds=[0, 1, 2], steps=100_000).validate()
    finished = runs / "bottleneck-truesvo-s0"  # trained to its budget here, and evaluated
    shutil.copytree(COMMITTED / "bottleneck-truesvo-s0", finished)
    (finished / "voi").mkdir()
    for source in ("true", "noise"):
        (finished / "voi" / f"eval-{source}.csv").write_text("")
    a_stopped_run(runs / "bottleneck-truesvo-s1", [1000, 1100, 1300], [5.0, 10.0, 10.0])

    rows = {r.name: r for r in grid_status(grid, runs, COMMITTED, train_config_of)}
    r = rows["bottleneck-truesvo-s0"]
    budget = json.loads((finished / "config.json").read_text())["total_steps"]
    assert (r.state, r.step, r.evaluated, r.hours_left) == ("finished", json.loads((finished / "final.json").read_text())["step"], True, None)
    assert r.step == budget
    r = rows["bottleneck-truesvo-s1"]
    assert (r.state, r.step, r.budget, r.pid) == ("stopped", 1300, 100_000, None)
    assert r.rate == pytest.approx(15.0) and r.hours_left == pytest.approx((100_000 - 1300) / 15.0 / 3600)
    assert rows["bottleneck-truesvo-s2"].state == "not started" and rows["bottleneck-truesvo-s2"].folder is None
    r = rows["bottleneck-macad-s0"]  # committed at this recipe: the sweep evaluates it, trains nothing
    assert (r.state, r.folder, r.evaluated) == ("committed", COMMITTED / "bottleneck-macad-s0", False)

    (runs / "bottleneck-truesvo-s1" / ".lock").write_text(str(os.getpid()))  # a live process trains there
    r = {r.name: r for r in grid_status(grid, runs, COMMITTED, train_config_of)}["bottleneck-truesvo-s1"]
    assert (r.state, r.pid) == ("training", os.getpid())
    (finished / "final.pt").unlink()  # no final checkpoint: not finished, whatever train.csv says
    r = {r.name: r for r in grid_status(grid, runs, COMMITTED, train_config_of)}["bottleneck-truesvo-s0"]
    assert r.state == "stopped" and not r.evaluated

    table = status_table(list(rows.values()))
    assert "| bottleneck-truesvo-s1 | stopped | 1,300 / 100,000 | 15.0 | 1.8 h | no |" in table
    assert "3 of 6 runs trained, 1 evaluated" in table and "2 not started counted at" in table  # macad s0, s1 committed

    before = sorted((p, p.stat().st_mtime_ns) for p in runs.rglob("*"))
    grid_file = tmp_path / "grid.toml"
    grid_file.write_text('methods = ["truesvo", "macad"]\nscenarios = ["bottleneck"]\nseeds = [0, 1, 2]\n')
    assert main(["sweep", "--grid", str(grid_file), "--runs", str(runs), "--checkpoints", str(COMMITTED), "--status"]) == 0
    out = capsys.readouterr().out
    assert f"| bottleneck-truesvo-s1 | training (pid {os.getpid()}) | 1,300 / 100,000 |" in out
    assert sorted((p, p.stat().st_mtime_ns) for p in runs.rglob("*")) == before  # it only reads


def test_reproduce_dry_run_says_what_the_suite_still_lacks(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)  # the suite file and its recognition paths are relative to the checkout
    runs = tmp_path / "runs"
    assert main(["reproduce", "--dry-run", "--runs", str(runs), "--scenarios", "bottleneck"]) == 0
    out = capsys.readouterr().out
    assert "Table I's runs:" in out and "| bottleneck-macad-s0 | committed |" in out
    assert "| bottleneck-copo-s0 | not started |" in out
    # the bottleneck's committed networks learned the sparse layout's policy: they no longer take the default names
    assert "Figs. 4-5, bottleneck: recognition networks missing: ['checkpoints/recog-bottleneck-full/best.pt'" in out
    assert not runs.exists()  # a dry run writes nothing
