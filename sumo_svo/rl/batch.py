"""What each method feeds the decision policy, and numpy observations -> torch tensors.

The methods differ only here (one trainer for all):
- truesvo: rewards SVO-mixed; SVO inputs = true SVOs of the ego and of every learned agent in view;
- macad:   rewards selfish (the individual r_i, i.e. phi = 0); SVO inputs all zero with known = 0,
           so the 32-d SVO projection is a constant bias (equivalent to removing the input).
Each vehicle slot's SVO input is the pair [svo, known]; background vehicles are never known.
"""
from __future__ import annotations

import numpy as np
import torch

from ..features import AGENT, EGO, SVO_COLUMN

MODEL_KEYS = ("vehicles", "vehicles_mask", "vehicle_type", "static_id", "static_pose")


def svo_inputs(obs: dict[str, np.ndarray], method: str) -> np.ndarray:
    """(..., V, 2) float32 [svo, known] per vehicle slot."""
    vt = obs["vehicle_type"]
    out = np.zeros(vt.shape + (2,), dtype=np.float32)
    if method == "truesvo":
        known = ((vt == EGO) | (vt == AGENT)) & obs["vehicles_mask"].any(-1)
        out[..., 0] = np.where(known, obs["vehicles"][..., SVO_COLUMN].max(-1), 0.0)
        out[..., 1] = known
    elif method != "macad":
        raise ValueError(f"unknown method {method!r}")
    return out


def training_reward(result, method: str) -> np.ndarray:
    """(N,) reward each agent learns from: SVO-mixed R_i, or its own r_i for the selfish baseline."""
    return result.info["reward_terms"]["total"] if method == "macad" else result.reward


def to_torch(obs: dict[str, np.ndarray], method: str, device: torch.device, rows: np.ndarray | None = None) -> dict[str, torch.Tensor]:
    """Model inputs from numpy observations or buffer rows (optionally only `rows`), float32/int64."""
    picked = {k: (obs[k][rows] if rows is not None else obs[k]) for k in MODEL_KEYS}
    out = {k: torch.as_tensor(v, device=device) for k, v in picked.items()}
    out["vehicles"] = out["vehicles"].float()
    out["static_pose"] = out["static_pose"].float()
    out["static_id"] = out["static_id"].long()
    out["svo_in"] = torch.as_tensor(svo_inputs(picked, method), device=device)
    return out
