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
