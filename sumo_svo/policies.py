"""Non-learned policies over the batched core: uniform random actions and a scripted lane follower.

`IDMPolicy` follows its global path by pure pursuit and keeps a gap to the vehicle ahead on that
path with the Intelligent Driver Model (Treiber et al. 2000). A vehicle counts as "ahead" when it is
within `corridor` metres of the ego's path and farther along it; two vehicles level with each other
yield by agent index (the lower index goes first), which breaks the symmetric stand-off at merges.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import geometry
from .dynamics import targets_to_action
from .env import SVOEnv


class RandomPolicy:
    """Uniform actions in [-1, 1]^2 from its own seeded generator."""

    name = "random"

    def __init__(self, seed: int | None = None):
        self.rng = np.random.default_rng(seed)

    def reset(self, seed: int | None) -> None:
        """Re-seed per episode, so an episode's actions depend only on its own seed."""
        self.rng = np.random.default_rng(seed)

    def __call__(self, env: SVOEnv) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, (env.n, 2))


@dataclass
class IDMPolicy:
    """Pure-pursuit path following plus IDM car following along the path (all agents at once)."""

    name: str = "idm"
    desired_speed: float = 6.0  # v0 [m/s]
    time_headway: float = 1.0  # T [s]
    min_gap: float = 2.0  # s0 [m], bumper to bumper
    accel: float = 2.0  # a [m/s^2]
    decel: float = 3.0  # b, comfortable deceleration [m/s^2]
    lookahead_time: float = 1.0  # pure-pursuit look-ahead = max(min_lookahead, v * lookahead_time) [m]
    min_lookahead: float = 5.0
    corridor: float = 2.6  # a vehicle closer than this to the ego's path [m] is on it

    def __call__(self, env: SVOEnv) -> np.ndarray:
        cfg = env.cfg.vehicle
        poses = env.dynamics.poses
        pts, cum, valid, _ = env.scenario.route_arrays
        r = env.route_index
        P, C, V = pts[r], cum[r], valid[r]
        _, s, _ = geometry.project_on_polylines(poses[:, :2], P, C, V)

        # Steering: pure pursuit towards a point ahead on the path.
        look = np.maximum(self.min_lookahead, poses[:, 3] * self.lookahead_time)
        target = geometry.interpolate_polylines(P, C, s + look)
        local = geometry.to_frame(target[:, None, :], poses[:, :2], poses[:, 2])[:, 0]
        alpha = np.arctan2(local[:, 1], local[:, 0])
        steer = np.arctan2(2.0 * cfg.wheelbase * np.sin(alpha), np.linalg.norm(local, axis=1))

        # Leaders: all active agents and background vehicles, projected on each ego's path.
        others = np.concatenate([poses[:, :4], env.background_poses[:, :4]], axis=0)
        present = np.concatenate([env.active, np.ones(len(env.background_poses), dtype=bool)])
        lat, s_other, _ = geometry.project_on_polylines(np.broadcast_to(others[None, :, :2], (env.n, len(others), 2)), P, C, V)
        ds = s_other - s[:, None]
        idx = np.arange(len(others))
        level_and_first = (np.abs(ds) <= cfg.length) & (idx[None, :] < np.arange(env.n)[:, None])
        ahead = present[None, :] & (lat < self.corridor) & ((ds > 0) | level_and_first)
        ahead[np.arange(env.n), np.arange(env.n)] = False
        gap = np.where(ahead, ds - cfg.length, np.inf)
        j = np.argmin(gap, axis=1)
        g = gap[np.arange(env.n), j]
        v = poses[:, 3]
        dv = v - np.where(np.isfinite(g), others[j, 3], v)
        s_star = self.min_gap + np.maximum(0.0, v * self.time_headway + v * dv / (2.0 * np.sqrt(self.accel * self.decel)))
        interaction = np.where(np.isfinite(g), (s_star / np.maximum(g, 0.1)) ** 2, 0.0)
        a = self.accel * (1.0 - (v / self.desired_speed) ** 4 - interaction)
        speed = np.clip(v + a * env.cfg.decision_dt, 0.0, cfg.max_speed)
        return targets_to_action(speed, steer, cfg, current_speed=v, horizon=env.cfg.decision_dt)


def make_policy(name: str, seed: int | None = None):
    """A scripted policy by name: "random" or "idm"."""
    if name == "random":
        return RandomPolicy(seed)
    if name == "idm":
        return IDMPolicy()
    raise ValueError(f"unknown policy {name!r}: use 'random' or 'idm' (learned policies: `sumo-svo eval --checkpoint`)")
