import json
import re
from pathlib import Path

import pytest
import torch

from sumo_svo import checkpoint as ckpt


def make(tmp_path: Path, name="c.pt") -> Path:
    state = {"w": torch.arange(1000, dtype=torch.float32), "step": 7, "nested": {"a": [1, 2.5, "x"]}}
    return ckpt.save(tmp_path / name, state, {"step": 7, "observation": {"history": 10}})


def test_round_trip_and_manifest(tmp_path):
    path = make(tmp_path)
    state, manifest = ckpt.load(path, expect={"observation": {"history": 10}})
    assert torch.equal(state["w"], torch.arange(1000, dtype=torch.float32)) and state["nested"]["a"] == [1, 2.5, "x"]
    assert manifest["step"] == 7 and manifest["format_version"] == ckpt.FORMAT_VERSION
    assert set(manifest["versions"]) >= {"torch", "numpy", "numba", "sumo_svo", "torch_cpu", "cpu"}
    assert not list(tmp_path.glob("*.tmp"))


@pytest.mark.parametrize("damage", ["truncate", "empty", "garbage", "bitflip"])
def test_damaged_files_are_reported_as_corrupt(tmp_path, damage):  # K3, K4
    path = make(tmp_path)
    data = path.read_bytes()
    if damage == "truncate":
        path.write_bytes(data[: len(data) // 2])
    elif damage == "empty":
        path.write_bytes(b"")
    elif damage == "garbage":
        path.write_bytes(b"not a checkpoint at all" * 10)
    else:
        flipped = bytearray(data)
        flipped[len(flipped) // 2] ^= 0x01  # inside the tensor data: torch.load would accept it silently
        path.write_bytes(bytes(flipped))
    with pytest.raises(ckpt.CheckpointCorruptError):
        ckpt.load(path)


def test_missing_file_and_missing_manifest(tmp_path):
    with pytest.raises(ckpt.CheckpointError, match="not found"):
        ckpt.load(tmp_path / "none.pt")
    path = make(tmp_path)
    path.with_suffix(".json").unlink()
    with pytest.raises(ckpt.CheckpointCorruptError, match="manifest"):
        ckpt.load(path)


@pytest.mark.parametrize("field, value", [("format_version", 99), ("torch", "1.0.0")])
def test_incompatible_versions(tmp_path, field, value):  # K5
    path = make(tmp_path)
    m = json.loads(path.with_suffix(".json").read_text())
    if field == "torch":
        m["versions"]["torch"] = value
    else:
        m[field] = value
    path.with_suffix(".json").write_text(json.dumps(m))
    with pytest.raises(ckpt.IncompatibleCheckpointError, match=str(value)):
        ckpt.load(path)


def test_expected_sizes_are_checked(tmp_path):
    path = make(tmp_path)
    with pytest.raises(ckpt.IncompatibleCheckpointError, match="observation"):
        ckpt.load(path, expect={"observation": {"history": 20}})


def test_crash_during_save_keeps_the_old_checkpoint(tmp_path, monkeypatch):  # K6
    path = make(tmp_path)
    before = path.read_bytes()

    def boom(*a, **k):
        raise OSError("disk went away")

    monkeypatch.setattr(torch, "save", boom)
    with pytest.raises(OSError):
        ckpt.save(path, {"w": torch.zeros(3)}, {"step": 8})
    assert path.read_bytes() == before
    ckpt.load(path)
    assert not list(tmp_path.glob("*.tmp"))


def test_latest_pointer_and_temp_cleanup(tmp_path):
    assert ckpt.latest(tmp_path) is None
    make(tmp_path, "ckpt-1.pt")
    ckpt.set_latest(tmp_path, "ckpt-1.pt")
    assert ckpt.latest(tmp_path) == tmp_path / "ckpt-1.pt"
    (tmp_path / "ckpt-2.pt.abc.tmp").write_bytes(b"partial")
    assert [p.name for p in ckpt.clean_temp_files(tmp_path)] == ["ckpt-2.pt.abc.tmp"]


def test_checkpoints_are_only_ever_loaded_with_weights_only():  # K7
    root = Path(__file__).resolve().parent.parent / "sumo_svo"
    calls = [m for p in root.rglob("*.py") for m in re.findall(r"torch\.load\([^)]*\)", p.read_text())]
    assert calls and all("weights_only=True" in c for c in calls)
