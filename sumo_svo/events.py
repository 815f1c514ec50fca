"""Per-agent outcome classification after each decision step, batched over agents.

Definitions (the authors', see README "Outcomes"):
- collision: the oriented boxes of two vehicles intersect (agents with agents and with SUMO
  background vehicles); a collision SUMO itself reports between an agent and a background
  vehicle counts too;
- off-road: the agent's box, scaled by `offroad_box_scale` (0.6) about its centre, is not inside the
  drivable area (corners and edge midpoints tested against a raster of lanes and junctions);
- off-route: lateral distance to the agent's global path > `offroute_distance` (6 m);
- wrong lane: outside junctions, the heading differs from the nearest lane centreline's by more than
  `wrong_lane_angle` (90 degrees);
- arrived: progress along the global path within `arrive_distance` of the route's destination (only
  without a crash).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import EventConfig, VehicleConfig
from .scenario import Scenario

CRASH_KINDS = ("collision", "offroad", "offroute", "wrong_lane")


@dataclass
class Outcome:
    """Events of one step, (N,) arrays over all agents of the episode (False for inactive agents)."""

    collision: np.ndarray
    offroad: np.ndarray
    offroute: np.ndarray
    wrong_lane: np.ndarray
    arrived: np.ndarray
    progress: np.ndarray  # (N,) arc length along the route [m]
    lateral: np.ndarray  # (N,) distance to the route polyline [m]

    @property
    def departure(self) -> np.ndarray:
        """Off-road, off-route or wrong lane."""
        return self.offroad | self.offroute | self.wrong_lane

    @property
    def crash(self) -> np.ndarray:
        return self.collision | self.departure


def collisions(
    poses: np.ndarray, active: np.ndarray, background: np.ndarray, vehicle: VehicleConfig, sumo_pairs: np.ndarray | None = None
) -> np.ndarray:
    """(N,) bool: active agents whose box overlaps another active agent's or a background vehicle's.

    poses: (N, >=3) centre poses; active: (N,) bool; background: (B, >=3); sumo_pairs: (N,) bool extra
    flags from SUMO's own agent-vs-background collision check.
    """
    from . import kernels  # numba loads on the first step, not at import
    hit = np.zeros(len(poses), dtype=bool)
    idx = np.flatnonzero(active)
    if len(idx):
        bg = np.zeros((0, 3)) if np.size(background) == 0 else np.ascontiguousarray(np.asarray(background)[:, :3], dtype=np.float64)
        hit[idx] = kernels.box_collisions(np.ascontiguousarray(poses[idx, :3], dtype=np.float64), bg,
                                          float(vehicle.length), float(vehicle.width))
    if sumo_pairs is not None:
        hit |= sumo_pairs & active
    return hit


def classify(
    scenario: Scenario,
    poses: np.ndarray,
    route_index: np.ndarray,
    active: np.ndarray,
    background: np.ndarray,
    vehicle: VehicleConfig,
    cfg: EventConfig,
    sumo_pairs: np.ndarray | None = None,
) -> Outcome:
    """Classify every active agent's state after a step. poses (N, 4) centre [x, y, heading, speed].
    Only the active rows are computed (finished agents cost nothing); the others are False / 0."""
    n_all = len(poses)
    hit_all = collisions(poses, active, background, vehicle, sumo_pairs)
    rows = np.flatnonzero(active)
    full = [np.zeros(n_all, dtype=bool) for _ in range(5)] + [np.zeros(n_all), np.zeros(n_all)]
    if len(rows):
        parts = _classify_rows(scenario, poses[rows], route_index[rows], hit_all[rows], vehicle, cfg)
        for arr, part in zip(full, parts):
            arr[rows] = part
    return Outcome(*full)


def _classify_rows(scenario: Scenario, poses: np.ndarray, route_index: np.ndarray, hit: np.ndarray,
                   vehicle: VehicleConfig, cfg: EventConfig) -> tuple[np.ndarray, ...]:
    from . import kernels  # numba loads on the first step, not at import
    xy, heading = np.ascontiguousarray(poses[:, :2], dtype=np.float64), np.ascontiguousarray(poses[:, 2], dtype=np.float64)
    d, j = scenario.drivable, scenario.junction
    scale = cfg.offroad_box_scale / 2
    offroad = ~kernels.box_inside(d.mask, d.x0, d.y0, d.res, xy, heading, vehicle.length * scale, vehicle.width * scale)

    pts, cum, valid, goal = scenario.route_arrays
    lateral, progress = kernels.project_rows(xy, route_index.astype(np.int64), pts, cum, valid)
    offroute = lateral > cfg.offroute_distance

    wrong_lane = kernels.wrong_way(xy, heading, scenario.lane_seg_a, scenario.lane_seg_b, scenario.lane_seg_heading,
                                   float(cfg.wrong_lane_angle), j.mask, j.x0, j.y0, j.res)

    crash = hit | offroad | offroute | wrong_lane
    arrived = (progress >= goal[route_index] - cfg.arrive_distance) & ~crash
    return hit, offroad, offroute, wrong_lane, arrived, progress, lateral
