import subprocess
import sys

import pytest

from sumo_svo.metrics import EPISODE_COLUMNS, AGENT_COLUMNS, read_metadata, read_rows

pytestmark = pytest.mark.sumo


def run(*args):
    return subprocess.run([sys.executable, "-m", "sumo_svo.cli", *args], capture_output=True, text=True)


def test_rollout_writes_episode_and_agent_csvs(tmp_path):
    ep, ag = tmp_path / "ep.csv", tmp_path / "ag.csv"
    proc = run("rollout", "--scenario", "merge", "--policy", "idm", "--episodes", "2", "--agents", "20", "--seed", "5",
               "--csv", str(ep), "--agents-csv", str(ag), "--set", "horizon=20", "--quiet")
    assert proc.returncode == 0, proc.stderr
    rows = read_rows(ep)
    assert list(rows[0]) == EPISODE_COLUMNS and len(rows) == 2
    assert [r["seed"] for r in rows] == ["5", "6"] and all(r["n_agents"] == "20" for r in rows)
    assert all(float(r["success"]) + float(r["crash"]) + float(r["removed_by_sumo"]) == pytest.approx(100.0) for r in rows)
    meta = read_metadata(ep)
    assert meta["config"]["horizon"] == 20 and meta["policy"] == "idm" and meta["seed"] == 5
    agents = read_rows(ag)
    assert list(agents[0]) == AGENT_COLUMNS and len(agents) == 40
    assert "success" in proc.stdout


def test_rollout_is_reproducible(tmp_path):
    outs = []
    for k in range(2):
        path = tmp_path / f"r{k}.csv"
        assert run("rollout", "--scenario", "bottleneck", "--policy", "random", "--episodes", "2", "--seed", "1",
                   "--csv", str(path), "--set", "horizon=15", "--quiet").returncode == 0
        outs.append([{k2: v for k2, v in r.items() if k2 != "wall_s"} for r in read_rows(path)])
    assert outs[0] == outs[1]


def test_render_png_and_fcd(tmp_path):
    png, fcd = tmp_path / "ep.png", tmp_path / "fcd.xml"
    proc = run("render", "--scenario", "bottleneck", "--agents", "6", "--out", str(png), "--fcd", str(fcd), "--set", "horizon=8")
    assert proc.returncode == 0, proc.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = fcd.read_text()
    assert "<fcd-export" in text and 'id="agent_0"' in text
    assert "6 agents" in proc.stdout and " %" in proc.stdout  # percentages, as rollout prints them


def test_rendered_titles_tell_no_outcome_before_it_happens():
    from sumo_svo.config import EnvConfig
    from sumo_svo.env import SVOEnv
    from sumo_svo.evaluate import record_episode
    from sumo_svo.policies import make_policy
    from sumo_svo.render import frame_title

    env = SVOEnv(EnvConfig(scenario="bottleneck", n_agents=4, horizon=6))
    try:
        rec = record_episode(env, make_policy("idm", 0), 0)
    finally:
        env.close()
    first, last = frame_title("b", rec, 0, 0.25), frame_title("b", rec, len(rec["poses"]) - 1, 0.25)
    assert "arrived 0, crashed 0" in first and "success" not in first
    assert "success" in last and len(rec["arrived"]) == len(rec["poses"]) == 7


@pytest.mark.parametrize(
    "args, message",
    [
        (["rollout", "--scenario", "nowhere"], "unknown scenario 'nowhere'"),
        (["rollout", "--agents", "99"], "99 agents requested"),
        (["rollout", "--set", "reward.nope=1"], "no field 'nope'"),
    ],
)
def test_bad_input_gives_a_clear_error(args, message):
    proc = run(*args)
    assert proc.returncode == 2 and message in proc.stderr


def test_bad_svo_argument():
    proc = run("rollout", "--svo", "fixed:1.5")
    assert proc.returncode == 2 and "PHI must lie in [0, 1]" in proc.stderr


def test_eval_runs_a_checkpoint_on_its_own_scenario_unless_told(tmp_path):
    from pathlib import Path

    merge = str(Path(__file__).resolve().parents[1] / "checkpoints" / "merge-truesvo-s0" / "best.pt")
    refused = run("eval", "--checkpoint", merge, "--scenario", "bottleneck", "--episodes", "1")
    assert refused.returncode == 2 and "trained on scenario 'merge', not 'bottleneck'" in refused.stderr
    assert "--allow-other-scenario" in refused.stderr
    own, other = tmp_path / "own.csv", tmp_path / "other.csv"
    quick = ["--episodes", "1", "--agents", "3", "--set", "horizon=4", "--quiet"]
    assert run("eval", "--checkpoint", merge, "--csv", str(own), *quick).returncode == 0  # no --scenario: the merge
    assert read_rows(own)[0]["scenario"] == "merge" and read_metadata(own)["trained_scenario"] == "merge"
    # ... and on its own spawn layout (saved before named layouts: sparse), unless --set spawn= says otherwise.
    trained_spawn = {"spawn": "sparse", "spawn_length": None, "spawn_spacing": None}
    assert read_metadata(own)["trained_spawn"] == trained_spawn and read_metadata(own)["config"]["spawn"] == "sparse"
    paper = tmp_path / "paper.csv"
    assert run("eval", "--checkpoint", merge, "--csv", str(paper), "--set", "spawn=paper", *quick).returncode == 0
    assert read_metadata(paper)["config"]["spawn"] == "paper" and "trained_spawn" not in read_metadata(paper)
    proc = run("eval", "--checkpoint", merge, "--scenario", "bottleneck", "--allow-other-scenario", "--csv", str(other), *quick)
    assert proc.returncode == 0, proc.stderr
    meta = read_metadata(other)
    assert read_rows(other)[0]["scenario"] == "bottleneck" and meta["allow_other_scenario"] is True
    assert meta["trained_scenario"] == "merge"
