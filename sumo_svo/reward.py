"""Rewards: the individual driving reward r_i and its SVO mixing with the neighbours' rewards.

    r_i = collision_w * collision_i + departure_w * (offroad_i or offroute_i or wrong_lane_i)
          + speed_w * clip((v_i - v_max/2) / (v_max/2), -1, 1) + alive_w
    R_i = cos(pi/2 phi_i) r_i + sin(pi/2 phi_i) r^s_i,
    r^s_i = mean(r_j : j != i an agent active this step, ||p_i - p_j|| <= d)

`include_self=True` takes the paper's set literally, D = {j : ||p_i - p_j|| <= d}, which holds i
itself: r^s_i then averages over the agent and its neighbours (a neighbourhood team reward), so even
an agent with phi = 1 still gains from its own speed (1/|D| of it).

With no neighbour within d, r^s_i = r_i ("self", the default: a lone agent is paid
(cos + sin)(pi/2 phi_i) times its own reward) or 0 ("zero").

Own penalty (`RewardConfig.own_penalty`): with "mixed" (the paper's formula as written) the agent's own
crash penalty c_i = its collision + departure terms (0, -5, or -10 for both in one step) is weighted
by cos(pi/2 phi_i) like the rest of r_i, so an altruist (phi near 1) barely pays for its own crash,
which also ends its episode. With "full" (the default) it is paid in full:

    R_i = cos(pi/2 phi_i) r_i + sin(pi/2 phi_i) r^s_i + (1 - cos(pi/2 phi_i)) c_i

(a lone agent under "self" takes r^s_i = r_i - c_i, so that it too pays c_i exactly once), i.e. the
SVO mixes the speed terms and the neighbours' rewards, never the agent's own crash. Why: trained with
"mixed", agents with phi > 0.8 learned to leave the road within their first three decisions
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
    from . import kernels  # numba loads on the first step, not at import

    return kernels.neighbours_within(np.ascontiguousarray(xy, dtype=np.float64), np.asarray(active, dtype=bool), float(distance))


def svo_mix(
    r: np.ndarray,
    svo: np.ndarray,
    neighbours: np.ndarray,
    no_neighbour: str = "self",
    own_penalty: np.ndarray | None = None,
    include_self: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """R (N,) and the neighbour mean r^s (N,) from individual rewards r (N,), SVOs (N,) and a (N, N)
    neighbour mask (j != i). `own_penalty` (N,), when given, is the part of r each agent pays in full
    ("full"); `include_self` puts the agent itself into the mean (then never empty)."""
    # The agent's own contribution to r^s: its reward, less the own penalty when that is paid apart.
    own = r if own_penalty is None else r - own_penalty
    count = neighbours.sum(axis=1) + int(include_self)
    total = neighbours.astype(float) @ r + (own if include_self else 0.0)
    fallback = own if no_neighbour == "self" else np.zeros_like(r)
    r_s = np.where(count > 0, total / np.maximum(count, 1), fallback)
    angle = 0.5 * np.pi * svo
    mixed = np.cos(angle) * r + np.sin(angle) * r_s
    if own_penalty is not None:
        mixed = mixed + (1.0 - np.cos(angle)) * own_penalty
    return mixed, r_s


def team_terms(r: np.ndarray, neighbours: np.ndarray, acting: np.ndarray,
               own_penalty: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The team rewards of a step, (N,) each and 0 for agents not acting, from the individual rewards r (N,),
    the (N, N) neighbour mask (j != i) and the acting mask:
    - "group_mean": the mean r over the agent and its neighbours within d (copo-fixed learns from it);
      with `own_penalty` c (N,) (`reward.own_penalty="full"`, the default) the agent pays its own c in full
      and only the rest of its r enters the mean, (sum_j r_j + r_i - c_i) / (n_i + 1) + c_i: the SVO
      methods' rule, svo_mix at phi = 1 with the agent in its set. Under "mixed" (the authors' form) its
      own crash is divided among its neighbours like everything else;
    - "global_mean": the mean r over every acting agent (CoPO's global reward r^G), never altered."""
    acting = np.asarray(acting, dtype=bool)
    c = np.zeros_like(r) if own_penalty is None else own_penalty
    group = (neighbours.astype(float) @ r + r - c) / (neighbours.sum(axis=1) + 1.0) + c
    glob = float(r[acting].mean()) if acting.any() else 0.0
    return {"group_mean": np.where(acting, group, 0.0), "global_mean": np.where(acting, glob, 0.0)}
