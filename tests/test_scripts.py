"""scripts/seeds.py, the runner over training seeds: its recipe check and its job pool (the tables it
writes are tested with sumo_svo.analysis in test_analysis.py)."""
import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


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
