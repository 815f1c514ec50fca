"""The Makefile's stage-2 pipeline (`make recog`): what it would run, read with `make -n` (nothing executes)."""
import json
import shutil
import subprocess
from pathlib import Path

import pytest

from sumo_svo.checkpoint import sha256
from sumo_svo.experiments.reproduce import kept_networks

ROOT = Path(__file__).resolve().parents[1]


def kept_network(folder: Path, decision: Path, finished: bool = True) -> None:
    """A recognition run as `sumo-svo keep` leaves it: best.pt/json naming the decision it learned."""
    folder.mkdir(parents=True)
    (folder / "best.pt").write_bytes(b"net")
    (folder / "best.json").write_text(json.dumps({"kind": "recognition", "decision": {"sha256": sha256(decision)}}))
    (folder / "config.json").write_text(json.dumps({"updates": 10, "patience": 8}))
    (folder / "train.csv").write_text("updates,val_mae\n5,0.3\n" + ("10,0.2\n" if finished else ""))


def test_kept_networks_are_those_finished_on_the_decisions_data(tmp_path):
    mine, other = tmp_path / "mine.pt", tmp_path / "other.pt"
    mine.write_bytes(b"policy")
    other.write_bytes(b"another policy")
    prefix = tmp_path / "recog-merge-s3"
    kept_network(Path(f"{prefix}-full"), mine)
    kept_network(Path(f"{prefix}-wo-map"), other)  # another policy's
    kept_network(Path(f"{prefix}-wo-attention"), mine, finished=False)  # stopped part-way
    kept, notes = kept_networks(prefix, mine, ["full", "wo-map", "wo-attention", "absent"])
    assert kept == ["full"] and len(notes) == 2
    assert "recog-merge-s3-wo-map/best.pt is not a finished network trained on the data of" in notes[0]
    assert kept_networks(prefix, tmp_path / "missing.pt", ["full"])[0] == []  # no decision file: nothing serves it


@pytest.mark.skipif(shutil.which("make") is None or not (ROOT / ".venv" / "bin" / "sumo-svo").exists(),
                    reason="needs GNU make and the project's .venv (make install)")
def test_make_recog_trains_only_the_variants_not_kept_and_evaluates_the_kept_full_network(tmp_path):
    def dry_run(*assignments: str) -> str:
        return subprocess.run(["make", "-n", "--no-print-directory", "recog", "SCENARIO=merge", "SEED=3",
                               f"DECISION={decision}", *assignments],
                              cwd=ROOT, capture_output=True, text=True, check=True).stdout

    decision = tmp_path / "merge-truesvo-s3.pt"
    decision.write_bytes(b"policy")
    kept = tmp_path / "checkpoints" / "recog-merge-s3"
    kept_network(Path(f"{kept}-full"), decision)
    out = dry_run(f"RECOG_KEPT={kept}", "VARIANTS=full wo-map")
    assert "for v in full; do" in out and f"is kept in {kept}-$v" in out  # the note, for the kept variant only
    assert "sumo-svo collect" in out and "--out data/merge-s3" in out  # wo-map still needs the data
    assert "for v in wo-map; do" in out  # full is not trained again
    assert f"recog:{kept}-full/best.pt" in out  # Recog is evaluated on the kept network

    # Every variant kept: no collection, no training, straight to the evaluation.
    out = dry_run(f"RECOG_KEPT={kept}", "VARIANTS=full")
    assert "sumo-svo collect" not in out and "train-recog" not in out and f"recog:{kept}-full/best.pt" in out
    assert "--reuse-from" not in out  # no committed Table I evaluations of this seed (docs/results/stage1/merge-truesvo-s3)
    committed = tmp_path / "stage1-voi"
    committed.mkdir()
    out = dry_run(f"RECOG_KEPT={kept}", "VARIANTS=full", f"RECOG_REUSE={committed}")
    assert f"--reuse --out runs/recog-merge-s3-voi --reuse-from {committed}" in out  # the controls are reused, checked

    # Kept, but trained on another policy's data: trained again, and Recog uses the new one.
    other = tmp_path / "other.pt"
    other.write_bytes(b"another policy")
    out = dry_run(f"RECOG_KEPT={kept}", "VARIANTS=full", f"DECISION={other}")
    assert "sumo-svo collect" in out and "for v in full; do .venv" in out and "recog:runs/recog-merge-s3-full/best.pt" in out

    # RECOG_KEPT= ignores kept networks: collect, train every variant, evaluate the network trained under runs/.
    out = dry_run("RECOG_KEPT=")
    assert "sumo-svo collect" in out and "for v in full wo-map wo-attention; do" in out
    assert "recog:runs/recog-merge-s3-full/best.pt" in out
    # The budget: 50,000 updates on a seed other than the figures' seed 0, the authors' 150,000 on it.
    assert "--updates 50000 " in out and "--updates 50000 " in dry_run("RECOG_KEPT=", "SEED=2")
    assert "--updates 150000 " in dry_run("RECOG_KEPT=", "SEED=0")
