"""The results scripts compute what RESULTS.md shows: check them on hand-made CSVs."""
import importlib.util
import re
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]


def load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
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
