"""The Makefile's stage-2 pipeline (`make recog`): what it would run, read with `make -n` (nothing executes)."""
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="needs GNU make")


def dry_run(*assignments: str) -> str:
    done = subprocess.run(["make", "-n", "--no-print-directory", "recog", *assignments], cwd=ROOT,
                          capture_output=True, text=True, check=True)
    return done.stdout


def test_make_recog_trains_only_the_variants_not_kept_and_evaluates_the_kept_full_network(tmp_path):
    kept = tmp_path / "checkpoints" / "recog-merge-s3"
    (tmp_path / "checkpoints" / "recog-merge-s3-full").mkdir(parents=True)
    (tmp_path / "checkpoints" / "recog-merge-s3-full" / "best.pt").write_bytes(b"")
    out = dry_run("SCENARIO=merge", "SEED=3", f"RECOG_KEPT={kept}", "VARIANTS=full wo-map")
    assert "for v in full; do" in out and f"is kept in {kept}-$v" in out  # the note, for the kept variant only
    assert "sumo-svo collect" in out and "--out data/merge-s3" in out  # wo-map still needs the data
    assert "for v in wo-map; do" in out  # full is not trained again
    assert f"recog:{kept}-full/best.pt" in out  # Recog is evaluated on the kept network

    # Every variant kept: no collection, no training, straight to the evaluation.
    out = dry_run("SCENARIO=merge", "SEED=3", f"RECOG_KEPT={kept}", "VARIANTS=full")
    assert "sumo-svo collect" not in out and "train-recog" not in out
    assert f"recog:{kept}-full/best.pt" in out

    # Nothing kept: collect, train every variant, evaluate the network trained under runs/.
    out = dry_run("SCENARIO=merge", "SEED=3", f"RECOG_KEPT={tmp_path / 'none'}")
    assert "sumo-svo collect" in out and "for v in full wo-map wo-attention; do" in out
    assert "recog:runs/recog-merge-s3-full/best.pt" in out
