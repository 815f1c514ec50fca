"""The results scripts compute what RESULTS.md shows: check them on hand-made CSVs."""
import importlib.util
import re
import sys
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]


def load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_svo_table_bins_agents_by_svo(tmp_path):
    rows = [  # svo, success, offroad_step, collision_step, speed
        (0.1, 1, -1, -1, 0.9), (0.15, 0, -1, 10, 0.8),
        (0.9, 0, 2, -1, 0.5), (0.95, 0, 4, -1, 0.7),
    ]
    df = pd.DataFrame(rows, columns=["svo", "success", "offroad_step", "collision_step", "speed"])
    df["offroute_step"] = df["wrong_lane_step"] = -1
    path = tmp_path / "agents.csv"
    path.write_text("# meta\n" + df.to_csv(index=False))
    lines = load("results_table").svo_table([str(path)]).splitlines()
    assert lines[2] == "| agents.csv | 0.0-0.2 | 2 | 50.0 | 0.0 | 85.0 | 10 |"
    assert lines[3] == "| agents.csv | 0.8-1.0 | 2 | 0.0 | 100.0 | 60.0 | 3 |"
    assert len(lines) == 4  # empty bins are left out


def test_table_labels_must_match_the_files(tmp_path):
    path = tmp_path / "ep.csv"
    pd.DataFrame({"scenario": ["merge"] * 2, "policy": ["idm"] * 2, "n_agents": [20, 20], "success": [50.0, 70.0]}).to_csv(path, index=False)
    mod = load("results_table")
    assert "| merge | mine | 2 | 20 | 60.0 ± 10.0 |" in mod.table([str(path)], ["success"], ["mine"])
    with pytest.raises(SystemExit, match="one per file"):
        mod.table([str(path)], ["success"], ["a", "b"])


def test_step_table_gives_one_row_per_evaluation(tmp_path):
    run = tmp_path / "merge-macad-s0"
    run.mkdir()
    df = pd.DataFrame({"train_step": [10000, 10000, 20000], "success": [40.0, 60.0, 90.0], "speed": [70.0, 80.0, 75.0]})
    (run / "eval.csv").write_text("# meta\n" + df.to_csv(index=False))
    mod = load("results_table")
    lines = mod.step_table([str(run / "eval.csv")], ["success", "speed"]).splitlines()
    assert lines[2:] == ["| merge-macad-s0 | 10,000 | 2 | 50.0 | 75.0 |", "| merge-macad-s0 | 20,000 | 1 | 90.0 | 75.0 |"]
    crawl = pd.DataFrame({"train_step": [1, 2, 3], "success": [90.0, 50.0, 60.0], "speed": [15.0, 45.0, 38.0]})
    (run / "crawl.csv").write_text("# meta\n" + crawl.to_csv(index=False))
    marked = mod.step_table([str(run / "crawl.csv")], ["success"], best_min_speed=[0, 40]).splitlines()
    assert marked[2:] == ["| merge-macad-s0 | 1 | 1 | 90.0 | yes |  |", "| merge-macad-s0 | 2 | 1 | 50.0 |  | yes |",
                          "| merge-macad-s0 | 3 | 1 | 60.0 |  |  |"]  # 60 % at 38 % speed is under the floor
    (run / "ep.csv").write_text(df.drop(columns="train_step").to_csv(index=False))
    with pytest.raises(SystemExit, match="no train_step column"):
        mod.step_table([str(run / "ep.csv")], ["success"])


def test_seeds_table_gives_each_seed_and_an_interval_over_seeds(tmp_path):
    paths = {}
    for method, base in (("a", 80.0), ("b", 60.0)):
        for s in range(3):
            p = tmp_path / f"{method}-s{s + 5}" / "eval-4.csv"  # a run folder names its training seed
            p.parent.mkdir()
            pd.DataFrame({"seed": range(4), "success": [base + s] * 4, "speed": [50.0] * 4}).to_csv(p, index=False)
            paths.setdefault(method, []).append(str(p))
    mod = load("results_table")
    text = mod.seeds_table([f"a={','.join(paths['a'])}", f"b={','.join(paths['b'])}"], ["success"], reference="b", resamples=500)
    lines = text.splitlines()
    assert "| a (seed 7) | 1 | 4 | 82.0 |  |" in lines
    mean_a = next(line for line in lines if line.startswith("| **a**"))
    lo, hi = (float(x) for x in re.search(r"81\.0 \[([\d.]+), ([\d.]+)\]", mean_a).groups())
    assert 80.0 <= lo < 81.0 < hi <= 82.0  # the seeds' spread (80, 81, 82) sets the interval
    assert "+20.0 [+20.0, +20.0]" in mean_a  # a - b = 20 in every pairing
    with pytest.raises(SystemExit, match="not one of the groups"):
        mod.seeds_table([f"a={paths['a'][0]}"], ["success"], reference="c")
    loose = tmp_path / "loose.csv"  # no seed in its path or metadata: its position in the group names it
    pd.DataFrame({"seed": range(4), "success": [1.0] * 4}).to_csv(loose, index=False)
    assert "| a (seed #1) | 1 | 4 | 1.0 |" in mod.seeds_table([f"a={paths['a'][0]},{loose}"], ["success"]).splitlines()


def test_seeds_reuses_a_committed_run_only_for_the_same_recipe(tmp_path):
    import json

    seeds = load("seeds")
    assert seeds.tag_of("random") == "" and seeds.tag_of("choice:0,1") == "-choice01"

    def committed(name, cfg):
        folder = tmp_path / name
        folder.mkdir()
        (folder / "best.pt").write_bytes(b"")
        (folder / "config.json").write_text(json.dumps(cfg.to_dict()))
        return folder

    assert seeds.committed_differences(tmp_path / "absent", seeds.wanted_config("bottleneck", "truesvo", 0, 100, "random", [])) is None
    truesvo = seeds.wanted_config("bottleneck", "truesvo", 0, 100, "random", [])
    old = seeds.wanted_config("bottleneck", "truesvo", 0, 100, "random", ["eval_episodes=20"])
    learned, kept = seeds.committed_differences(committed("same", old), truesvo)
    assert learned == {} and kept == {"eval_episodes": (20, 50)}  # bookkeeping differs: reused, and said so
    longer = seeds.wanted_config("bottleneck", "truesvo", 0, 200, "random", [])
    assert "total_steps" in seeds.committed_differences(committed("budget", old), longer)[0]  # another budget: trained anew
    d50 = seeds.wanted_config("bottleneck", "truesvo", 0, 100, "random", ["env.reward.neighbour_distance=50"])
    assert "env.reward.neighbour_distance" in seeds.committed_differences(committed("d50", d50), truesvo)[0]
    # MACAD learns its own reward: a setting that only mixes rewards does not make its run another recipe
    macad_d50 = seeds.wanted_config("bottleneck", "macad", 0, 100, "random", ["env.reward.neighbour_distance=50"])
    macad = seeds.wanted_config("bottleneck", "macad", 0, 100, "random", [])
    assert seeds.committed_differences(committed("macad", macad_d50), macad)[0] == {}
    assert seeds.learns_own_reward_only("macad") and not seeds.learns_own_reward_only("truesvo")


def test_seeds_tasks_run_their_follow_ups_and_a_failure_stops_nothing_else(tmp_path):
    seeds = load("seeds")
    done = []
    py = sys.executable
    ok = seeds.Task("a", [py, "-c", "print('a')"], tmp_path / "a.log",
                    then=[seeds.Task("a2", [py, "-c", "print('a2')"], tmp_path / "a.log", after=lambda: done.append("a2"))])
    bad = seeds.Task("b", [py, "-c", "import sys; sys.exit(3)"], tmp_path / "b.log",
                     then=[seeds.Task("never", [py, "-c", "pass"], tmp_path / "b.log", after=lambda: done.append("never"))])
    other = seeds.Task("c", [py, "-c", "print('c')"], tmp_path / "c.log", after=lambda: done.append("c"))
    lost = seeds.Task("d", [py, "-c", "pass"], tmp_path / "d.log", after=lambda: (tmp_path / "missing.csv").read_text())
    stopped = seeds.Task("e", [py, "-c", f"import sys; sys.exit({seeds.STOPPED})"], tmp_path / "e.log",
                         then=[seeds.Task("never2", [py, "-c", "pass"], tmp_path / "e.log", after=lambda: done.append("never2"))])
    failed = seeds.run_tasks([ok, bad, other, lost, stopped], jobs=2)
    assert sorted(t.name for t in failed) == ["b", "d", "e"]  # a failing follow-up step is a failure, not a crash
    assert sorted(done) == ["a2", "c"]  # b's follow-up never ran; the others all did
    assert "a2" in (tmp_path / "a.log").read_text()  # the logs append, one command after the other


def test_peak_table_compares_the_best_pt_evaluation_with_the_last(tmp_path):
    run = tmp_path / "bottleneck-truesvo-s0"
    run.mkdir()
    # a crawler first (under the 40 % floor), the peak at 2, a late drop at 3
    df = pd.DataFrame({"train_step": [1, 2, 2, 3], "success": [95.0, 90.0, 80.0, 60.0], "speed": [15.0, 70.0, 80.0, 82.0]})
    (run / "eval.csv").write_text("# meta\n" + df.to_csv(index=False))
    mod = load("results_table")
    lines = mod.peak_table([str(run / "eval.csv")]).splitlines()
    assert lines[2] == "| bottleneck-truesvo-s0 | 2 | 85.0 | 75.0 | 3 | 60.0 | 82.0 | -25.0 |"
    # with no floor the crawler is the pick
    assert mod.peak_table([str(run / "eval.csv")], best_min_speed=0).splitlines()[2].startswith("| bottleneck-truesvo-s0 | 1 | 95.0 |")
    with pytest.raises(SystemExit, match="one per file"):
        mod.peak_table([str(run / "eval.csv")], ["a", "b"])
