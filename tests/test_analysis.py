"""sumo_svo.analysis computes the tables and figures of docs/RESULTS.md from result files alone: checked
on hand-made CSVs with known answers, and on the committed CSVs against the committed tables."""
from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sumo_svo.analysis import recognition, seeds, tables, training, voi
from sumo_svo.analysis.markdown import interval_cell, markdown_table
from sumo_svo.cli import main as cli_main
from sumo_svo.config import ConfigError
from sumo_svo.metrics import recognition_errors

ROOT = Path(__file__).resolve().parents[1]
SEEDS = ROOT / "docs" / "results" / "seeds"


def write_csv(path: Path, df: pd.DataFrame) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("# {}\n" + df.to_csv(index=False))
    return path


def test_markdown_table_writes_header_rule_and_rows_and_refuses_a_ragged_row():
    assert markdown_table(["a", "b"], [[1, ""], ["x", 2.5]]).splitlines() == ["| a | b |", "|---|---|", "| 1 |  |", "| x | 2.5 |"]
    with pytest.raises(ValueError, match="3 cells for 2 columns"):
        markdown_table(["a", "b"], [[1, 2, 3]])
    assert interval_cell((1.25, -0.5, 3.0), signed=True) == "+1.2 [-0.5, +3.0]"
    assert interval_cell((93.61, 91.7, 95.74)) == "93.6 [91.7, 95.7]"


def test_svo_table_bins_agents_by_svo(tmp_path):
    rows = [  # svo, success, offroad_step, collision_step, speed
        (0.1, 1, -1, -1, 0.9), (0.15, 0, -1, 10, 0.8),
        (0.9, 0, 2, -1, 0.5), (0.95, 0, 4, -1, 0.7),
    ]
    df = pd.DataFrame(rows, columns=["svo", "success", "offroad_step", "collision_step", "speed"])
    df["offroute_step"] = df["wrong_lane_step"] = -1
    lines = tables.svo_table([str(write_csv(tmp_path / "agents.csv", df))]).splitlines()
    assert lines[2] == "| agents.csv | 0.0-0.2 | 2 | 50.0 | 0.0 | 85.0 | 10 |"
    assert lines[3] == "| agents.csv | 0.8-1.0 | 2 | 0.0 | 100.0 | 60.0 | 3 |"
    assert len(lines) == 4  # empty bins are left out


def test_the_paired_svo_table_pairs_agents_and_bins_them_by_their_own_svo(tmp_path):
    """Per own-SVO bin, both sides and A - B paired by agent: hand-made, the answer known."""
    base = pd.DataFrame({"seed": [7, 7, 8, 8], "agent": ["agent_0", "agent_1"] * 2, "svo": [0.1, 0.9, 0.1, 0.9],
                         "speed": [0.5, 0.5, 0.5, 0.5]})
    a = base.assign(success=[0, 1, 0, 1])  # the egoists crash under A
    b = base.assign(success=[1, 1, 1, 0], speed=[0.4, 0.5, 0.4, 0.5])
    pa, pb = write_csv(tmp_path / "a.csv", a), write_csv(tmp_path / "b.csv", b)
    lines = tables.paired_svo_table([f"{pa},{pb}"], ("true", "noise"), bins=2, resamples=200).splitlines()
    assert lines[2] == "| 0.0-0.5 | 2 | 0.0 | 100.0 | -100.0 [-100.0, -100.0] | 50.0 | 40.0 | +10.0 [+10.0, +10.0] |"
    assert lines[3].startswith("| 0.5-1.0 | 2 | 100.0 | 50.0 | +50.0 [")
    assert lines[4].startswith("| all | 4 | 50.0 | 75.0 | -25.0 [")
    with pytest.raises(ConfigError, match="same episodes, agents and SVOs"):
        tables.paired_svo_table([f"{pa},{write_csv(tmp_path / 'c.csv', b.assign(svo=0.3))}"])
    with pytest.raises(ConfigError, match="A.csv,B.csv"):
        tables.paired_svo_table([str(pa)])
    assert cli_main(["table", "by-svo-paired", f"{pa},{pb}", "--bins", "2", "--resamples", "50"]) == 0


def test_episode_table_gives_mean_and_spread_and_labels_must_match_the_files(tmp_path):
    path = tmp_path / "ep.csv"
    pd.DataFrame({"scenario": ["merge"] * 2, "policy": ["idm"] * 2, "n_agents": [20, 20], "success": [50.0, 70.0]}).to_csv(path, index=False)
    assert "| merge | mine | 2 | 20 | 60.0 ± 10.0 |" in tables.episode_table([str(path)], ["success"], ["mine"])
    assert "| merge | idm | 2 | 20 | 60.0 ± 10.0 |" in tables.episode_table([str(path)], ["success"])
    with pytest.raises(ConfigError, match="one per file"):
        tables.episode_table([str(path)], ["success"], ["a", "b"])


def test_step_table_gives_one_row_per_evaluation_and_marks_the_best_pt_pick(tmp_path):
    run = tmp_path / "merge-macad-s0"
    df = pd.DataFrame({"train_step": [10000, 10000, 20000], "success": [40.0, 60.0, 90.0], "speed": [70.0, 80.0, 75.0]})
    lines = tables.step_table([str(write_csv(run / "eval.csv", df))], ["success", "speed"]).splitlines()
    assert lines[2:] == ["| merge-macad-s0 | 10,000 | 2 | 50.0 | 75.0 |", "| merge-macad-s0 | 20,000 | 1 | 90.0 | 75.0 |"]
    crawl = pd.DataFrame({"train_step": [1, 2, 3], "success": [90.0, 50.0, 60.0], "speed": [15.0, 45.0, 38.0]})
    marked = tables.step_table([str(write_csv(run / "crawl.csv", crawl))], ["success"], best_min_speed=[0, 40]).splitlines()
    assert marked[2:] == ["| merge-macad-s0 | 1 | 1 | 90.0 | yes |  |", "| merge-macad-s0 | 2 | 1 | 50.0 |  | yes |",
                          "| merge-macad-s0 | 3 | 1 | 60.0 |  |  |"]  # 60 % at 38 % speed is under the floor
    write_csv(run / "ep.csv", df.drop(columns="train_step"))
    with pytest.raises(ConfigError, match="no train_step column"):
        tables.step_table([str(run / "ep.csv")], ["success"])


def test_peak_table_compares_the_best_pt_evaluation_with_the_last(tmp_path):
    # a crawler first (under the 40 % floor), the peak at 2, a late drop at 3
    df = pd.DataFrame({"train_step": [1, 2, 2, 3], "success": [95.0, 90.0, 80.0, 60.0], "speed": [15.0, 70.0, 80.0, 82.0]})
    path = str(write_csv(tmp_path / "bottleneck-truesvo-s0" / "eval.csv", df))
    assert tables.peak_table([path]).splitlines()[2] == "| bottleneck-truesvo-s0 | 2 | 85.0 | 75.0 | 3 | 60.0 | 82.0 | -25.0 |"
    # with no floor the crawler is the pick
    assert tables.peak_table([path], best_min_speed=0).splitlines()[2].startswith("| bottleneck-truesvo-s0 | 1 | 95.0 |")
    with pytest.raises(ConfigError, match="one per file"):
        tables.peak_table([path], ["a", "b"])


def test_learning_table_gives_when_each_run_reached_the_threshold_and_its_late_success(tmp_path, capsys):
    def run(name, steps, success):
        return str(write_csv(tmp_path / name / "eval.csv", pd.DataFrame({"train_step": steps, "success": success,
                                                                           "speed": [70.0] * len(steps)})))

    a = [run("a-s0", [10000, 50000], [40.0, 60.0]),  # never reaches 75; late 60
         run("a-s1", [10000, 10000, 50000, 60000], [70.0, 90.0, 70.0, 70.0])]  # 80 at 10k (mean of two); late 70
    b = [run("b-s0", [10000, 50000], [50.0, 80.0]), run("b-s1", [10000, 50000], [76.0, 90.0])]  # late 80, 90
    lines = seeds.learning_table([f"a={a[0]},{a[1]}", f"b={b[0]},{b[1]}"], reference="b").splitlines()
    assert lines[2:5] == ["| a (a-s0) | - | 60.0 |  |", "| a (a-s1) | 10,000 | 70.0 |  |",
                          "| **a** (1 of 2 seeds reached 75 %) |  | 65.0 | -20.0; t [-50.4, +10.4] |"]  # Welch, df = 2
    assert lines[5:] == ["| b (b-s0) | 50,000 | 80.0 |  |", "| b (b-s1) | 10,000 | 90.0 |  |",
                         "| **b** (2 of 2 seeds reached 75 %) |  | 85.0 |  |"]
    assert "late success" not in seeds.learning_table([f"a={a[0]}"]).splitlines()[0]  # no reference: no column
    with pytest.raises(ConfigError, match="no in-training evaluation at or after 70,000"):
        seeds.learning_table([f"a={a[0]}"], late_from=70_000)
    # a window with an end: a-s1's evaluations at 10k only (80), not its later 70s
    assert seeds.learning_table([f"a={a[1]}"], late_from=0, late_until=20_000).splitlines()[2] == "| a (a-s1) | 10,000 | 80.0 |"
    assert "mean success at 0-20,000 (%)" in seeds.learning_table([f"a={a[1]}"], late_from=0, late_until=20_000)
    with pytest.raises(ConfigError, match="no in-training evaluation at 20,000-40,000"):
        seeds.learning_table([f"a={a[0]}"], late_from=20_000, late_until=40_000)
    with pytest.raises(ConfigError, match="before --late-from"):
        seeds.learning_table([f"a={a[0]}"], late_from=20_000, late_until=10_000)
    with pytest.raises(ConfigError, match="LABEL=EVAL_CSV"):
        seeds.learning_table([a[0]])
    with pytest.raises(ConfigError, match="not one of the groups"):
        seeds.learning_table([f"a={a[0]}"], reference="c")
    with pytest.raises(ConfigError, match="no eval.csv named"):
        seeds.learning_table(["a=,"])
    with pytest.raises(ConfigError, match="named twice"):
        seeds.learning_table([f"a={a[0]}", f"b={a[0]}"])
    # one seed a side: the point difference, no interval
    assert seeds.learning_table([f"a={a[0]}", f"b={b[0]}"], reference="b").splitlines()[3].endswith(
        "| 60.0 | -20.0; t n/a (one seed a side: no spread) |")
    # the CLI prints the same table
    assert cli_main(["table", "learning", "--group", f"a={a[0]},{a[1]}", "--group", f"b={b[0]},{b[1]}", "--reference", "b"]) == 0
    assert "| **a** (1 of 2 seeds reached 75 %) |  | 65.0 | -20.0; t [-50.4, +10.4] |" in capsys.readouterr().out


def test_seeds_table_gives_each_seed_and_an_interval_over_seeds(tmp_path):
    paths = {}
    for method, base in (("a", 80.0), ("b", 60.0)):
        for s in range(3):
            df = pd.DataFrame({"seed": range(4), "success": [base + s] * 4, "speed": [50.0] * 4})
            # a run folder names its training seed
            paths.setdefault(method, []).append(str(write_csv(tmp_path / f"{method}-s{s + 5}" / "eval-4.csv", df)))
    text = seeds.seeds_table([f"a={','.join(paths['a'])}", f"b={','.join(paths['b'])}"], ["success"], reference="b", resamples=500)
    lines = text.splitlines()
    assert "| a (seed 7) | 1 | 4 | 82.0 |  |" in lines
    mean_a = next(line for line in lines if line.startswith("| **a**"))
    lo, hi = (float(x) for x in re.search(r"81\.0 \[([\d.]+), ([\d.]+)\]", mean_a).groups())
    assert 80.0 <= lo < 81.0 < hi <= 82.0  # the seeds' spread (80, 81, 82) sets the interval
    # a and b are separate trainings: their seeds are resampled on their own, so a - b spans 18..22
    # (a's worst seed against b's best and back), not the 20 of pairing seed s with seed s
    lo, hi = (float(x) for x in re.search(r"\+20\.0 \[\+([\d.]+), \+([\d.]+)\]", mean_a).groups())
    assert 18.0 <= lo < 20.0 < hi <= 22.0
    # beside it the interval from the seed means, Welch's: a's and b's seeds each spread 80..82 and 60..62
    t_lo, t_hi = (float(x) for x in re.search(r"; t \[\+([\d.]+), \+([\d.]+)\]", mean_a).groups())
    assert t_lo < lo and t_hi > hi and (t_hi - t_lo) / 2 == pytest.approx(2.7764 * (2 / 3) ** 0.5, abs=0.06)
    assert seeds.seeds_table({"a": paths["a"], "b": paths["b"]}, ["success"], "b", 500) == text  # dict form, same table
    with pytest.raises(ConfigError, match="not one of the groups"):
        seeds.seeds_table([f"a={paths['a'][0]}"], ["success"], reference="c")
    # separate trainings need not list the same seeds; the same runs (one policy under two sources) must
    assert "+19.0 [" in seeds.seeds_table({"a": paths["a"][:2], "b": paths["b"][1:]}, ["success"], "b", 50)  # 80.5 - 61.5
    same = {}
    for source, shift in (("true", 0.0), ("noise", -1.0)):  # each seed's one checkpoint, evaluated twice
        for s in range(3):
            df = pd.DataFrame({"seed": range(4), "success": [80.0 + 5 * s + shift] * 4})
            path = tmp_path / f"c-s{s}" / f"eval-{source}.csv"
            path.parent.mkdir(exist_ok=True)
            path.write_text('# {"checkpoint_sha256": "%s"}\n' % (str(s) * 64) + df.to_csv(index=False))
            same.setdefault(source, []).append(str(path))
    paired = seeds.seeds_table(same, ["success"], "noise", 500)
    assert "+1.0 [+1.0, +1.0]" in paired  # the seeds' spread (80, 85, 90) cancels seed by seed
    assert "+1.0 [+1.0, +1.0]; t [+1.0, +1.0]" in paired  # the interval from the per-seed means agrees
    with pytest.raises(ConfigError, match="share 3 trained run"):  # the same runs listed in another order
        seeds.seeds_table({"true": same["true"], "noise": list(reversed(same["noise"]))}, ["success"], "noise", 50)
    with pytest.raises(ConfigError, match="share 1 trained run"):  # partly the same runs (seed 1)
        seeds.seeds_table({"true": same["true"][:2], "noise": same["noise"][1:]}, ["success"], "noise", 50)
    loose = tmp_path / "loose.csv"  # no seed in its path or metadata: its position in the group names it
    pd.DataFrame({"seed": range(4), "success": [1.0] * 4}).to_csv(loose, index=False)
    assert "| a (seed #1) | 1 | 4 | 1.0 |" in seeds.seeds_table([f"a={paths['a'][0]},{loose}"], ["success"]).splitlines()


def test_the_table_command_regenerates_the_committed_merge_seeds_tables(capsys):
    """`sumo-svo table runs` over the committed evaluations gives docs/results/seeds/seeds-merge.md (the
    runner appends its notes on reused checkpoints below the tables; those come from no CSV)."""
    assert cli_main(["table", "runs", str(SEEDS), "--scenario", "merge", "--methods", "truesvo", "macad"]) == 0
    printed = capsys.readouterr().out
    committed = (SEEDS / "seeds-merge.md").read_text()
    tables_part = committed.split("\n\n- ")[0].rstrip("\n")  # the notes start with "- "
    assert printed.rstrip("\n") == tables_part
    assert printed.count("| **") == 4  # two methods, then true against noise for truesvo (macad has no true/noise runs)


@pytest.mark.parametrize("scenario", ["bottleneck", "merge"])
def test_the_committed_figs45_table_comes_from_the_committed_curves_csv(scenario, capsys):
    figs45 = ROOT / "docs" / "results" / "figs45"
    assert cli_main(["table", "recog-curves", str(figs45 / f"recog-curves-{scenario}.csv.gz")]) == 0
    printed = capsys.readouterr().out.rstrip("\n")
    assert printed == (figs45 / f"figs45-{scenario}.md").read_text().rstrip("\n")
    assert printed == (ROOT / "docs" / "results" / "reproduce" / f"figs45-{scenario}.md").read_text().rstrip("\n")


def test_the_by_step_table_of_the_committed_merge_checkpoints_is_the_committed_one(capsys):
    evals = [str(ROOT / "checkpoints" / f"merge-{m}-s2" / "eval.csv") for m in ("truesvo", "macad")]
    assert cli_main(["table", "by-step", *evals, "--metrics", "success", "crash", "speed", "--best-min-speed", "0", "40"]) == 0
    assert capsys.readouterr().out == (SEEDS / "bystep-merge-s2.md").read_text()


def test_runner_tables_name_what_is_missing(tmp_path):
    with pytest.raises(ConfigError, match="evaluations missing: .*merge-macad-s0/eval-200.csv"):
        seeds.runner_tables(tmp_path, "merge", ["truesvo", "macad"], [0])
    (tmp_path / "merge-macad-s3").mkdir()
    (tmp_path / "merge-macad-s1").mkdir()
    (tmp_path / "merge-macad-choice01-s2").mkdir()  # another recipe's run
    assert seeds.seeds_in(tmp_path, "merge", "macad") == [1, 3]


def voi_report(folder: Path, sources: dict) -> Path:
    folder.mkdir(parents=True)
    (folder / "voi.json").write_text(json.dumps({"reference": "true", "sources": sources}))
    return folder


def test_voi_summary_takes_every_number_from_the_report(tmp_path):
    true = {"success": [90.0, 88.0, 92.0], "speed": [70.0, 69.0, 71.0], "speed_gap": [-5.0, -6.5, -3.25],
            "lower_svo_first": [0.625, 0.5, 0.75], "contested_pairs": 40}
    noise = {"success_diff": [-2.0, -3.0, -1.0], "speed_diff": [0.5, -0.5, 1.5]}
    folder = voi_report(tmp_path / "run", {"true": true, "noise": noise})
    lines = voi.voi_summary([f"mine={folder}", str(folder)]).splitlines()
    assert lines[2] == ("| mine | 90.0 / 70.0 | -2.0 [-3.0, -1.0] | +0.5 [-0.5, +1.5] |  |  | -5.0 [-6.5, -3.2] | "
                        "62.5 [50.0, 75.0] (40 pairs) |")  # sources it lacks leave their cells empty
    assert lines[3].startswith("| run |")  # a bare folder is labelled by its name
    with pytest.raises(ConfigError, match="no such report"):
        voi.voi_summary([str(tmp_path / "absent")])


def test_recognition_errors_are_the_absolute_errors_of_the_valid_pairs():
    svo = np.array([0.0, 0.5, 1.0], dtype=np.float32)
    estimates = np.array([[0.75, 0.1], [0.25, 0.9]], dtype=np.float32)
    who = np.array([[2, -1], [0, 1]])
    slots = np.array([[True, False], [True, True]])
    err = recognition_errors(estimates, svo, who, slots)
    np.testing.assert_allclose(err[slots], [0.25, 0.25, 0.4], rtol=1e-6)
    assert np.isnan(err[0, 1])  # an empty slot has no error, not the error against agent 0


def test_curves_summary_averages_steps_within_an_episode_first():
    rows = []
    for step, error in enumerate([0.1, 0.3, 0.5]):  # episode 0: per-step mean 0.3
        rows.append(("bottleneck", "full", 8, 0, 100, step, error, 5))
    rows.append(("bottleneck", "full", 8, 1, 101, 0, 0.1, 50))  # episode 1: one step at 0.1
    df = pd.DataFrame(rows, columns=recognition.CURVE_COLUMNS)
    assert recognition.curves_summary(df).splitlines()[2] == "| full | 8 | 2 | 0.2000 ± 0.1000 |"
    assert "difference" not in recognition.curves_summary(df)  # one variant: nothing to compare


def test_curves_summary_pairs_each_variant_with_full_by_agents_and_episode():
    rows = []
    for n in (8, 20):
        for k in range(4):
            for v, err in (("full", 0.1 + 0.01 * k), ("wo-map", 0.15 + 0.01 * k), ("wo-attention", 0.1 + 0.01 * k)):
                rows.append(("merge", v, n, k, 20_000 + k, 0, err, 3))
    rows.append(("merge", "wo-map", 8, 9, 20_009, 0, 0.9, 3))  # an episode full did not score: left out of the pairs
    df = pd.DataFrame(rows, columns=recognition.CURVE_COLUMNS)
    lines = recognition.curves_summary(df, resamples=200).splitlines()
    assert "| wo-map - full | 8 | +0.0500 [+0.0500, +0.0500] | 100.0 |" in lines
    assert "| wo-attention - full | 8 | +0.0000 [+0.0000, +0.0000] | 0.0 |" in lines


def test_recognition_runs_table_reads_manifest_and_log(tmp_path):
    run = tmp_path / "recog-merge-full"
    run.mkdir()
    (run / "best.json").write_text(json.dumps({
        "scenario": "merge", "model": {"variant": "full"}, "val_episodes": 34, "best_val_mae": 0.20841,
        "baselines": {"chance_0.5": 0.2441, "best_constant": 0.492, "best_constant_mae": 0.24408}}))
    write_csv(run / "train.csv", pd.DataFrame({"updates": [4000, 8000], "samples_per_s": [3000.0, 3124.4]}))
    assert recognition.runs_table([str(run)]).splitlines()[2] == \
        "| merge | full | 8,000 | 34 | 0.2084 | 0.2441 | 0.492 (0.2441) | 3124 | - |"
    manifest = json.loads((run / "best.json").read_text())
    (run / "best.json").write_text(json.dumps({**manifest, "dataset": {"fingerprint": "ab" * 32}}))
    assert recognition.runs_table([str(run)]).splitlines()[2].endswith("| 3124 | abababababab |")


def test_plots_are_drawn_from_csvs(tmp_path):
    run = tmp_path / "merge-truesvo-s0"
    write_csv(run / "train.csv", pd.DataFrame({"train_step": [10, 20, 30], "success": [10.0, 20.0, 30.0], "speed": [50.0] * 3}))
    write_csv(run / "eval.csv", pd.DataFrame({"train_step": [20, 20], "success": [40.0, 50.0], "speed": [60.0, 61.0], "n_agents": [20, 20]}))
    assert cli_main(["plot", "training", str(run), "--out", str(tmp_path / "t.png"), "--window", "2"]) == 0
    assert (tmp_path / "t.png").read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(ConfigError, match="no train.csv"):
        training.plot_training([str(tmp_path)], tmp_path / "x.png")
    curves = ROOT / "docs" / "results" / "recog-curves-merge.csv"
    assert cli_main(["plot", "recog-curves", str(curves), "--out", str(tmp_path / "r.png")]) == 0
    assert (tmp_path / "r.png").read_bytes()[:4] == b"\x89PNG"


def test_the_scripts_cited_in_results_still_print_the_package_tables(tmp_path):
    path = write_csv(tmp_path / "ep.csv", pd.DataFrame({"scenario": ["merge"], "policy": ["idm"], "n_agents": [20], "success": [50.0]}))
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "results_table.py"), str(path), "--metrics", "success"],
                         capture_output=True, text=True, check=True, cwd=ROOT).stdout
    assert out.strip() == tables.episode_table([str(path)], ["success"])


ALLOWED = {"numpy", "pandas", "matplotlib", "sumo_svo.config", "sumo_svo.errors", "sumo_svo.metrics", "sumo_svo.stats"}


def test_the_analysis_package_imports_nothing_above_the_ground_floor():
    """Tables and plots work from CSVs alone: no environment, learner, recognition training or CLI."""
    stdlib = set(sys.stdlib_module_names)
    for path in (ROOT / "sumo_svo" / "analysis").glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level:
                targets = ["sumo_svo.analysis" if node.level == 1 else "sumo_svo." + (node.module or "")]
            elif isinstance(node, ast.ImportFrom):
                targets = [node.module]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            for target in targets:
                top = target.split(".")[0]
                assert top in stdlib or top in ALLOWED or target in ALLOWED or target == "sumo_svo.analysis", \
                    f"{path.name} imports {target}"


def test_the_table_command_defaults_are_the_packages():
    """cli.py names the default columns without importing pandas at start-up: they must stay the package's."""
    from sumo_svo.cli import build_parser

    assert build_parser().parse_args(["table", "episodes", "x.csv"]).metrics == tables.DEFAULT_METRICS
    assert build_parser().parse_args(["table", "runs", "runs", "--scenario", "merge"]).metrics == seeds.RUNNER_METRICS


@pytest.mark.parametrize("scenario", ["bottleneck", "merge"])
def test_the_committed_fig3_table_comes_from_the_committed_shared_svo_csvs(scenario):
    """docs/results/reproduce/fig3-<scenario>.md from docs/results/fig3/ alone: every curve of the committed suite
    (Recog's included), labelled and ordered as `make reproduce` does."""
    from sumo_svo.experiments.reproduce import Suite, fig3_curves, fig3_markdown

    suite = Suite.from_toml(ROOT / "grids" / "reproduce.toml").validate()
    items = [f"{label}={ROOT / 'docs' / 'results' / 'fig3' / folder}" for label, folder, _, _ in fig3_curves(suite, scenario)]
    assert any(i.startswith("Recog=") for i in items) and all(Path(i.split("=", 1)[1]).is_dir() for i in items), items
    made = fig3_markdown(items, "MACAD", 10_000)
    assert made.rstrip() + "\n" == (ROOT / "docs" / "results" / "reproduce" / f"fig3-{scenario}.md").read_text()
