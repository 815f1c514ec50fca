"""`sumo-svo reproduce` (`make reproduce`): the suite file, and a whole tiny suite (training first, stage 2
too) that writes every expected CSV, table and figure, CoPO's evaluations drawing its learned coordination
factor and Fig. 3 setting it to the shared value; where the suite finds its recognition networks, and how it
tells a stage 2 that cannot start."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from sumo_svo.cli import main, train_config_of
from sumo_svo.errors import ConfigError
from sumo_svo.experiments.grid import Grid
from sumo_svo.experiments.reproduce import Suite, fig3_curves, reproduce
from sumo_svo.experiments.sweep import Commands
from sumo_svo.metrics import read_metadata
from sumo_svo.pool import LocalPool

ROOT = Path(__file__).resolve().parents[1]
TINY_SET = ["model.d_vehicle=12", "model.d_svo=4", "model.point_hidden=8", "model.heads=2", "model.head_hidden=32",
            "sac.learning_starts=40", "sac.batch_size=32", "sac.buffer_size=5000", "env.horizon=20", "env.n_agents=4",
            "eval_episodes=1", "eval_agents=4", "checkpoint_every=25", "save_buffer=false"]


def test_the_committed_suite_names_the_papers_experiments():
    suite = Suite.from_toml(ROOT / "grids" / "reproduce.toml").validate()
    assert suite.table1.methods == ["macad", "copo", "copo-fixed", "truesvo", "ownsvo"]
    assert suite.table1.seeds == [0, 1, 2] and suite.table1.episodes == 200 and suite.table1.agents == 20
    assert suite.paper["merge"]["TrueSVO"] == [82.9, 17.2, 60.0]  # quoted from the paper's Table I
    quick = suite.quick(train=True)
    assert quick.table1.seeds == [0] and quick.table1.steps == 300 and quick.fig3_values == [0.0, 0.5, 1.0]
    # every seed's TrueSVO has its own full network (Table I's Recog row); the ablations serve the figures' seed
    assert suite.stage2_seeds("full") == [0, 1, 2] and suite.stage2_seeds("wo-map") == suite.stage2_seeds("wo-attention") == [0]
    assert [suite.stage2_budget(s) for s in (0, 1, 2)] == [150000, 50000, 50000]  # the committed networks' budgets
    import io

    from sumo_svo.experiments.reproduce import print_plan

    plan = io.StringIO()
    print_plan(suite, Path("out"), train=True, file=plan)
    assert "full on seed(s) [0, 1, 2], wo-map on seed(s) [0], wo-attention on seed(s) [0]" in plan.getvalue()
    # Fig. 3 has Recog's curve: TrueSVO's run with the full network of the figure's seed; and its two controls
    assert suite.fig3_sources == {"truesvo": ["recog:checkpoints/recog-{scenario}-s{seed}-full/best.pt",
                                             "constant:0.5", "noise"]}
    labels = [label for label, *_ in fig3_curves(suite, "merge")]
    assert labels == ["MACAD", "CoPO", "CoPO (fixed SVO)", "TrueSVO", "Recog", "TrueSVO, neighbours constant:0.5",
                      "TrueSVO, neighbours noise"], labels


def test_a_bad_suite_file_says_what_is_wrong(tmp_path):
    bad = tmp_path / "s.toml"
    bad.write_text("[table1]\nmethods = ['macad']\n[fig3]\nmethods = ['truesvo']\n")
    with pytest.raises(ConfigError, match="fig3/figs45 method 'truesvo'"):
        Suite.from_toml(bad).validate()
    bad.write_text("[tables]\n")
    with pytest.raises(ConfigError, match="unknown sections"):
        Suite.from_toml(bad)
    bad.write_text("[table1]\nmethods = ['truesvo']\n[fig3]\nmethods = []\n[stage2]\nother_seeds_updates = 0\n")
    with pytest.raises(ConfigError, match="stage2.other_seeds_updates must be >= 1"):
        Suite.from_toml(bad).validate()
    bad.write_text("[table1]\nmethods = ['macad', 'truesvo']\n[fig3]\nmethods = ['macad']\n[fig3.sources]\ntruesvo = ['noise']\n")
    with pytest.raises(ConfigError, match=r"\[fig3.sources\] 'truesvo': not one of \[fig3\] methods"):
        Suite.from_toml(bad).validate()
    bad.write_text("[table1]\nmethods = ['truesvo']\n[fig3]\nmethods = ['truesvo']\n[fig3.sources]\ntruesvo = 'noise'\n")
    with pytest.raises(ConfigError, match="give a list of source specs"):
        Suite.from_toml(bad).validate()


def test_fig3_plays_each_source_curve_on_its_methods_run_and_draws_it_beside_the_others(tmp_path):
    # [fig3.sources]: Recog's curve is TrueSVO's checkpoint under `shared-svo --neighbour-svo recog:...`, into a
    # folder of its own, its kept evaluations taken from the folder of the same name; a network not there yet
    # is named with the way to make it, and the other curves still run.
    import dataclasses
    import shutil

    from sumo_svo.experiments.reproduce import figure_tasks, write_outputs

    suite = Suite.from_toml(ROOT / "grids" / "reproduce.toml").validate()
    suite = dataclasses.replace(suite, table1=dataclasses.replace(suite.table1, scenarios=["bottleneck"]))
    results = tmp_path / "results"
    folder = "bottleneck-truesvo-s0-recog-recog-bottleneck-s0-full"
    (results / "fig3" / folder).mkdir(parents=True)
    tasks, notes = figure_tasks(suite, Commands(main, train_config_of), tmp_path / "out", tmp_path / "runs",
                                (ROOT / "checkpoints").resolve(), results=results)
    argv = {t.name: t.args[1] for t in tasks}
    recog = argv[f"fig3 {folder}"]
    assert recog[recog.index("--neighbour-svo") + 1] == "recog:checkpoints/recog-bottleneck-s0-full/best.pt"
    assert recog[recog.index("--checkpoint") + 1] == argv["fig3 bottleneck-truesvo-s0"][recog.index("--checkpoint") + 1]
    assert recog[recog.index("--reuse-from") + 1] == str((results / "fig3" / folder).resolve())
    assert "--neighbour-svo" not in argv["fig3 bottleneck-truesvo-s0"] and not notes
    missing = dataclasses.replace(suite, fig3_sources={"truesvo": ["recog:nets/recog-{scenario}-s{seed}-full/best.pt"]})
    tasks, notes = figure_tasks(missing, Commands(main, train_config_of), tmp_path / "out", tmp_path / "runs",
                                (ROOT / "checkpoints").resolve())
    assert "fig3 bottleneck-truesvo-s0" in {t.name for t in tasks} and not any("recog" in t.name for t in tasks)
    assert len(notes) == 1 and "Recog's curve: its network nets/recog-bottleneck-s0-full/best.pt does not exist yet" in notes[0]
    # the figure: each folder that holds CSVs is a curve, Recog's labelled so (stand-in CSVs: the committed ones)
    out = tmp_path / "out"
    for name, kept in (("bottleneck-macad-s0", "bottleneck-macad-s0"), ("bottleneck-truesvo-s0", "bottleneck-truesvo-s0"),
                       (folder, "bottleneck-truesvo-s0")):
        shutil.copytree(ROOT / "docs" / "results" / "fig3" / kept, out / "fig3" / name)
    write_outputs(suite, out, tmp_path / "runs", [], resamples=50)
    header = next(line for line in (out / "fig3-bottleneck.md").read_text().splitlines() if line.startswith("| shared SVO phi"))
    assert "MACAD: success" in header and "TrueSVO: success" in header and "Recog - MACAD" in header, header


@pytest.mark.sumo
def test_a_tiny_suite_trains_then_writes_every_table_and_figure(tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)  # the suite's recognition paths are relative to the checkout
    grid = Grid(methods=["macad", "copo", "truesvo"], scenarios=["bottleneck"], seeds=[0], recipes={"tiny": TINY_SET},
                steps=60, episodes=2, agents=4, reference="macad",
                sources={"truesvo": ["recog:checkpoints/recog-{scenario}-sparse-full/best.pt"]})
    suite = Suite(grid, fig3_methods=["macad", "copo"], fig3_episodes=1, fig3_values=[0.0, 1.0],
                  figs45_variants={"full": "checkpoints/recog-{scenario}-sparse-full/best.pt"}, figs45_agents=[4],
                  figs45_episodes=1, stage2_samples=1000, stage2_updates=6, stage2_set=["eval_every=3", "batch_size=16"],
                  paper={"bottleneck": {"MACAD": [76.1, 24.1, 75.1]}}).validate()
    out = tmp_path / "out"
    with LocalPool(2) as pool:
        assert reproduce(suite, Commands(main, train_config_of), pool, out, train=True, resamples=100) == 0
    runs = out / "runs"
    for name in ("bottleneck-macad-tiny-s0/voi/eval-none.csv", "bottleneck-copo-tiny-s0/voi/eval-none.csv",
                 "bottleneck-truesvo-tiny-s0/voi/eval-true.csv", "bottleneck-truesvo-tiny-s0/voi/eval-noise.csv",
                 "bottleneck-truesvo-tiny-s0/voi/eval-recog-recog-bottleneck-s0-full.csv",
                 "recog-bottleneck-s0-data/manifest.json", "recog-bottleneck-s0-full/best.pt"):
        assert (runs / name).exists(), name
    for name in ("table1-bottleneck.md", "fig3-bottleneck.md", "fig3-bottleneck.png", "figs45-bottleneck.md",
                 "figs45-bottleneck.png", "README.md", "figs45/recog-curves-bottleneck.csv",
                 "figs45/recog-episode-bottleneck.csv", "figs45-bottleneck-episode.png"):
        assert (out / name).exists(), name
    table = (out / "table1-bottleneck.md").read_text()
    for row in ("**MACAD**", "**CoPO**", "**TrueSVO**", "**Recog**", "**TrueSVO, neighbours noise**", "| MACAD | 76.1 |"):
        assert row in table, row
    # With training, stage 2 is retrained too: the dataset comes from the TrueSVO run just trained, its
    # network serves Table I's Recog row and Figs. 4-5, so neither carries the other-policy note.
    from sumo_svo.checkpoint import read_manifest, sha256

    decision = runs / "bottleneck-truesvo-tiny-s0" / "best.pt"
    network = runs / "recog-bottleneck-s0-full" / "best.pt"
    assert read_manifest(network)["decision"]["sha256"] == sha256(decision)
    recog_csv = runs / "bottleneck-truesvo-tiny-s0" / "voi" / "eval-recog-recog-bottleneck-s0-full.csv"
    assert read_metadata(recog_csv)["neighbour_svo_sha256"] == sha256(network)
    assert read_metadata(out / "figs45" / "recog-curves-bottleneck.csv")["recog_same_decision_policy"] == {"full": True}
    assert "not of the policy it serves here" not in table
    assert "another decision policy" not in (out / "README.md").read_text()
    # CoPO is evaluated with the coordination factor it learned, and Fig. 3 gives every agent the shared value.
    learned = json.loads((runs / "bottleneck-copo-tiny-s0" / "best.json").read_text())["ego_input"]
    assert read_metadata(runs / "bottleneck-copo-tiny-s0" / "voi" / "eval-none.csv")["ego_input"] == learned
    assert read_metadata(out / "fig3" / "bottleneck-copo-tiny-s0" / "eval-svo1.csv")["ego_input"] == "lcf:1,0"
    assert "ego_input" not in read_metadata(out / "fig3" / "bottleneck-macad-tiny-s0" / "eval-svo1.csv")

    # The same suite pointed at those run folders (`--runs` of an earlier sweep): nothing is trained or
    # evaluated again, and Table I comes out the same from the same CSVs; but Recog's CSVs record the
    # network file's SHA-256, and an evaluation is reused only for that file: one made to name another
    # network at the same path is evaluated again, and only that one (the runs folder holds the networks
    # stage 2 trained, so a pass without training uses them, not the committed ones). One pass checks both.
    csvs = sorted([*runs.rglob("voi/eval-*.csv"), *runs.glob("*/eval-*.csv"), *runs.glob("*/*.pt")])
    assert any(p.name == "best.pt" for p in csvs) and any(p.name == "eval-2.csv" for p in csvs)
    lines = recog_csv.read_text().splitlines(keepends=True)
    meta = read_metadata(recog_csv)
    meta["neighbour_svo_sha256"] = "0" * 64
    recog_csv.write_text("# " + json.dumps(meta) + "\n" + "".join(lines[1:]))
    stamps = {p: p.stat().st_mtime_ns for p in csvs}
    again = tmp_path / "again"
    with LocalPool(2) as pool:
        assert reproduce(suite, Commands(main, train_config_of), pool, again, checkpoints=None, resamples=100,
                         runs=runs) == 0
    changed = [str(p.relative_to(runs)) for p in csvs if p.stat().st_mtime_ns != stamps[p]]
    assert changed == [str(recog_csv.relative_to(runs))] and not (again / "runs").exists(), changed
    assert read_metadata(recog_csv)["neighbour_svo_sha256"] == sha256(network)
    assert (again / "table1-bottleneck.md").read_text() == table  # the re-evaluation gives the same rows
    assert f"under {runs}/" in (again / "README.md").read_text()
    assert (runs / "seeds-bottleneck-tiny.md").exists()  # the over-seeds table of the suite's grid, in the runs folder


def test_the_recog_provenance_note_only_when_the_network_learned_another_policy(tmp_path):
    from sumo_svo.experiments.reproduce import recognition_provenance

    network = tmp_path / "net" / "best.pt"
    network.parent.mkdir()
    network.write_bytes(b"net")
    (tmp_path / "net" / "best.json").write_text(json.dumps({"kind": "recognition", "decision": {
        "path": "runs/a/best.pt", "sha256": "a" * 64}}))
    csv = tmp_path / "eval-recog-net.csv"
    for sha, noted in (("a" * 64, False), ("b" * 64, True)):
        csv.write_text("# " + json.dumps({"checkpoint": "runs/a/best.pt", "checkpoint_sha256": sha}) + "\nepisode\n0\n")
        note = recognition_provenance("Recog", network, csv, "merge")
        assert (note is not None) == noted, note
    assert "trained on data of runs/a/best.pt (SHA-256 aaaaaaaaaaaa)" in note and "make recog-merge SEED=0 DECISION=runs/a/best.pt" in note
    # the remedy trains that training seed's network of the row's variant (its manifest's), where keep finds it
    (tmp_path / "net" / "best.json").write_text(json.dumps({"kind": "recognition", "model": {"variant": "full"}, "decision": {
        "path": "runs/a/best.pt", "sha256": "a" * 64}}))
    note = recognition_provenance("Recog", network, csv, "merge", seed=2)
    assert "`make recog-merge SEED=2 VARIANTS=full DECISION=runs/a/best.pt`, then `sumo-svo keep runs/recog-merge-s2-full`" in note
    assert recognition_provenance("Recog", tmp_path / "gone.pt", csv, "merge") is None  # no manifest to tell by


def _recognition_run(folder: Path, decision_sha: str, done: int, budget: int = 10) -> None:
    """A recognition run folder as train-recog leaves it: best.pt/json naming the decision, at `done` updates."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "best.pt").write_bytes(b"net")
    (folder / "best.json").write_text(json.dumps({"kind": "recognition", "decision": {"sha256": decision_sha}}))
    (folder / "config.json").write_text(json.dumps({"updates": budget, "patience": 8}))
    (folder / "train.csv").write_text("updates,val_mae\n" + "".join(f"{u},{1 - u / 100}\n" for u in range(5, done + 1, 5)))


def test_the_suite_finds_its_recognition_networks_where_this_run_of_it_made_them(tmp_path, monkeypatch):
    from sumo_svo.checkpoint import sha256

    monkeypatch.chdir(tmp_path)
    grid = Grid(methods=["truesvo"], scenarios=["bottleneck", "merge"], seeds=[0, 1],
                sources={"truesvo": ["noise", "recog:nets/recog-{scenario}-s{seed}-full/best.pt",
                                     "recog-mean:nets/recog-{scenario}-s{seed}-full/best.pt", "recog:other/best.pt"]})
    suite = Suite(grid, fig3_methods=[], figs45_variants={"full": "nets/recog-{scenario}-s{seed}-full/best.pt",
                                                          "wo-map": "nets/recog-{scenario}-s{seed}-wo-map/best.pt"}).validate()
    # Table I names the full network per seed: one for each seed's policy; wo-map serves the figures' seed only.
    assert suite.stage2_seeds("full") == [0, 1] and suite.stage2_seeds("wo-map") == [0]
    runs = Path("runs")
    trained = suite.with_networks(runs, train=True)  # stage 2 will train them under runs/
    assert trained.figs45_variants == {"full": "runs/recog-{scenario}-s{seed}-full/best.pt",
                                       "wo-map": "runs/recog-{scenario}-s{seed}-wo-map/best.pt"}
    assert trained.table1.sources["truesvo"] == ["noise", "recog:runs/recog-{scenario}-s{seed}-full/best.pt",
                                                 "recog-mean:runs/recog-{scenario}-s{seed}-full/best.pt", "recog:other/best.pt"]
    assert trained.trained_sources(runs) == {"recog:runs/recog-{scenario}-s{seed}-full/best.pt",
                                             "recog-mean:runs/recog-{scenario}-s{seed}-full/best.pt"}
    assert suite.figs45_variants["full"] == "nets/recog-{scenario}-s{seed}-full/best.pt"  # the suite itself is unchanged
    from sumo_svo.experiments.grid import run_sources

    assert run_sources(grid.runs()[1])[2] == "recog:nets/recog-bottleneck-s1-full/best.pt"  # {seed}: the run's

    # Without training: a runs folder's network only where every scenario and seed that needs one has a
    # finished one trained on the data of the decision checkpoint this pass evaluates; else the suite's own.
    assert suite.with_networks(runs, train=False).figs45_variants == suite.figs45_variants
    decisions = {}
    for sc in ("bottleneck", "merge"):
        for seed in (0, 1):
            d = runs / f"{sc}-truesvo-s{seed}"
            d.mkdir(parents=True)
            (d / "best.pt").write_bytes(f"{sc}{seed}".encode())
            (d / "final.pt").write_bytes(b"")  # a finished training (one still under way draws nothing)
            decisions[sc, seed] = sha256(d / "best.pt")
    for sc in ("bottleneck", "merge"):
        _recognition_run(runs / f"recog-{sc}-s0-full", decisions[sc, 0], done=10)
    _recognition_run(runs / "recog-bottleneck-s1-full", decisions["bottleneck", 1], done=10)
    _recognition_run(runs / "recog-merge-s1-full", decisions["merge", 1], done=5)  # half-way (a stopped --train)
    _recognition_run(runs / "recog-bottleneck-s0-wo-map", decisions["bottleneck", 0], done=10)
    _recognition_run(runs / "recog-merge-s0-wo-map", "0" * 64, done=10)  # another policy's data (a --quick one)
    assert suite.with_networks(runs, train=False).figs45_variants == suite.figs45_variants
    _recognition_run(runs / "recog-merge-s1-full", decisions["merge", 0], done=10)  # seed 0's policy: not seed 1's
    assert suite.with_networks(runs, train=False).figs45_variants == suite.figs45_variants
    _recognition_run(runs / "recog-merge-s1-full", decisions["merge", 1], done=10)
    found = suite.with_networks(runs, train=False)
    assert found.figs45_variants == {"full": "runs/recog-{scenario}-s{seed}-full/best.pt",
                                     "wo-map": "nets/recog-{scenario}-s{seed}-wo-map/best.pt"}
    # A path without {seed}: one network for every seed, trained on the [figs45] seed's policy alone.
    one = Suite(dataclasses.replace(grid, sources={"truesvo": ["recog:nets/one-{scenario}.pt"]}), fig3_methods=[],
                figs45_variants={"full": "nets/one-{scenario}.pt"}).validate()
    assert one.stage2_seeds("full") == [0]
    assert one.with_networks(runs, train=True).figs45_variants == {"full": "runs/recog-{scenario}-s0-full/best.pt"}
    bad = Suite(grid, fig3_methods=[], figs45_variants={"mine": "nets/x.pt"}).validate()
    bad.with_networks(runs, train=False)  # any label serves committed networks
    with pytest.raises(ConfigError, match="each label is the variant to train"):
        bad.with_networks(runs, train=True)
    with pytest.raises(ConfigError, match=r"\[stage2\] set \['eval_evry=3'\]"):
        Suite(grid, fig3_methods=[], stage2_set=["eval_evry=3"]).validate()


def test_stage_two_waits_for_a_finished_decision_run_and_refuses_another_policys_data(tmp_path, monkeypatch):
    from sumo_svo.experiments.reproduce import Stage2, stage2_tasks

    monkeypatch.chdir(tmp_path)
    grid = Grid(methods=["truesvo"], scenarios=["bottleneck"], seeds=[0, 1], sources={"truesvo": ["recog:n/s{seed}-full.pt"]})
    suite = Suite(grid, fig3_methods=[], figs45_variants={"full": "n/s{seed}-full.pt", "wo-map": "n/wo-map.pt"},
                  stage2_samples=100, stage2_updates=9, stage2_other_seeds_updates=5).validate()
    runs = Path("runs")
    decisions = [runs / f"bottleneck-truesvo-s{seed}" for seed in (0, 1)]
    for d in decisions:
        d.mkdir(parents=True)
        (d / "config.json").write_text(json.dumps({"total_steps": 60}))
        (d / "best.pt").write_bytes(d.name.encode())
    decision = decisions[0]
    commands = Commands(main, train_config_of)
    tasks, _, blocked = stage2_tasks(suite, commands, tmp_path / "out", runs)
    assert not tasks and len(blocked) == 2 and "a decision run without final.pt" in blocked[0]  # mid-training: no policy yet
    for d in decisions:
        (d / "final.pt").write_bytes(b"policy")
        (d / "final.json").write_text(json.dumps({"step": 60}))
    tasks, follow_ups, blocked = stage2_tasks(suite, commands, tmp_path / "out", runs)
    # each seed's own dataset; the figures' seed trains every variant, seed 1 the one Table I names per seed
    assert not blocked and [t.name for t in tasks] == ["stage2 bottleneck s0 dataset", "stage2 bottleneck s1 dataset"]
    assert [t.name for t in follow_ups["stage2 bottleneck s0 dataset"]] == ["stage2 bottleneck s0 full",
                                                                           "stage2 bottleneck s0 wo-map"]
    assert [t.name for t in follow_ups["stage2 bottleneck s1 dataset"]] == ["stage2 bottleneck s1 full"]
    budget = {t.name: t.args[1][t.args[1].index("--updates") + 1] for ts in follow_ups.values() for t in ts}
    assert budget == {"stage2 bottleneck s0 full": "9", "stage2 bottleneck s0 wo-map": "9", "stage2 bottleneck s1 full": "5"}
    assert "runs/recog-bottleneck-s1-data" in tasks[1].args[1] and "checkpoints" not in " ".join(tasks[1].args[1])
    # A finished dataset is not collected again, and a finished network not trained again.
    from sumo_svo.checkpoint import sha256

    for d in decisions:
        data = runs / f"recog-bottleneck-{d.name[-2:]}-data"
        data.mkdir()
        sha = sha256(d / "best.pt")
        (data / "settings.json").write_text(json.dumps({"decision": {"sha256": sha}}))
        (data / "manifest.json").write_text(json.dumps({"complete": True, "samples": 100}))
        _recognition_run(runs / f"recog-bottleneck-{d.name[-2:]}-full", sha, done=10)
    tasks, follow_ups, blocked = stage2_tasks(suite, commands, tmp_path / "out", runs)
    assert [t.name for t in tasks] == ["stage2 bottleneck s0 wo-map"] and not follow_ups and not blocked
    assert Stage2.of(suite, "bottleneck", runs).progress == {"dataset": "complete", "full": "finished",
                                                             "wo-map": "not started"}
    # The decision run trained again since (another best.pt): its old dataset is refused, with what to delete.
    (decision / "best.pt").write_bytes(b"another policy")
    tasks, _, blocked = stage2_tasks(suite, commands, tmp_path / "out", runs)
    assert [t.name for t in tasks] == [] and len(blocked) == 1
    assert "was collected from another runs/bottleneck-truesvo-s0/best.pt" in blocked[0]
    assert "delete runs/recog-bottleneck-s0-* to collect from this one" in blocked[0]


def test_table_one_says_which_seeds_network_is_missing_and_how_to_make_it(tmp_path, monkeypatch):
    from sumo_svo.experiments.reproduce import table1_groups

    monkeypatch.chdir(tmp_path)
    grid = Grid(methods=["truesvo"], scenarios=["bottleneck"], seeds=[0, 1, 2],
                sources={"truesvo": ["recog:nets/recog-{scenario}-s{seed}-full/best.pt"]})
    suite = Suite(grid, fig3_methods=[], figs45_variants={"full": "nets/recog-{scenario}-s{seed}-full/best.pt"}).validate()
    runs = Path("runs")
    for seed in (0, 1, 2):
        voi = runs / grid.runs()[seed].name / "voi"
        voi.mkdir(parents=True)
        for source in ("true", "noise"):
            (voi / f"eval-{source}.csv").write_text("episode\n0\n")
    for seed in (0, 2):  # seed 0's network exists and was evaluated; seed 2's exists, its evaluation failed
        (Path("nets") / f"recog-bottleneck-s{seed}-full").mkdir(parents=True)
        (Path("nets") / f"recog-bottleneck-s{seed}-full" / "best.pt").write_bytes(b"net")
    (runs / grid.runs()[0].name / "voi" / "eval-recog-recog-bottleneck-s0-full.csv").write_text("episode\n0\n")
    groups, notes = table1_groups(suite, "bottleneck", runs)
    assert "Recog" not in groups and len(notes) == 2, notes  # no row from some seeds only
    assert notes[0] == ("Recog (training seed 1): its network nets/recog-bottleneck-s1-full/best.pt does not exist yet: "
                        "`make recog-bottleneck SEED=1 VARIANTS=full`, then `sumo-svo keep runs/recog-bottleneck-s1-full` "
                        "(into checkpoints/)")  # a command that runs: the Makefile's DECISION is TrueSVO seed 1's
    assert notes[1].startswith("Recog: no evaluation of training seed(s) [2]")


def test_table_one_notes_a_recog_row_whose_network_learned_another_policy(tmp_path):
    from sumo_svo.experiments.reproduce import table1_groups

    network = tmp_path / "recog-bottleneck-full" / "best.pt"
    network.parent.mkdir()
    network.write_bytes(b"net")
    (network.parent / "best.json").write_text(json.dumps({"kind": "recognition", "decision": {
        "path": "runs/old/best.pt", "sha256": "a" * 64}}))
    grid = Grid(methods=["truesvo"], scenarios=["bottleneck"], seeds=[0, 1], sources={"truesvo": [f"recog:{network}"]})
    suite = Suite(grid, fig3_methods=[]).validate()
    runs = tmp_path / "runs"
    for seed in (0, 1):
        voi = runs / grid.runs()[seed].name / "voi"
        voi.mkdir(parents=True)
        for source in ("true", "noise", "recog-recog-bottleneck-full"):
            (voi / f"eval-{source}.csv").write_text("# " + json.dumps({"checkpoint": f"runs/s{seed}/best.pt",
                                                                       "checkpoint_sha256": "b" * 64}) + "\nepisode\n0\n")
    groups, notes = table1_groups(suite, "bottleneck", runs)
    assert list(groups) == ["TrueSVO", "TrueSVO, neighbours noise", "Recog"] and len(groups["Recog"]) == 2
    assert len(notes) == 2 and notes[0].startswith(f"Recog (training seed 0): its network {network} was trained on "
                                                   "data of runs/old/best.pt")
    assert "not of the policy it serves here, runs/s0/best.pt" in notes[0]
    assert "`make recog-bottleneck SEED=0 DECISION=runs/s0/best.pt`" in notes[0]
    # trained on seed 0's policy: only seed 1's row is another policy's (every seed is checked, not the first alone)
    (network.parent / "best.json").write_text(json.dumps({"kind": "recognition", "decision": {
        "path": "runs/s0/best.pt", "sha256": "b" * 64}}))
    (runs / grid.runs()[1].name / "voi" / "eval-recog-recog-bottleneck-full.csv").write_text(
        "# " + json.dumps({"checkpoint": "runs/s1/best.pt", "checkpoint_sha256": "c" * 64}) + "\nepisode\n0\n")
    _, notes = table1_groups(suite, "bottleneck", runs)
    assert len(notes) == 1 and notes[0].startswith("Recog (training seed 1): ") and "serves here, runs/s1/best.pt" in notes[0]



def test_reuse_results_hands_each_evaluation_its_kept_folder_and_is_refused_with_train(tmp_path, capsys):
    # The kept evaluations are not copied anywhere by the suite: each evaluation command is told where they
    # are (--reuse-from) and takes a CSV only after its own --reuse check (tests/test_svo_sources.py).
    from sumo_svo.experiments.reproduce import figure_tasks

    suite = Suite.from_toml(ROOT / "grids" / "reproduce.toml").validate()
    results = tmp_path / "results"
    for rel in ("fig3/bottleneck-macad-s0", "figs45"):
        (results / rel).mkdir(parents=True)
    tasks, _ = figure_tasks(suite, Commands(main, train_config_of), tmp_path / "out", tmp_path / "runs",
                            (ROOT / "checkpoints").resolve(), results=results)
    argv = {t.name: t.args[1] for t in tasks}
    macad = argv["fig3 bottleneck-macad-s0"]
    assert macad[macad.index("--reuse-from") + 1] == str((results / "fig3" / "bottleneck-macad-s0").resolve())
    assert "--reuse-from" not in argv["fig3 bottleneck-truesvo-s0"]  # nothing kept for it: nothing to take
    curves = argv["figs45 bottleneck"]
    assert curves[curves.index("--reuse-from") + 1] == str((results / "figs45").resolve())
    plain, _ = figure_tasks(suite, Commands(main, train_config_of), tmp_path / "out", tmp_path / "runs",
                            (ROOT / "checkpoints").resolve())
    assert plain and not any("--reuse-from" in t.args[1] for t in plain)
    assert main(["reproduce", "--train", "--reuse-results", str(results), "--out", str(tmp_path / "o")]) == 2
    assert "--reuse-results with --train" in capsys.readouterr().err
    assert main(["reproduce", "--reuse-results", str(tmp_path / "nothing"), "--out", str(tmp_path / "o")]) == 2
    assert "no such folder" in capsys.readouterr().err
