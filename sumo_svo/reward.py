"""Rewards: the individual driving reward r_i and its SVO mixing with the neighbours' rewards.

    r_i = collision_w * collision_i + departure_w * (offroad_i or offroute_i or wrong_lane_i)
          + speed_w * clip((v_i - v_max/2) / (v_max/2), -1, 1) + alive_w
    R_i = cos(pi/2 phi_i) r_i + sin(pi/2 phi_i) r^s_i,
    r^s_i = mean(r_j : j != i an agent active this step, ||p_i - p_j|| <= d)

With no neighbour within d, r^s_i = r_i ("self", the default: an isolated agent is paid its own
reward whatever its SVO) or 0 ("zero").

Own penalty (`RewardConfig.own_penalty`): with "mixed" (the paper's formula as written) the agent's own
crash penalty p_i = collision + departure terms is weighted by cos(pi/2 phi_i) like the rest of r_i,
so an altruist (phi near 1) barely pays for its own crash, which also ends its episode. With "full"
(the default) it is paid in full:

    R_i = cos(pi/2 phi_i) r_i + sin(pi/2 phi_i) r^s_i + (1 - cos(pi/2 phi_i)) p_i,

i.e. the SVO mixes the speed terms and the neighbours' penalties, never the agent's own crash. Why:
trained with "mixed", agents with phi > 0.8 learned to leave the road at the second decision
(docs/RESULTS.md, "Why TrueSVO failed with the paper's formula").
"""
from __future__ import annotations

import numpy as np

from .config import RewardConfig, VehicleConfig
from .events import Outcome


def individual_reward(outcome: Outcome, speed: np.ndarray, cfg: RewardConfig, vehicle: VehicleConfig) -> dict[str, np.ndarray]:
    """Named components of r_i, (N,) each, plus their sum under "total"."""
    half = vehicle.max_speed / 2
    parts = {
        "collision": cfg.collision * outcome.collision.astype(float),
        "departure": cfg.departure * outcome.departure.astype(float),
        "speed": cfg.speed * np.clip((speed - half) / half, -1.0, 1.0),
        "alive": np.full(speed.shape, cfg.alive),
    }
    parts["total"] = parts["collision"] + parts["departure"] + parts["speed"] + parts["alive"]
    return parts


def neighbour_mask(xy: np.ndarray, active: np.ndarray, distance: float) -> np.ndarray:
    """(N, N) bool: j is a neighbour of i (j != i, both active, within `distance`)."""
    d = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=-1)
    mask = (d <= distance) & active[:, None] & active[None, :]
    np.fill_diagonal(mask, False)
    return mask


def svo_mix(
    r: np.ndarray,
    svo: np.ndarray,
    neighbours: np.ndarray,
    no_neighbour: str = "self",
    own_penalty: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """R (N,) and the neighbour mean r^s (N,) from individual rewards r (N,), SVOs (N,) and a (N, N)
    neighbour mask. `own_penalty` (N,), when given, is the part of r each agent pays in full ("full")."""
    count = neighbours.sum(axis=1)
    total = neighbours.astype(float) @ r
    fallback = r if no_neighbour == "self" else np.zeros_like(r)
    r_s = np.where(count > 0, total / np.maximum(count, 1), fallback)
    angle = 0.5 * np.pi * svo
    mixed = np.cos(angle) * r + np.sin(angle) * r_s
    if own_penalty is not None:
        mixed = mixed + (1.0 - np.cos(angle)) * own_penalty
    return mixed, r_s
