"""VectorNet observations in each agent's own frame, built for all agents at once.

Per agent (shapes with V = max_vehicles, H = history, S = max_map_elements + max_route_elements,
P = points_per_element):

- "vehicles"      (V, H, 7) float32 [x, y, heading, speed, svo, element_index, step_index]
                  slot 0 is the ego, slots 1.. the nearest vehicles (agents and background) within
                  the perception range, nearest first; step H-1 is the current step.
- "vehicles_mask" (V, H) bool: True where a pose exists (padding and not-yet-seen steps are False).
- "vehicle_type"  (V,) int8: 0 ego, 1 learned agent, 2 SUMO background vehicle (padding 0, masked).
- "static"        (S, P, 6) float32 [x, y, heading, lane_width, element_index, point_index]
                  the nearest centreline/sideline pieces (first max_map_elements slots), then the
                  nearest pieces of the agent's own global path.
- "static_mask"   (S, P) bool.
- "static_type"   (S,) int8: 0 centreline, 1 sideline, 2 route.
- "static_id"     (S,) int32: row of each polyline in `FeatureBuilder.static_table()` (-1 = empty slot).
- "static_pose"   (S, 4) float32 [x, y, cos, sin]: each polyline's own frame (its first point and
                  direction) in the ego frame (x, y normalised like the points). With the table this
                  rebuilds "static" exactly, which lets trainers store 2 numbers per polyline
                  instead of P x 6, and lets encoders embed each polyline once per network (see nn/).

Normalisation: x, y by the perception range (clipped to [-2, 2]); heading relative to the ego by pi;
speed by v_max (clipped to [0, 2]); lane width by 5 m; element and step/point indices by their maximum,
so every feature lies in [-2, 2]. Background vehicles have svo 0 (unknown; their type tells them apart).
The recognition policy uses the same tensor without the svo column (`recognition_view`).
"""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from gymnasium import spaces

from . import geometry
from .config import ObservationConfig, VehicleConfig
from .scenario import ROUTE, Scenario

VEHICLE_FEATURES = ("x", "y", "heading", "speed", "svo", "element_index", "step_index")
STATIC_FEATURES = ("x", "y", "heading", "lane_width", "element_index", "point_index")
SVO_COLUMN = VEHICLE_FEATURES.index("svo")
EGO, AGENT, BACKGROUND = 0, 1, 2
LANE_WIDTH_SCALE = 5.0
COORD_CLIP = 2.0
"""Normalised coordinates (metres / perception range) and speeds are clipped to +-COORD_CLIP."""


def observation_space(cfg: ObservationConfig) -> spaces.Dict:
    """The per-agent observation space (one object; PettingZoo wants the same one every call)."""
    V, H, P = cfg.max_vehicles, cfg.history, cfg.points_per_element
    S = cfg.max_map_elements + cfg.max_route_elements
    return spaces.Dict(
        {
            "vehicles": spaces.Box(-COORD_CLIP, COORD_CLIP, (V, H, len(VEHICLE_FEATURES)), np.float32),
            "vehicles_mask": spaces.MultiBinary((V, H)),
            "vehicle_type": spaces.Box(0, 2, (V,), np.int8),
            "static": spaces.Box(-COORD_CLIP, COORD_CLIP, (S, P, len(STATIC_FEATURES)), np.float32),
            "static_mask": spaces.MultiBinary((S, P)),
            "static_type": spaces.Box(0, 2, (S,), np.int8),
            "static_id": spaces.Box(-1, np.iinfo(np.int32).max, (S,), np.int32),
            "static_pose": spaces.Box(-COORD_CLIP, COORD_CLIP, (S, 4), np.float32),
        }
    )


def recognition_view(vehicles: np.ndarray) -> np.ndarray:
    """The recognition policy's vehicle features: the decision features without the svo column."""
    keep = [i for i in range(vehicles.shape[-1]) if i != SVO_COLUMN]
    return vehicles[..., keep]


class VehicleHistory:
    """World-frame pose histories of every vehicle seen in an episode.

    Slots 0..N-1 are the agents; background vehicles get slots on first sight.
    poses: (C, H, 4) [x, y, heading, speed]; valid: (C, H) bool; column H-1 is the current step.
    """

    def __init__(self, n_agents: int, history: int):
        self.n_agents = n_agents
        self.history = history
        cap = n_agents + 32
        self.poses = np.zeros((cap, history, 4))
        self.valid = np.zeros((cap, history), dtype=bool)
        self.background_slot: dict[str, int] = {}

    def _slots(self, bg_ids: list[str]) -> np.ndarray:
        for vid in bg_ids:
            if vid not in self.background_slot:
                slot = self.n_agents + len(self.background_slot)
                if slot >= len(self.poses):
                    grow = len(self.poses)
                    self.poses = np.concatenate([self.poses, np.zeros((grow,) + self.poses.shape[1:])])
                    self.valid = np.concatenate([self.valid, np.zeros((grow, self.history), dtype=bool)])
                self.background_slot[vid] = slot
        return np.array([self.background_slot[v] for v in bg_ids], dtype=np.int64)

    def push(self, agent_poses: np.ndarray, agent_present: np.ndarray, bg_ids: list[str], bg_poses: np.ndarray) -> None:
        """Append the current step: agents (N, 4) where present, background vehicles by id."""
        slots = self._slots(bg_ids)
        used = self.n_agents + len(self.background_slot)
        self.poses[:used, :-1] = self.poses[:used, 1:]
        self.valid[:used, :-1] = self.valid[:used, 1:]
        self.valid[:used, -1] = False
        self.poses[: self.n_agents, -1] = agent_poses
        self.valid[: self.n_agents, -1] = agent_present
        if len(slots):
            self.poses[slots, -1] = bg_poses
            self.valid[slots, -1] = True

    @property
    def used(self) -> int:
        return self.n_agents + len(self.background_slot)


class FeatureBuilder:
    """Builds the batched observation of all agents from the static elements and the histories."""

    def __init__(self, scenario: Scenario, cfg: ObservationConfig, vehicle: VehicleConfig):
        self.cfg = cfg
        self.vehicle = vehicle
        st = scenario.static
        self._is_route = st.kind == ROUTE
        self.map_points = st.points[~self._is_route].astype(np.float64)
        self.map_valid = st.valid[~self._is_route]
        self.map_kind = st.kind[~self._is_route]
        self.route_points = st.points[self._is_route].astype(np.float64)
        self.route_valid = st.valid[self._is_route]
        self.route_owner = st.owner[self._is_route]
        # One table of all static points, so map and route pieces are gathered and transformed together.
        self._all_points = np.concatenate([self.map_points, self.route_points]).astype(np.float32)
        self._all_valid = np.concatenate([self.map_valid, self.route_valid])
        self._all_kind = np.concatenate([self.map_kind, np.full(len(self.route_points), ROUTE, dtype=np.int8)])
        # Candidate tables, so each step measures distances to few elements only: per grid cell the map
        # pieces that can lie within range of any point of the cell, and per route its own pieces.
        self._map_far = _far_points(self.map_points, self.map_valid)
        self._route_far = _far_points(self.route_points, self.route_valid)
        self._grid = _CandidateGrid(self._map_far[:-1], scenario.bounds, cfg.perception_range)
        owners = [np.flatnonzero(self.route_owner == r) for r in range(len(scenario.routes))]
        self._route_candidates = _pad_rows(owners, fill=len(self.route_points))
        self._frames = self._all_points[:, 0, :3].astype(np.float64)  # (E, 3) first point and direction
        self.space = observation_space(cfg)

    def static_table(self) -> dict[str, np.ndarray]:
        """Every static polyline in its own frame (origin at its first point, x along its direction).

        points (E, P, 4) float32 [x, y, heading, lane_width] in metres/radians; valid (E, P) bool;
        kind (E,) int8 (centreline, sideline, route). Rows are what "static_id" indexes.
        """
        x0, y0, h0 = (self._frames[:, i] for i in range(3))
        local = geometry.to_frame(self._all_points[..., :2].astype(np.float64), np.stack([x0, y0], 1), h0)
        pts = np.zeros_like(self._all_points)
        pts[..., :2] = local
        pts[..., 2] = geometry.wrap_angle(self._all_points[..., 2] - h0[:, None])
        pts[..., 3] = self._all_points[..., 3]
        pts[~self._all_valid] = 0.0
        return {"points": pts, "valid": self._all_valid.copy(), "kind": self._all_kind.copy()}

    def _nearest_static(self, xy: np.ndarray, far: np.ndarray, candidates: np.ndarray, k: int) -> np.ndarray:
        """Indices (N, k) of the k nearest elements within range (-1 = none), nearest first.

        far: (E+1, P, 2) element points with padding moved far away and a last all-far dummy element;
        candidates: (N, C) element indices to consider (the dummy E pads the rows).
        """
        from . import kernels  # numba loads on the first step, not at import
        return kernels.nearest_elements(np.ascontiguousarray(xy, dtype=np.float64), far, candidates, k,
                                        float(self.cfg.perception_range))

    def _static_features(self, ego: np.ndarray, idx: np.ndarray, points: np.ndarray, valid: np.ndarray):
        R, P = self.cfg.perception_range, self.cfg.points_per_element
        K = idx.shape[1]
        safe = np.maximum(idx, 0)
        pts = points[safe]  # (N, K, P, 4)
        mask = valid[safe] & (idx >= 0)[..., None]
        feat = np.empty(pts.shape[:3] + (6,), dtype=np.float32)
        feat[..., 0:2] = geometry.to_frame_scaled(pts[..., :2], ego[:, :2], ego[:, 2], R, COORD_CLIP)
        feat[..., 2] = geometry.angle_difference(pts[..., 2], ego[:, None, None, 2].astype(np.float32)) * np.float32(1 / np.pi)
        feat[..., 3] = pts[..., 3] * np.float32(1 / LANE_WIDTH_SCALE)
        feat[..., 4] = (np.arange(K, dtype=np.float32) / max(K - 1, 1))[None, :, None]
        feat[..., 5] = (np.arange(P, dtype=np.float32) / (P - 1))[None, None, :]
        feat *= mask[..., None]
        return feat, mask

    def build(self, history: VehicleHistory, active: np.ndarray, svo: np.ndarray, route_index: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """Observations of all N agents (rows of inactive agents are zero) and the agent index of each
        vehicle element (N, V) int64 (-1 for background vehicles and empty slots). Only the active rows
        are computed: finished agents cost nothing but their zero rows."""
        cfg = self.cfg
        N, H, V = history.n_agents, cfg.history, cfg.max_vehicles
        S, P = cfg.max_map_elements + cfg.max_route_elements, cfg.points_per_element
        rows = np.flatnonzero(active)
        if len(rows) == N:  # every agent active: the rows are the observation
            eager, neighbour_index = self._build_rows(history, rows, active, svo, route_index)
        else:
            eager = {
                "vehicles": np.zeros((N, V, H, 7), dtype=np.float32),
                "vehicles_mask": np.zeros((N, V, H), dtype=bool),
                "vehicle_type": np.full((N, V), EGO, dtype=np.int8),
                "static_type": np.zeros((N, S), dtype=np.int8),
                "static_id": np.full((N, S), -1, dtype=np.int32),
                "static_pose": np.zeros((N, S, 4), dtype=np.float32),
            }
            neighbour_index = np.full((N, V), -1, dtype=np.int64)
            if len(rows):
                part, nbr = self._build_rows(history, rows, active, svo, route_index[rows])
                for k, v in part.items():
                    eager[k][rows] = v
                neighbour_index[rows] = nbr
        ego = history.poses[rows, -1]
        idx = eager["static_id"][rows].astype(np.int64)

        def static_points() -> dict[str, np.ndarray]:
            static = np.zeros((N, S, P, 6), dtype=np.float32)
            static_mask = np.zeros((N, S, P), dtype=bool)
            if len(rows):
                static[rows], static_mask[rows] = self._static_features(ego, idx, self._all_points, self._all_valid)
            return {"static": static, "static_mask": static_mask}

        return Observation(eager, static_points), neighbour_index

    def _build_rows(self, history: VehicleHistory, rows: np.ndarray, active: np.ndarray, svo: np.ndarray,
                    route_index: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """The observations of the agents `rows` (n,), all active."""
        from . import kernels  # numba loads on the first step, not at import
        cfg = self.cfg
        N, H, V = history.n_agents, cfg.history, cfg.max_vehicles
        R = cfg.perception_range
        n = len(rows)
        ego = history.poses[rows, -1]  # (n, 4)
        used = history.used
        present = history.valid[:used, -1].copy()
        present[:N] &= active

        # Vehicle elements: the ego, then the nearest present vehicles within range.
        cur = np.ascontiguousarray(history.poses[:used, -1, :2])
        k = min(V - 1, used)
        nearest = kernels.nearest_vehicles(cur, present, np.ascontiguousarray(ego[:, :2]), rows, float(R), k)
        slots = np.full((n, V), -1, dtype=np.int64)
        slots[:, 0] = rows
        slots[:, 1 : 1 + k] = nearest
        is_agent = (slots >= 0) & (slots < N)
        svo_full = np.zeros(used)
        svo_full[:N] = svo
        vehicles, mask = kernels.vehicle_tokens(history.poses, history.valid, slots, np.ascontiguousarray(ego), svo_full, N,
                                                float(R), COORD_CLIP, float(self.vehicle.max_speed))
        vtype = np.where(is_agent, AGENT, BACKGROUND).astype(np.int8)
        vtype[:, 0] = EGO
        vtype[slots < 0] = EGO
        neighbour_index = np.where(is_agent, slots, -1)

        # Static elements: nearest map pieces, then nearest pieces of the agent's own route.
        map_idx = self._nearest_static(ego[:, :2], self._map_far, self._grid.candidates(ego[:, :2]), cfg.max_map_elements)
        route_idx = self._nearest_static(ego[:, :2], self._route_far, self._route_candidates[route_index], cfg.max_route_elements)
        idx = np.concatenate([map_idx, np.where(route_idx >= 0, route_idx + len(self.map_points), -1)], axis=1)
        static_type = np.where(idx >= 0, self._all_kind[np.maximum(idx, 0)], 0).astype(np.int8)
        static_pose = kernels.element_poses(self._frames, idx, np.ascontiguousarray(ego), float(R), COORD_CLIP)
        obs = {
            "vehicles": vehicles,
            "vehicles_mask": mask,
            "vehicle_type": vtype,
            "static_type": static_type,
            "static_id": idx.astype(np.int32),
            "static_pose": static_pose,
        }
        return obs, neighbour_index


class Observation(Mapping):
    """The batched observation: a read-only mapping of the keys of `observation_space`. The per-point
    static features ("static", "static_mask": 46 x 10 points per agent) are computed on first access
    only: the trainers and the replay memory rebuild them from "static_id" and "static_pose", so most
    steps never pay for them; everything that reads them (the PettingZoo view, tests) gets them exactly."""

    LAZY = ("static", "static_mask")

    def __init__(self, eager: dict[str, np.ndarray], lazy):
        self._data = eager
        self._lazy = lazy

    def __getitem__(self, key: str) -> np.ndarray:
        if key in self.LAZY and key not in self._data:
            self._data.update(self._lazy())
        return self._data[key]

    def __iter__(self):
        return iter(("vehicles", "vehicles_mask", "vehicle_type", "static", "static_mask", "static_type", "static_id",
                     "static_pose"))

    def __len__(self) -> int:
        return 8

    def __repr__(self) -> str:
        return f"Observation({', '.join(f'{k}: {self[k].shape}' for k in self)})"


def _far_points(points: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(E, P, >=2) points -> (E+1, P, 2) float32 with invalid points and a final dummy element far away."""
    far = np.where(valid[..., None], points[..., :2], 1e9).astype(np.float32)
    return np.concatenate([far, np.full((1,) + far.shape[1:], 1e9, dtype=np.float32)])


def _pad_rows(rows: list[np.ndarray], fill: int) -> np.ndarray:
    width = max(1, max((len(r) for r in rows), default=1))
    out = np.full((len(rows), width), fill, dtype=np.int64)
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


class _CandidateGrid:
    """Square cells over the network (plus the perception range around it); each cell lists the
    elements with a point within range of some point of the cell. Exact, not an approximation:
    an element that is not listed is out of range from anywhere in the cell."""

    def __init__(self, far: np.ndarray, bounds: tuple[float, float, float, float], perception_range: float, cell: float = 10.0):
        xmin, ymin, xmax, ymax = bounds
        self.x0, self.y0, self.cell = xmin - perception_range, ymin - perception_range, cell
        self.nx = int(np.ceil((xmax - xmin + 2 * perception_range) / cell))
        self.ny = int(np.ceil((ymax - ymin + 2 * perception_range) / cell))
        cx = self.x0 + (np.arange(self.nx) + 0.5) * cell
        cy = self.y0 + (np.arange(self.ny) + 0.5) * cell
        centres = np.stack(np.meshgrid(cx, cy, indexing="ij"), axis=-1).reshape(-1, 2)
        reach = perception_range + cell / np.sqrt(2) + 1e-3
        rows = []
        for c in centres:
            d = np.sqrt(((far - c) ** 2).sum(-1)).min(axis=1)
            rows.append(np.flatnonzero(d <= reach))
        self.table = _pad_rows(rows, fill=len(far))

    def candidates(self, xy: np.ndarray) -> np.ndarray:
        ix = np.clip(((xy[:, 0] - self.x0) // self.cell).astype(np.int64), 0, self.nx - 1)
        iy = np.clip(((xy[:, 1] - self.y0) // self.cell).astype(np.int64), 0, self.ny - 1)
        return self.table[ix * self.ny + iy]
