"""Slow checks, run by `make test-all` only (marked `expensive`)."""
import subprocess
import sys

import pytest
import torch

from sumo_svo import checkpoint as ckpt

pytestmark = [pytest.mark.sumo, pytest.mark.expensive]


def test_training_is_reproducible_from_its_seed(tmp_path):
    """Two runs of the same config in separate processes end with bit-identical networks (well past the
    start of the updates), and another seed does not."""
    from tests.test_train import TINY_SET

    sets = [x for s in TINY_SET for x in ("--set", s)] + ["--set", "threads=1"]

    def train(out, seed):
        proc = subprocess.run([sys.executable, "-m", "sumo_svo.cli", "train", "--agents", "4", "--steps", "300",
                               "--seed", str(seed), "--out", str(out), "--quiet", *sets], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        return ckpt.load(out / "final.pt")[0]["learner"]["policy"]

    a, b, c = train(tmp_path / "a", 1), train(tmp_path / "b", 1), train(tmp_path / "c", 2)
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not all(torch.equal(a[k], c[k]) for k in a)
