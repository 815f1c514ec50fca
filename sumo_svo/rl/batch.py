"""Numpy observations (or replay rows) -> the decision policy's torch inputs.

The SVO inputs come from the method registry (`sumo_svo.methods`): the ego slot by the method, the
neighbour slots by an SVO source (the method's training source unless one is given). No method is
named here.
"""
from __future__ import annotations

import numpy as np
import torch

from ..methods import Method, svo_inputs
from ..svo_sources import SVOSource

MODEL_KEYS = ("vehicles", "vehicles_mask", "vehicle_type", "static_id", "static_pose")


def to_torch(obs: dict[str, np.ndarray], method: Method | str, device: torch.device, rows: np.ndarray | None = None,
             source: SVOSource | None = None, env=None) -> dict[str, torch.Tensor]:
    """Model inputs from numpy observations or buffer rows (optionally only `rows`), float32/int64.
    A `source` sees the picked rows; one that needs more of the observation reads `env.obs[k][rows]`."""
    picked = {k: (obs[k][rows] if rows is not None else obs[k]) for k in MODEL_KEYS}
    out = {k: torch.as_tensor(v, device=device) for k, v in picked.items()}
    out["vehicles"] = out["vehicles"].float()
    out["static_pose"] = out["static_pose"].float()
    out["static_id"] = out["static_id"].long()
    out["svo_in"] = torch.as_tensor(svo_inputs(picked, method, source, rows, env), device=device)
    return out
