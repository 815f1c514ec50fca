"""Torch at the edge of the numpy core: the device a run asked for, and numpy observations (or replay /
dataset rows) as the networks' torch inputs. Both evaluation (learned.py, the recognition source) and
training (rl/, recognition/train.py) use these; nothing here knows how a policy is trained.
"""
from __future__ import annotations

import numpy as np
import torch

from .errors import DeviceError
from .methods import Method, svo_inputs
from .svo_sources import SVOSource

MODEL_KEYS = ("vehicles", "vehicles_mask", "vehicle_type", "static_id", "static_pose")
"""The observation fields the decision and recognition networks read (besides the SVO inputs)."""

_FLOAT, _LONG = ("vehicles", "static_pose"), ("vehicle_type", "static_id")


def resolve_device(name: str) -> torch.device:
    """'cpu', 'cuda', 'cuda:N' or 'auto' -> a usable torch.device, or a DeviceError saying why not."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cpu":
        return torch.device("cpu")
    if name == "cuda" or name.startswith("cuda:"):
        if not torch.cuda.is_available():
            raise DeviceError(f"device={name!r}: CUDA requested but torch.cuda.is_available() is False; use --device cpu or auto")
        suffix = name.split(":", 1)[1] if ":" in name else "0"
        if not suffix.isdigit():
            raise DeviceError(f"device={name!r}: use cuda:N with N a device index")
        index = int(suffix)
        if index >= torch.cuda.device_count():
            raise DeviceError(f"device={name!r}: only {torch.cuda.device_count()} CUDA device(s) here")
        return torch.device(name)
    raise DeviceError(f"device={name!r}: use cpu, cuda, cuda:N or auto")


def observation_tensors(obs: dict[str, np.ndarray], device: torch.device, rows: np.ndarray | None = None,
                        vehicles: np.ndarray | None = None) -> dict[str, torch.Tensor]:
    """The MODEL_KEYS fields of `obs` (optionally only `rows`) as torch tensors: float32 features, int64
    ids, bool masks. `vehicles` replaces the (picked) vehicle features (the recognition view)."""
    out = {}
    for k in MODEL_KEYS:
        v = vehicles if (k == "vehicles" and vehicles is not None) else (obs[k][rows] if rows is not None else obs[k])
        t = torch.as_tensor(v, device=device)
        out[k] = t.float() if k in _FLOAT else t.long() if k in _LONG else t
    return out


def policy_inputs(obs: dict[str, np.ndarray], method: Method | str, device: torch.device, rows: np.ndarray | None = None,
                  source: SVOSource | None = None, env=None, ego: np.ndarray | None = None) -> dict[str, torch.Tensor]:
    """The decision policy's inputs from numpy observations or buffer rows: observation_tensors plus
    `svo_in` (the ego slot by the method, the neighbour slots by `source`, default the method's training
    source; `ego` (n,) per picked row: an ego input in place of the method's ego slot). A `source` sees the
    picked rows; one that needs more of the observation reads `env.obs[k][rows]`."""
    out = observation_tensors(obs, device, rows)
    picked = {k: (obs[k][rows] if rows is not None else obs[k]) for k in MODEL_KEYS}
    out["svo_in"] = torch.as_tensor(svo_inputs(picked, method, source, rows, env, ego), device=device)
    return out
