"""The recognition dataset on disk: npz shards plus a JSON manifest, written atomically.

One sample = one agent at one decision: its recognition observation (the decision observation without
the svo column; static polylines as ids + ego-relative poses, as the replay memory stores them), its own
true SVO, the true SVOs of the vehicle slots and the mask of the slots that are targets (learned agents
in view), the episode, its seed and the step. `FIELDS` lists the arrays and their dtypes.

Layout of a dataset folder:
    manifest.json          format version, scenario, decision checkpoint (path, SHA-256), collection settings,
                           seeds, counts, one entry per shard (file, samples, episodes, SHA-256), the
                           versions that collected it (`checkpoint.versions`)
    shard-00000.npz ...    one shard per chunk of episodes (uncompressed npz)
"""
from __future__ import annotations

import json
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from ..config import ConfigError

FORMAT_VERSION = 1
FIELDS = {
    "vehicles": np.float16,  # (V, H, 6) recognition view
    "vehicles_mask": np.bool_,  # (V, H)
    "vehicle_type": np.int8,  # (V,)
    "static_id": np.int16,  # (S,)
    "static_pose": np.float16,  # (S, 4)
    "own_svo": np.float32,  # ()
    "target_svo": np.float16,  # (V,) true SVO of each slot (0 where not a target)
    "target_mask": np.bool_,  # (V,)
    "episode": np.int32,  # ()
    "seed": np.int64,  # ()
    "step": np.int16,  # ()
}


class DatasetError(ConfigError):
    """A dataset folder that cannot be used as asked (missing, truncated, another scenario or policy)."""


def file_sha256(path: Path) -> str:
    from ..checkpoint import sha256

    return sha256(Path(path))


def bytes_per_sample(arrays: dict[str, np.ndarray]) -> int:
    n = len(arrays["own_svo"])
    return int(sum(a.nbytes for a in arrays.values()) // max(n, 1))


def write_shard(path: Path, arrays: dict[str, np.ndarray]) -> str:
    """Write one shard atomically (temp file, fsync, rename); returns its SHA-256."""
    missing = set(FIELDS) - set(arrays)
    if missing:
        raise ValueError(f"shard lacks fields {sorted(missing)}")
    from ..errors import WriteFailedError

    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **{k: np.asarray(arrays[k], dtype=dt) for k, dt in FIELDS.items()})
            fh.flush()
            os.fsync(fh.fileno())
        digest = file_sha256(Path(tmp))
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise WriteFailedError(path, int(sum(np.asarray(a).nbytes for a in arrays.values())), exc) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return digest


def read_shard(path: Path, sha256: str | None = None) -> dict[str, np.ndarray]:
    """Load a shard; a truncated or modified file raises DatasetError naming it and what to do."""
    if not path.exists():
        raise DatasetError(f"dataset shard {path} is missing: rerun `sumo-svo collect` with the same arguments to rebuild it")
    if sha256 is not None and file_sha256(path) != sha256:
        raise DatasetError(f"dataset shard {path} differs from its manifest (truncated or modified): delete it and rerun "
                           "`sumo-svo collect` with the same arguments")
    try:
        with np.load(path) as z:
            return {k: z[k] for k in FIELDS}
    except (zipfile.BadZipFile, ValueError, KeyError, OSError, EOFError) as exc:
        raise DatasetError(f"dataset shard {path} is unreadable ({type(exc).__name__}: {exc}): delete it and rerun "
                           "`sumo-svo collect`") from None


def fingerprint(manifest: dict) -> str:
    """One SHA-256 over a dataset's shards (their own SHA-256s in order): two datasets hold the same samples
    exactly when their fingerprints agree, whatever folder they sit in. A recognition network records the
    fingerprint of the data it learned (`dataset.fingerprint` in its manifest)."""
    import hashlib

    return hashlib.sha256("".join(s["sha256"] for s in manifest["shards"]).encode()).hexdigest()


def write_manifest(folder: Path, manifest: dict) -> None:
    from ..checkpoint import atomic_write_bytes

    atomic_write_bytes(folder / "manifest.json", json.dumps(manifest, indent=1, sort_keys=True).encode())


def read_manifest(folder: Path) -> dict:
    path = Path(folder) / "manifest.json"
    if not path.exists():
        raise DatasetError(f"{folder} holds no dataset (no manifest.json): build one with `sumo-svo collect --out {folder}`")
    try:
        manifest = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{path} is unreadable ({exc}): rerun `sumo-svo collect`") from None
    if manifest.get("format_version") != FORMAT_VERSION:
        raise DatasetError(f"{path}: dataset format {manifest.get('format_version')}, this sumo-svo reads {FORMAT_VERSION}; "
                           "rerun `sumo-svo collect`")
    if not manifest.get("complete"):
        raise DatasetError(f"{folder}: the collection did not finish; rerun the same `sumo-svo collect` command to complete it")
    return manifest


def load_dataset(folder: str | Path, scenario: str | None = None, decision_sha256: str | None = None,
                 verify: bool = True) -> tuple[dict[str, np.ndarray], dict]:
    """All shards of a dataset concatenated, and its manifest. `scenario` / `decision_sha256`, when given,
    must match the manifest (a dataset of another scenario or decision policy is refused)."""
    folder = Path(folder)
    manifest = read_manifest(folder)
    if scenario is not None and manifest["scenario"] != scenario:
        raise DatasetError(f"{folder} was collected on scenario {manifest['scenario']!r}, not {scenario!r}")
    if decision_sha256 is not None and manifest["decision"]["sha256"] != decision_sha256:
        raise DatasetError(f"{folder} was collected with decision checkpoint {manifest['decision']['path']} "
                           f"(SHA-256 {manifest['decision']['sha256'][:12]}...), not the one given "
                           f"({decision_sha256[:12]}...)")
    parts = [read_shard(folder / s["file"], s["sha256"] if verify else None) for s in manifest["shards"]]
    data = {k: np.concatenate([p[k] for p in parts]) for k in FIELDS}
    if len(data["own_svo"]) != manifest["samples"]:
        raise DatasetError(f"{folder}: {len(data['own_svo'])} samples in the shards, the manifest says {manifest['samples']}")
    return data, manifest
