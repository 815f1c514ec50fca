"""Success against a shared SVO (Fig. 3): the evaluation gives every agent the value, on the same seeds for
every value, and the table pairs folders by value and episode."""
from pathlib import Path

import pytest

from sumo_svo.analysis.shared_svo import read_folder, shared_svo_table
from sumo_svo.errors import ConfigError
from sumo_svo.metrics import read_metadata, read_rows

ROOT = Path(__file__).resolve().parents[1]
MACAD = ROOT / "checkpoints" / "bottleneck-macad-sparse-s0" / "best.pt"


@pytest.mark.sumo
def test_shared_svo_evaluates_every_value_on_the_same_episodes(tmp_path):
    from sumo_svo.cli import main

    out = tmp_path / "macad"
    args = ["shared-svo", "--checkpoint", str(MACAD), "--values", "0", "1", "--episodes", "2", "--agents", "3",
            "--set", "horizon=4", "--out", str(out), "--quiet"]
    assert main(args) == 0
    rows = {phi: read_rows(out / f"eval-svo{phi}.csv") for phi in ("0", "1")}
    assert [r["seed"] for r in rows["0"]] == [r["seed"] for r in rows["1"]] == ["0", "1"]
    assert read_metadata(out / "eval-svo1.csv")["config"]["svo"] == "1.0"
    assert read_metadata(out / "eval-svo1.csv")["shared_svo"] == 1.0
    assert {r["svo_setting"] for r in rows["1"]} == {"1.0"}
    before = (out / "eval-svo0.csv").stat().st_mtime_ns
    assert main(args + ["--reuse"]) == 0
    assert (out / "eval-svo0.csv").stat().st_mtime_ns == before  # reused, not run again
    # --reuse-from: another folder takes the kept CSVs of the same evaluation, after the same check
    import sumo_svo.evaluate as evaluate

    other = tmp_path / "other"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(evaluate, "evaluate_checkpoint", lambda *a, **k: pytest.fail("a kept evaluation was run again"))
        assert main([*args[:args.index("--out")], "--out", str(other), "--quiet", "--reuse-from", str(out)]) == 0
    assert all((other / n).read_bytes() == (out / n).read_bytes() for n in ("eval-svo0.csv", "agents-svo1.csv"))
    changed = [*args[:args.index("--episodes")], "--episodes", "1", *args[args.index("--agents"):args.index("--out")]]
    assert main([*changed, "--out", str(tmp_path / "third"), "--quiet", "--reuse-from", str(out)]) == 0
    assert len(read_rows(tmp_path / "third" / "eval-svo0.csv")) == 1  # another count: evaluated, not taken
    assert main([*changed, "--out", str(tmp_path / "fourth"), "--reuse-from", str(tmp_path / "typo")]) == 2
    assert not (tmp_path / "fourth").exists()  # a --reuse-from that names no folder is refused before anything runs
    text = shared_svo_table([f"a={out}", f"b={out}"], reference="a", resamples=200)
    assert "| 0 |" in text and "| 1 |" in text and "+0.0 [+0.0, +0.0]" in text  # a folder against itself


@pytest.mark.sumo
def test_a_neighbour_source_fills_the_neighbours_slots_at_every_value_and_is_part_of_the_reuse_check(tmp_path):
    # Recog's Fig. 3 curve: TrueSVO's checkpoint with a recognition network's estimates in the neighbours'
    # slots. The CSVs name the source and the network's SHA-256; a plain pass with --reuse into the same
    # folder does not take them for the method's own evaluation, nor a recog pass the plain ones.
    from sumo_svo.checkpoint import sha256
    from sumo_svo.cli import main

    truesvo = ROOT / "checkpoints" / "bottleneck-truesvo-sparse-s0" / "best.pt"
    network = ROOT / "checkpoints" / "recog-bottleneck-sparse-full" / "best.pt"
    out = tmp_path / "fig3"
    base = ["shared-svo", "--checkpoint", str(truesvo), "--values", "0", "1", "--episodes", "1", "--agents", "3",
            "--set", "horizon=4", "--seed", "100000", "--out", str(out), "--quiet", "--reuse"]
    recog = [*base, "--neighbour-svo", f"recog:{network}"]
    assert main(recog) == 0
    meta = read_metadata(out / "eval-svo1.csv")
    assert meta["neighbour_svo"] == f"recog:{network}" and meta["neighbour_svo_sha256"] == sha256(network)
    assert meta["shared_svo"] == 1.0
    before = (out / "eval-svo0.csv").stat().st_mtime_ns
    assert main(recog) == 0
    assert (out / "eval-svo0.csv").stat().st_mtime_ns == before  # the same source: reused
    assert main(base) == 0  # the method's own source: evaluated again, not taken from the network's CSVs
    assert read_metadata(out / "eval-svo0.csv")["neighbour_svo"] == "true"
    assert not read_metadata(out / "eval-svo0.csv").get("neighbour_svo_sha256")
    assert main(recog) == 0  # and the other way round
    assert read_metadata(out / "eval-svo0.csv")["neighbour_svo_sha256"] == sha256(network)
    # a network never scores the episodes its dataset was collected on, and a bad spec fails before SUMO starts
    assert main([*recog[:recog.index("--seed")], "--seed", "0", *recog[recog.index("--out"):]]) == 2
    assert main([*base[:-1], "--out", str(tmp_path / "typo"), "--neighbour-svo", "recgo:x"]) == 2
    assert not (tmp_path / "typo").exists()


def test_the_table_refuses_unpaired_folders_and_missing_files(tmp_path):
    for name, seeds in (("a", [0, 1]), ("b", [5, 6])):
        (tmp_path / name).mkdir()
        (tmp_path / name / "eval-svo0.5.csv").write_text(
            "# {}\nepisode,seed,success,speed\n" + "".join(f"{k},{s},100,50\n" for k, s in enumerate(seeds)))
    assert list(read_folder(tmp_path / "a")) == [0.5]
    with pytest.raises(ConfigError, match="other episode seeds"):
        shared_svo_table([f"a={tmp_path / 'a'}", f"b={tmp_path / 'b'}"], reference="a", resamples=200)
    with pytest.raises(ConfigError, match="no eval-svo"):
        read_folder(tmp_path)


def test_a_fixed_svo_leaves_the_rest_of_an_episode_the_same_at_every_value():
    """The episode's generator after the SVO draw (spawn jitter, speeds, SUMO's seed) is the same for every
    fixed value, so Fig. 3's points are paired; a normal uses the draws of `random` (copo-fixed stays paired
    with Table I), while a fixed value draws nothing, so its spawns are not those of a random-SVO episode."""
    import numpy as np

    from sumo_svo.config import EnvConfig

    def after(svo: str) -> float:
        rng = np.random.default_rng(7)
        EnvConfig(svo=svo).draw_svo(rng, 20)
        return float(rng.uniform())

    assert after("0.0") == after("0.5") == after("1.0")
    assert after("normal:0.8,0.05") == after("random") != after("0.5")
