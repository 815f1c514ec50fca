"""Checkpoints: written atomically, verified on load, with clear errors.

A checkpoint `<name>.pt` (torch, tensors and plain Python values only, loaded with
weights_only=True) sits next to its manifest `<name>.json`: format version, package versions, the
SHA-256 of the .pt file, observation/action sizes, the step, and the full run config (as JSON, so no
pickled classes are ever needed). Both are written to temp files in the same directory and moved in
place with os.replace; the manifest goes last, so a checkpoint without a manifest is an interrupted
save and is ignored. `latest` (a text file holding a checkpoint name) moves only after the new
checkpoint verifies.
"""
from __future__ import annotations

import hashlib
import json
import os
import sys
import tempfile
from pathlib import Path

import torch

from .version import __version__
from .metrics import cpu_model
from .errors import CheckpointCorruptError, CheckpointError, IncompatibleCheckpointError, WriteFailedError  # noqa: F401 (re-exported)

FORMAT_VERSION = 1


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write to a temp file in the same folder, fsync, rename: readers see the old or the new file, never a
    part. A failure removes the temp file and raises WriteFailedError naming the file and the size."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise WriteFailedError(path, len(data), exc) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise WriteFailedError(path, len(data), exc) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def versions() -> dict[str, str]:
    """What can change a rollout's numbers, recorded in every checkpoint and dataset: the package versions and
    the CPU path (a committed evaluation once moved by 0.002 points of speed on another machine with the same
    versions: docs/RESULTS.md, "Same seed, another machine")."""
    from importlib import metadata

    import numpy

    try:
        numba = metadata.version("numba")  # not imported here: it loads on the first simulated step
    except metadata.PackageNotFoundError:
        numba = "unknown"

    try:
        import libsumo

        sumo = getattr(libsumo, "__version__", None) or libsumo.getVersion()[1]
    except Exception:  # noqa: BLE001 - the version is informative only
        sumo = "unknown"
    return {"sumo_svo": __version__, "torch": torch.__version__, "numpy": numpy.__version__, "sumo": str(sumo),
            "numba": numba, "python": sys.version.split()[0],
            # the instruction set torch's CPU kernels dispatch to (AVX512, AVX2, DEFAULT; ATEN_CPU_CAPABILITY
            # sets it) and the CPU: they change float rounding, so a closed loop, between machines of one
            # install (docs/RESULTS.md, "Same seed, another machine")
            "torch_cpu": torch.backends.cpu.get_cpu_capability(), "cpu": cpu_model()}


def save(path: Path, state: dict, meta: dict) -> Path:
    """Write `state` to path (.pt) and its manifest (.json), atomically. Returns the .pt path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise WriteFailedError(path, None, exc) from None
    os.close(fd)
    try:
        torch.save(state, tmp)
        digest = sha256(Path(tmp))
        os.replace(tmp, path)
    except (OSError, RuntimeError) as exc:  # torch.save reports a full disk as RuntimeError
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, RuntimeError) and "write" not in str(exc).lower() and "file" not in str(exc).lower():
            raise
        raise WriteFailedError(path, _state_bytes(state), exc) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    manifest = {"format_version": FORMAT_VERSION, "versions": versions(), "sha256": digest, "file": path.name, **meta}
    atomic_write_bytes(path.with_suffix(".json"), json.dumps(manifest, indent=2, sort_keys=True).encode())
    return path


def _state_bytes(state) -> int:
    """Roughly what torch.save writes for `state`: the bytes of its tensors."""
    if isinstance(state, torch.Tensor):
        return state.numel() * state.element_size()
    if isinstance(state, dict):
        return sum(_state_bytes(v) for v in state.values())
    if isinstance(state, (list, tuple)):
        return sum(_state_bytes(v) for v in state)
    return 64


def read_manifest(path: Path) -> dict:
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"checkpoint {path} not found")
    mpath = path.with_suffix(".json")
    if not mpath.exists():
        raise CheckpointCorruptError(path, f"its manifest {mpath.name} is missing (an interrupted save?)")
    try:
        return json.loads(mpath.read_text())
    except json.JSONDecodeError as exc:
        raise CheckpointCorruptError(path, f"unreadable manifest ({exc})") from None


def load(path: Path, expect: dict | None = None) -> tuple[dict, dict]:
    """Verify and load a checkpoint on the CPU. `expect` maps manifest keys to required values
    (e.g. observation sizes); a mismatch raises IncompatibleCheckpointError naming both values."""
    path = Path(path)
    manifest = read_manifest(path)
    if manifest.get("format_version") != FORMAT_VERSION:
        raise IncompatibleCheckpointError(
            f"checkpoint {path} has format_version {manifest.get('format_version')}, this sumo-svo reads {FORMAT_VERSION}"
        )
    saved_torch = str(manifest.get("versions", {}).get("torch", "0")).split(".")[0]
    if saved_torch != torch.__version__.split(".")[0]:
        raise IncompatibleCheckpointError(f"checkpoint {path} was saved by torch {manifest['versions']['torch']}, this is torch {torch.__version__}")
    for key, value in (expect or {}).items():
        if manifest.get(key) != value:
            raise IncompatibleCheckpointError(f"checkpoint {path}: {key} is {manifest.get(key)!r}, this run needs {value!r}")
    if path.stat().st_size == 0:
        raise CheckpointCorruptError(path, "the file is empty")
    if sha256(path) != manifest.get("sha256"):
        raise CheckpointCorruptError(path, "SHA-256 differs from its manifest (truncated or modified)")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # RuntimeError, EOFError, UnpicklingError, OSError ...
        raise CheckpointCorruptError(path, f"{type(exc).__name__}: {exc}") from None
    return state, manifest


def set_latest(folder: Path, name: str) -> None:
    atomic_write_bytes(Path(folder) / "latest", (name + "\n").encode())


def latest(folder: Path) -> Path | None:
    """The checkpoint `latest` names, or None when there is none yet."""
    pointer = Path(folder) / "latest"
    if not pointer.exists():
        return None
    return Path(folder) / pointer.read_text().strip()


def clean_temp_files(folder: Path) -> list[Path]:
    """Remove the temp files of interrupted saves; returns what was removed."""
    import shutil

    removed = [p for p in Path(folder).glob("*.tmp")]
    for p in removed:
        if p.is_dir():  # buffer.tmp/ of an interrupted replay-memory save
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
    return removed


def trained_scenario(path: Path) -> str | None:
    """The scenario a checkpoint was trained (or collected) on: its manifest's config, else the run's
    config.json beside it; None when neither says."""
    path = Path(path)
    for config in (read_manifest(path).get("config"), _beside(path.parent / "config.json")):
        if isinstance(config, dict):
            scenario = config.get("env", {}).get("scenario") if isinstance(config.get("env"), dict) else config.get("scenario")
            if scenario:
                return str(scenario)
    return None


def _beside(path: Path) -> dict | None:
    try:
        return json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError):
        return None
