"""`sumo-svo recog-curves` (sumo_svo.recognition.curves): the paper's Figs. 4-5 collected from a decision
checkpoint in its own training environment, one CSV row per (variant, agents, episode, step)."""
from __future__ import annotations

import json

import pandas as pd
import pytest

from sumo_svo.checkpoint import sha256
from sumo_svo.cli import build_parser, checkpoint_scenario
from sumo_svo.cli import main as cli_main
from sumo_svo.config import ConfigError, EnvConfig, TrainConfig
from sumo_svo.metrics import read_metadata
from sumo_svo.recognition.curves import SPAWN_FIELDS, curve_plan, curves_env_config, parse_variants
from tests.conftest import ROOT

DECISION = ROOT / "checkpoints" / "bottleneck-truesvo-sparse-s0" / "best.pt"
FULL = ROOT / "checkpoints" / "recog-bottleneck-sparse-full" / "best.pt"
WO_MAP = ROOT / "checkpoints" / "recog-bottleneck-sparse-wo-map" / "best.pt"


@pytest.mark.sumo
def test_recog_curves_writes_every_variant_agents_and_episode_and_the_table_reads_it(tmp_path, capsys, monkeypatch):
    from sumo_svo.analysis.recognition import CURVE_COLUMNS

    csv = tmp_path / "curves.csv"
    argv = ["recog-curves", "--decision", str(DECISION), "--recog", f"full={FULL}", f"wo-map={WO_MAP}",
            "--agents", "8", "--episodes", "1", "--seed", "20000", "--set", "horizon=12", "--csv", str(csv), "--quiet"]
    assert cli_main(argv) == 0
    assert "| full | 8 | 1 |" in capsys.readouterr().out
    df = pd.read_csv(csv, comment="#")
    assert list(df.columns) == CURVE_COLUMNS
    assert set(zip(df["variant"], df["n_agents"], df["episode"])) == {("full", 8, 0), ("wo-map", 8, 0)}
    assert (df["scenario"] == "bottleneck").all() and (df["seed"] == 20000).all()
    assert df["step"].between(0, 12).all() and (df["pairs"] > 0).all() and df["error"].between(0, 1).all()
    per_variant = df.groupby("variant")["step"].apply(list)
    assert per_variant["full"] == per_variant["wo-map"]  # both scored the same steps of the same episode
    meta = read_metadata(csv)
    assert meta["checkpoint"] == str(DECISION) and meta["checkpoint_sha256"] == sha256(DECISION)
    assert meta["recog"] == {"full": str(FULL), "wo-map": str(WO_MAP)} and meta["recog_sha256"]["full"] == sha256(FULL)
    assert meta["agents"] == [8] and meta["episodes"] == 1 and meta["seed"] == 20000
    assert meta["config"]["horizon"] == 12 and meta["config"]["spawn"] == "sparse" and meta["trained_scenario"] == "bottleneck"
    assert not (tmp_path / "curves.csv.partial").exists()

    assert cli_main(["table", "recog-curves", str(csv)]) == 0
    table = capsys.readouterr().out
    assert "| full | 8 | 1 |" in table and "| wo-map | 8 | 1 |" in table

    # The paper's Fig. 5 as data: one traced episode with the first network, drawn from its CSV alone.
    from sumo_svo.analysis.recognition import TRACE_COLUMNS, read_trace, traced_agent

    trace = tmp_path / "episode.csv"
    assert cli_main([*argv[:-3], "--csv", str(tmp_path / "c2.csv"), "--episode-csv", str(trace), "--quiet"]) == 0
    t = read_trace(trace)
    assert list(t.columns) == TRACE_COLUMNS and (t["variant"] == "full").all() and (t["seed"] == 20000).all()
    assert t["agent"].nunique() == 8 and t["step"].max() <= 12 and t.groupby("agent")["svo"].nunique().eq(1).all()
    steps = t[t["error"].notna()][["step", "error", "pairs"]]
    assert (steps["pairs"] > 0).all() and steps["error"].between(0, 1).all()
    # each step's pair-weighted mean over observers is the curves CSV's error of that step (the same episode)
    w = t[t["pairs"] > 0].assign(wsum=lambda d: d["error"] * d["pairs"]).groupby("step")[["wsum", "pairs"]].sum()
    full = df[df["variant"] == "full"].set_index("step")["error"]
    assert (w["wsum"] / w["pairs"]).values == pytest.approx(full.loc[w.index].values, abs=1e-5)
    assert 0 <= traced_agent(t) < 8
    assert cli_main(["plot", "recog-episode", str(trace), "--out", str(tmp_path / "ep.png")]) == 0
    assert (tmp_path / "ep.png").stat().st_size > 10_000
    # a network never scores the episodes of its own dataset (seeds 0..289 for this one)
    capsys.readouterr()
    assert cli_main([*argv[:argv.index("--seed")], "--seed", "5", "--set", "horizon=12", "--csv", str(tmp_path / "c3.csv"),
                     "--quiet"]) == 2
    assert "episode seed 5 is among the 290 episodes (seeds 0..289)" in capsys.readouterr().err
    assert not (tmp_path / "c3.csv").exists()

    # Interrupted: the complete CSV of before stays as it was, the rows so far are only in CSV.partial.
    before = csv.read_bytes()

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("sumo_svo.evaluate.run_episode", interrupted)
    with pytest.raises(KeyboardInterrupt):
        cli_main(argv)
    assert csv.read_bytes() == before
    assert (tmp_path / "curves.csv.partial").read_text().splitlines()[1] == ",".join(CURVE_COLUMNS)


def _checkpoint(tmp_path, env: EnvConfig):
    """A decision checkpoint as far as the environment choice reads it: best.pt and its manifest."""
    ckpt = tmp_path / "best.pt"
    ckpt.write_bytes(b"")
    (tmp_path / "best.json").write_text(json.dumps({"config": TrainConfig(env=env).validate().to_dict()}))
    return ckpt


def test_the_environment_is_the_checkpoints_training_environment(tmp_path):
    trained = EnvConfig(scenario="merge", spawn="packed", spawn_length=40.0, horizon=60, spawn_jitter=0.5,
                        svo="choice:0,1")
    ckpt = _checkpoint(tmp_path, trained)
    assert EnvConfig(scenario="merge").validate().spawn != "packed"  # not the scenario's default layout

    cfg = curves_env_config(ckpt)
    assert (cfg.scenario, cfg.spawn, cfg.spawn_length, cfg.spawn_spacing) == ("merge", "packed", 40.0, None)
    assert cfg.horizon == 60 and cfg.spawn_jitter == 0.5 and cfg.n_agents == 20
    assert cfg.svo == "random" and not cfg.svo_redraw and not cfg.gui  # the figures' SVOs, whatever the training's
    # --set overrides; naming a spawn field replaces the trained layout as a whole (as eval does)
    told = curves_env_config(ckpt, overrides=["horizon=30", "spawn_spacing=12"], n_agents=8)
    assert (told.spawn, told.spawn_length, told.spawn_spacing, told.horizon, told.n_agents) == ("sparse", None, 12.0, 30, 8)
    # another map: its own default layout, the rest of the training environment kept
    other = curves_env_config(ckpt, scenario="bottleneck")
    assert (other.scenario, other.spawn, other.spawn_length, other.horizon) == ("bottleneck", "paper", None, 60)


def test_the_command_line_takes_scenario_and_spawn_from_the_checkpoint(tmp_path, capsys):
    ckpt = _checkpoint(tmp_path, EnvConfig(scenario="merge", spawn="packed", spawn_length=40.0, horizon=60))
    base = ["recog-curves", "--decision", str(ckpt), "--recog", "full=r.pt", "--csv", str(tmp_path / "c.csv")]
    args = build_parser().parse_args([*base, "--set", "horizon=50"])
    meta = checkpoint_scenario(args, "recog-curves")  # what cmd_recog_curves does first
    assert args.scenario == "merge" and meta["trained_spawn"] == {"spawn": "packed", "spawn_length": 40.0, "spawn_spacing": None}
    cfg = curves_env_config(args.checkpoint, args.scenario, args.set)
    assert (cfg.scenario, cfg.spawn, cfg.spawn_length, cfg.horizon) == ("merge", "packed", 40.0, 50)
    # another map is refused before anything runs, as eval refuses it
    assert cli_main([*base, "--scenario", "bottleneck"]) == 2
    assert "trained on scenario 'merge', not 'bottleneck'" in capsys.readouterr().err


def test_plan_variants_and_spawn_fields():
    import sumo_svo.cli as cli

    assert SPAWN_FIELDS == cli.SPAWN_FIELDS
    assert curve_plan(None, None, quick=True) == ([8, 20], 2)
    assert curve_plan(None, None) == ([8, 10, 12, 14, 16, 18, 20], 200)
    assert curve_plan([8], 1, quick=True) == ([8], 1)  # given counts win over --quick's
    for agents, episodes in (([8, 8], 1), ([0], 1), ([8], 0)):
        with pytest.raises(ConfigError):
            curve_plan(agents, episodes)
    assert parse_variants(["full=a.pt", "wo-map=b/c.pt"]) == {"full": "a.pt", "wo-map": "b/c.pt"}
    for bad in (["a.pt"], ["full=a.pt", "full=b.pt"], ["=a.pt"]):
        with pytest.raises(ConfigError):
            parse_variants(bad)


@pytest.mark.sumo
def test_an_interrupted_collection_resumes_to_the_rows_of_an_uninterrupted_one(tmp_path, monkeypatch, capsys):
    import sumo_svo.evaluate as evaluate

    def argv(csv, seed=20000):
        return ["recog-curves", "--decision", str(DECISION), "--recog", f"full={FULL}", "--agents", "8", "6",
                "--episodes", "2", "--seed", str(seed), "--set", "horizon=10", "--csv", str(csv), "--quiet"]

    whole = tmp_path / "whole.csv"
    assert cli_main(argv(whole)) == 0
    expected = pd.read_csv(whole, comment="#")
    assert set(zip(expected["n_agents"], expected["episode"])) == {(8, 0), (8, 1), (6, 0), (6, 1)}

    csv = tmp_path / "curves.csv"
    partial = tmp_path / "curves.csv.partial"
    real, calls = evaluate.run_episode, []

    def stop_at_third(*args, **kwargs):  # the third episode (6 agents, episode 0) never ends
        calls.append(kwargs.get("n_agents"))
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(evaluate, "run_episode", stop_at_third)
    with pytest.raises(KeyboardInterrupt):
        cli_main(argv(csv))
    assert not csv.exists()
    done = pd.read_csv(partial, comment="#")
    assert set(zip(done["n_agents"], done["episode"])) == {(8, 0), (8, 1)}
    # a torn last row (an interruption inside a write) is dropped with the rest of that episode
    with open(partial, "a", encoding="utf-8") as fh:
        fh.write("bottlene")

    calls.clear()
    monkeypatch.setattr(evaluate, "run_episode", lambda *a, **k: (calls.append(k.get("n_agents")), real(*a, **k))[1])
    assert cli_main(argv(csv)) == 0
    assert "resuming at episode 2 of 4" in capsys.readouterr().err
    assert calls == [8, 6, 6]  # the last episode in the file again, then the two not yet run
    pd.testing.assert_frame_equal(pd.read_csv(csv, comment="#"), expected)
    assert not partial.exists()

    # another collection's partial file (another seed) is not resumed: started afresh
    partial.write_text(whole.read_text())
    calls.clear()
    assert cli_main(argv(csv, seed=20100)) == 0
    assert "(they differ in seed); starting afresh" in capsys.readouterr().err
    assert calls == [8, 8, 6, 6] and (pd.read_csv(csv, comment="#")["seed"] >= 20100).all()


@pytest.mark.sumo
def test_reuse_reads_a_csv_of_the_same_collection_and_collects_another(tmp_path, monkeypatch, capsys):
    import sumo_svo.evaluate as evaluate

    csv, trace = tmp_path / "curves.csv", tmp_path / "episode.csv"

    def argv(seed=20000, horizon=10):
        return ["recog-curves", "--decision", str(DECISION), "--recog", f"full={FULL}", "--agents", "6", "--episodes", "1",
                "--seed", str(seed), "--set", f"horizon={horizon}", "--csv", str(csv), "--episode-csv", str(trace),
                "--quiet", "--reuse"]

    assert cli_main(argv()) == 0
    before = csv.read_bytes(), trace.read_bytes()
    real, calls = evaluate.run_episode, []
    monkeypatch.setattr(evaluate, "run_episode", lambda *a, **k: (calls.append(k.get("n_agents")), real(*a, **k))[1])
    assert cli_main(argv()) == 0  # the same collection and episode: read, nothing run
    assert calls == [] and (csv.read_bytes(), trace.read_bytes()) == before
    assert "| full | 6 | 1 |" in capsys.readouterr().out
    elsewhere = tmp_path / "elsewhere"  # --reuse-from: the same files kept in another folder are taken
    moved = [*argv()[:argv().index("--csv")], "--csv", str(elsewhere / "curves.csv"), "--episode-csv",
             str(elsewhere / "episode.csv"), "--quiet", "--reuse-from", str(tmp_path)]
    assert cli_main(moved) == 0 and calls == []
    assert ((elsewhere / "curves.csv").read_bytes(), (elsewhere / "episode.csv").read_bytes()) == before
    import gzip  # the curves CSV kept compressed (docs/results/figs45/*.csv.gz): taken, decompressed; tables read it

    kept = tmp_path / "kept"
    kept.mkdir()
    (kept / "curves.csv.gz").write_bytes(gzip.compress(before[0]))
    (kept / "episode.csv").write_bytes(before[1])
    third = [*moved[:moved.index("--csv")], "--csv", str(tmp_path / "third" / "curves.csv"), "--episode-csv",
             str(tmp_path / "third" / "episode.csv"), "--quiet", "--reuse-from", str(kept)]
    assert cli_main(third) == 0 and calls == [] and (tmp_path / "third" / "curves.csv").read_bytes() == before[0]
    capsys.readouterr()
    assert cli_main(["table", "recog-curves", str(kept / "curves.csv.gz")]) == 0
    assert "| full | 6 | 1 |" in capsys.readouterr().out
    assert cli_main(argv(horizon=8)) == 0  # another environment config: collected again, both files
    assert calls == [6, None] and read_metadata(csv)["config"]["horizon"] == 8
    assert read_metadata(trace)["config"]["horizon"] == 8
