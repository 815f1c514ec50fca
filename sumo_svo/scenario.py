"""Scenario: everything about a network that is computed once and then only read each step.

Lanes, global paths (routes) as polylines, spawn slots, the drivable-area and junction rasters
used by the outcome checks, and the static VectorNet polylines (centrelines, road sidelines,
route pieces) in world coordinates. Loaded with sumolib from `networks/<name>/`.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import geometry
from .config import EventConfig, ObservationConfig
from .networks import ScenarioError, preflight, read_scenario_toml, scenario_dir, spawn_layouts

CENTERLINE, SIDELINE, ROUTE = 0, 1, 2
"""Static element types (also the type ids the networks embed)."""


@dataclass
class Route:
    """A global path: a sequence of connected lanes from a spawn lane to a destination."""

    id: str
    lanes: list[str]
    edges: list[str]
    points: np.ndarray  # (P, 2) world polyline through the lanes and the junction lanes between them
    cumlen: np.ndarray  # (P,) arc length at each vertex [m]
    width: float
    goal: float  # arc length of the destination [m] (default: the end of the last lane)

    @property
    def length(self) -> float:
        return float(self.cumlen[-1])


@dataclass(frozen=True)
class SpawnSlots:
    """The spawn slots of one layout (at one density): where an episode's agents may start."""

    layout: str
    xy: np.ndarray  # (S, 2) world position of each slot (vehicle centre)
    heading: np.ndarray  # (S,) lane heading at the slot [rad]
    lane: list[str]  # (S,) lane id of each slot
    routes: list[list[int]]  # (S,) indices of the routes that start on the slot's lane
    position: np.ndarray  # (S,) lane position of each slot [m]

    @property
    def capacity(self) -> int:
        """How many agents the layout holds at once."""
        return len(self.xy)

    def min_gap(self) -> float:
        """Smallest centre distance between two slots of the same lane [m] (inf when no lane has two);
        slots of side-by-side lanes are a lane width apart and cannot overlap."""
        gaps = [np.diff(np.sort(self.position[[i for i, l in enumerate(self.lane) if l == lane]]))
                for lane in set(self.lane)]
        gaps = [g for g in gaps if len(g)]
        return float(min(g.min() for g in gaps)) if gaps else float("inf")


@dataclass
class Raster:
    """A boolean grid over the network: cell (iy, ix) covers [x0 + ix*res, x0 + (ix+1)*res) x [...]."""

    mask: np.ndarray  # (H, W) bool
    x0: float
    y0: float
    res: float

    def lookup(self, points: np.ndarray) -> np.ndarray:
        """points (..., 2) -> (...) bool; points outside the grid are False."""
        ix = np.floor((points[..., 0] - self.x0) / self.res).astype(np.int64)
        iy = np.floor((points[..., 1] - self.y0) / self.res).astype(np.int64)
        h, w = self.mask.shape
        inside = (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
        out = np.zeros(points.shape[:-1], dtype=bool)
        out[inside] = self.mask[iy[inside], ix[inside]]
        return out


@dataclass
class StaticElements:
    """Padded static polylines in world coordinates."""

    points: np.ndarray  # (E, P, 4) float32 [x, y, heading, lane_width]
    valid: np.ndarray  # (E, P) bool
    kind: np.ndarray  # (E,) int8: CENTERLINE / SIDELINE / ROUTE
    owner: np.ndarray  # (E,) int16: route index for ROUTE elements, -1 otherwise


class Scenario:
    """A loaded scenario. Use `load_scenario()`; instances are cached and shared (read-only)."""

    def __init__(self, folder: Path, events: EventConfig, obs: ObservationConfig):
        import sumolib

        self.folder = folder
        self.meta = read_scenario_toml(folder)
        self.name: str = self.meta.get("name", folder.name)
        self.net_path = folder / self.meta.get("net", f"{self.name}.net.xml")
        preflight(self.net_path)  # in a subprocess: a malformed file must not crash this process in libsumo
        try:
            self.net = sumolib.net.readNet(str(self.net_path), withInternal=True)
        except Exception as exc:  # sumolib raises SAXParseException, KeyError, ValueError, ...
            raise ScenarioError(f"cannot read network {self.net_path}: {type(exc).__name__}: {exc}") from None
        self.lanes = {lane.getID(): lane for e in self.net.getEdges(withInternal=True) for lane in e.getLanes()}
        if not self.lanes:
            raise ScenarioError(f"network {self.net_path} has no lanes; rebuild it with `sumo-svo netgen`")
        self.routes = [self._route(r) for r in self._list("route")]
        if not self.routes:
            raise ScenarioError(f"{folder}/scenario.toml declares no [[route]]")
        self.default_layout, self.layouts = spawn_layouts(folder, self.meta)
        self._slots: dict[tuple, SpawnSlots] = {}
        self.spawn_slots()  # the default layout is checked on load; the others when first asked for
        self.bounds = self._bounds()
        self.drivable, self.junction = self._rasters(events.raster_resolution)
        self._lane_segments()
        self.static = self._static_elements(obs)

    # ------------------------------------------------------------------ declarations
    def _list(self, key: str) -> list[dict]:
        value = self.meta.get(key, [])
        if not isinstance(value, list):
            raise ScenarioError(f"{self.folder}/scenario.toml: `{key}` must be an array of tables ([[{key}]])")
        return value

    def _lane(self, lane_id: str, where: str):
        if lane_id not in self.lanes:
            normal = sorted(k for k in self.lanes if not k.startswith(":"))
            raise ScenarioError(f"{where}: lane {lane_id!r} is not in {self.net_path.name}; its lanes are {normal}")
        return self.lanes[lane_id]

    def _route(self, spec: dict) -> Route:
        rid = spec.get("id")
        lanes = spec.get("lanes")
        if not rid or not isinstance(lanes, list) or not lanes:
            raise ScenarioError(f"{self.folder}/scenario.toml: every [[route]] needs `id` and a non-empty `lanes` list ({spec})")
        where = f"route {rid!r} in {self.folder}/scenario.toml"
        shapes = [np.asarray(self._lane(lanes[0], where).getShape())]
        for a, b in zip(lanes[:-1], lanes[1:]):
            self._lane(b, where)
            chain = self._junction_chain(a, b)
            if chain is None:
                reachable = sorted(c.getToLane().getID() for c in self.lanes[a].getOutgoing())
                raise ScenarioError(
                    f"{where}: lane {a!r} is not connected to lane {b!r} in {self.net_path.name} "
                    f"(from {a!r} one can reach {reachable}); fix the lane list or add a connection and rebuild"
                )
            shapes += [np.asarray(self.lanes[v].getShape()) for v in chain]
            shapes.append(np.asarray(self.lanes[b].getShape()))
        points = np.concatenate(shapes)
        keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-6])
        points = points[keep]
        cumlen = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
        edges = []
        for lane in lanes:
            edge = self.lanes[lane].getEdge().getID()
            if not edges or edges[-1] != edge:
                edges.append(edge)
        width = min(self.lanes[lane].getWidth() for lane in lanes)
        last = self.lanes[lanes[-1]].getLength()
        destination = float(spec.get("destination", last))
        if not 0.0 <= destination <= last:
            raise ScenarioError(f"{where}: destination={destination} must lie on its last lane, in [0, {last:.1f}] m")
        goal = float(cumlen[-1]) - (last - destination)
        return Route(rid, list(lanes), edges, points, cumlen, width, goal)

    def _junction_chain(self, a: str, b: str) -> list[str] | None:
        """Internal lanes leading from lane a to lane b ([] for a direct connection), None if unconnected."""
        for conn in self.lanes[a].getOutgoing():
            if conn.getToLane().getID() != b:
                continue
            chain, via = [], conn.getViaLaneID()
            while via and via in self.lanes and len(chain) < 16:
                chain.append(via)
                nxt = [c for c in self.lanes[via].getOutgoing()]
                via = nxt[0].getToLane().getID() if nxt and nxt[0].getToLane().getID().startswith(":") else None
            return chain
        return None

    def spawn_slots(self, layout: str = "", length: float | None = None, spacing: float | None = None) -> SpawnSlots:
        """The slots of a named layout ("" = the scenario's default). `length` and `spacing` are the density
        knobs: each zone then spans [start, start + length] with a slot every `spacing` m, instead of its own
        `end` and `spacing` (zones given as explicit `positions` keep them)."""
        layout = layout or self.default_layout
        key = (layout, length, spacing)
        if key not in self._slots:
            if layout not in self.layouts:
                raise ScenarioError(f"spawn layout {layout!r} is not in {self.folder}/scenario.toml; its layouts are "
                                    f"{sorted(self.layouts)} (choose one with --set env.spawn=NAME)")
            self._slots[key] = self._layout_slots(layout, self.layouts[layout], length, spacing)
        return self._slots[key]

    def _layout_slots(self, layout: str, zones: list[dict], length: float | None, spacing: float | None) -> SpawnSlots:
        xs, ys, hs, lanes, route_sets, positions = [], [], [], [], [], []
        for zone in zones:
            lane_id = zone.get("lane")
            where = f"spawn zone {zone} of layout {layout!r} in {self.folder}/scenario.toml"
            lane = self._lane(lane_id, where)
            routes = [i for i, r in enumerate(self.routes) if r.lanes[0] == lane_id]
            if not routes:
                raise ScenarioError(f"{where}: no [[route]] starts on lane {lane_id!r}; add one or drop the zone")
            if "positions" in zone:
                if length is not None or spacing is not None:
                    raise ScenarioError(f"{where}: spawn layout {layout!r} lists fixed `positions`; env.spawn_length and "
                                        "env.spawn_spacing act on start/end/spacing zones only: drop them or choose a "
                                        "layout of zones (e.g. env.spawn=sparse)")
                at = np.asarray(zone["positions"], dtype=float)
                if at.ndim != 1 or not len(at) or at.min() < 0 or at.max() > lane.getLength():
                    raise ScenarioError(f"{where}: `positions` must be lane positions in [0, {lane.getLength():.1f}] m")
            else:
                start = float(zone.get("start", 0.0))
                end = start + float(length) if length is not None else float(zone.get("end", lane.getLength()))
                step = float(spacing) if spacing is not None else float(zone.get("spacing", 8.0))
                if not 0 <= start <= end <= lane.getLength() or step <= 0:
                    raise ScenarioError(
                        f"{where}: need 0 <= start <= end <= lane length {lane.getLength():.1f} and spacing > 0 "
                        f"(here start={start}, end={end}, spacing={step}; env.spawn_length / env.spawn_spacing override them)")
                at = np.arange(start, end + 1e-9, step)
            shape = np.asarray(lane.getShape())
            cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(shape, axis=0), axis=1))])
            for s in at:
                k = min(np.searchsorted(cum, s, side="right") - 1, len(shape) - 2)
                t = (s - cum[k]) / max(cum[k + 1] - cum[k], 1e-9)
                p = shape[k] + t * (shape[k + 1] - shape[k])
                d = shape[k + 1] - shape[k]
                xs.append(p[0]), ys.append(p[1]), hs.append(np.arctan2(d[1], d[0]))
                lanes.append(lane_id), route_sets.append(routes), positions.append(float(s))
        if not xs:
            raise ScenarioError(f"{self.folder}/scenario.toml: spawn layout {layout!r} has no slot")
        return SpawnSlots(layout, np.stack([xs, ys], axis=1), np.asarray(hs), lanes, route_sets, np.asarray(positions))

    # ------------------------------------------------------------------ rasters
    def _bounds(self) -> tuple[float, float, float, float]:
        """Bounding box of every lane surface and junction shape (sumolib's own bbox ignores lane widths)."""
        pts = [np.asarray(n.getShape()) for n in self.net.getNodes() if len(n.getShape())]
        for lane in self.lanes.values():
            shape = np.asarray(lane.getShape())
            pts += [shape - lane.getWidth() / 2, shape + lane.getWidth() / 2]
        allp = np.concatenate(pts)
        lo, hi = allp.min(0), allp.max(0)
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    def _rasters(self, res: float) -> tuple[Raster, Raster]:
        from matplotlib.path import Path as MplPath

        xmin, ymin, xmax, ymax = self.bounds
        margin = 4.0
        x0, y0 = xmin - margin, ymin - margin
        w = int(np.ceil((xmax - xmin + 2 * margin) / res))
        h = int(np.ceil((ymax - ymin + 2 * margin) / res))
        drivable = np.zeros((h, w), dtype=bool)
        junction = np.zeros((h, w), dtype=bool)

        def cells(lo: np.ndarray, hi: np.ndarray):
            ix0, iy0 = max(int((lo[0] - x0) / res), 0), max(int((lo[1] - y0) / res), 0)
            ix1, iy1 = min(int((hi[0] - x0) / res) + 2, w), min(int((hi[1] - y0) / res) + 2, h)
            gx = x0 + (np.arange(ix0, ix1) + 0.5) * res
            gy = y0 + (np.arange(iy0, iy1) + 0.5) * res
            pts = np.stack(np.meshgrid(gx, gy), axis=-1)
            return (slice(iy0, iy1), slice(ix0, ix1)), pts

        for lane_id, lane in self.lanes.items():
            shape = np.asarray(lane.getShape())
            half = lane.getWidth() / 2
            target = [drivable] + ([junction] if lane_id.startswith(":") else [])
            for i in range(len(shape) - 1):
                a, b = shape[i], shape[i + 1]
                sl, pts = cells(np.minimum(a, b) - half, np.maximum(a, b) + half)
                d = b - a
                L2 = max(float(d @ d), 1e-12)
                t = ((pts - a) @ d) / L2
                lat = np.abs((pts[..., 0] - a[0]) * d[1] - (pts[..., 1] - a[1]) * d[0]) / np.sqrt(L2)
                inside = (t >= 0) & (t <= 1) & (lat <= half)
                if 0 < i:  # round joints at interior vertices, so bends have no gaps
                    inside |= np.linalg.norm(pts - a, axis=-1) <= half
                for grid in target:
                    grid[sl] |= inside
        for node in self.net.getNodes():
            shape = np.asarray(node.getShape())
            if node.getType() == "dead_end" or len(shape) < 3:
                continue
            sl, pts = cells(shape.min(0), shape.max(0))
            inside = MplPath(shape).contains_points(pts.reshape(-1, 2)).reshape(pts.shape[:2])
            drivable[sl] |= inside
            junction[sl] |= inside
        # Close hairline gaps where lane surfaces and junction polygons meet (they are rasterised apart).
        return Raster(_close(drivable), x0, y0, res), Raster(_close(junction), x0, y0, res)

    def _lane_segments(self) -> None:
        """Centreline segments of normal (non-junction) lanes, for the wrong-lane heading check."""
        a, b = [], []
        for lane_id, lane in self.lanes.items():
            if lane_id.startswith(":"):
                continue
            shape = np.asarray(lane.getShape())
            a.append(shape[:-1]), b.append(shape[1:])
        self.lane_seg_a = np.concatenate(a)
        self.lane_seg_b = np.concatenate(b)
        d = self.lane_seg_b - self.lane_seg_a
        self.lane_seg_heading = np.arctan2(d[:, 1], d[:, 0])

    # ------------------------------------------------------------------ static elements
    def sidelines(self) -> list[np.ndarray]:
        """Road boundaries: the outline of the drivable area, without the open ends at dead-end nodes."""
        import contourpy

        r = self.drivable
        gen = contourpy.contour_generator(z=r.mask.astype(np.float32), name="serial")
        ends = [np.asarray(n.getShape()) for n in self.net.getNodes() if n.getType() == "dead_end" and len(n.getShape()) >= 2]
        lines = []
        for line in gen.lines(0.5):
            world = np.stack([r.x0 + (line[:, 0] + 0.5) * r.res, r.y0 + (line[:, 1] + 0.5) * r.res], axis=1)
            open_end = np.zeros(len(world), dtype=bool)
            for shape in ends:
                d, _, _ = geometry.point_segment_distance(world[:, None], shape[None, :-1], shape[None, 1:])
                open_end |= d.min(axis=1) < 2.5 * r.res + 1e-6
            # Split at the open ends; keep the boundary runs in between.
            runs, current = [], []
            for p, skip in zip(world, open_end):
                if skip:
                    if len(current) > 1:
                        runs.append(np.asarray(current))
                    current = []
                else:
                    current.append(p)
            if len(current) > 1:
                runs.append(np.asarray(current))
            if len(runs) > 1 and not open_end[0] and not open_end[-1] and np.allclose(world[0], world[-1]):
                runs[0] = np.concatenate([runs.pop(), runs[0]])  # a closed outline's first and last runs join
            lines += [run for run in runs if len(run) > 1]
        return lines

    def _static_elements(self, obs: ObservationConfig) -> StaticElements:
        P, ds = obs.points_per_element, obs.point_spacing
        pieces: list[tuple[np.ndarray, float, int, int]] = []

        def add(poly: np.ndarray, width: float, kind: int, owner: int) -> None:
            for piece in geometry.split_polyline(geometry.resample_polyline(poly, ds), P):
                pieces.append((piece, width, kind, owner))

        for lane in self.lanes.values():
            add(np.asarray(lane.getShape()), lane.getWidth(), CENTERLINE, -1)
        for line in self.sidelines():
            add(line, 0.0, SIDELINE, -1)
        for i, route in enumerate(self.routes):
            add(route.points, route.width, ROUTE, i)
        E = len(pieces)
        points = np.zeros((E, P, 4), dtype=np.float32)
        valid = np.zeros((E, P), dtype=bool)
        for e, (piece, width, _, _) in enumerate(pieces):
            n = len(piece)
            points[e, :n, :2] = piece
            points[e, :n, 2] = geometry.polyline_headings(piece) if n > 1 else 0.0
            points[e, :n, 3] = width
            valid[e, :n] = True
        kind = np.array([p[2] for p in pieces], dtype=np.int8)
        owner = np.array([p[3] for p in pieces], dtype=np.int16)
        return StaticElements(points, valid, kind, owner)

    # ------------------------------------------------------------------ route arrays
    @functools.cached_property
    def route_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Padded route polylines for batched projection: points (R, P, 2), cumlen (R, P), valid segments (R, P-1), goal (R,)."""
        P = max(len(r.points) for r in self.routes)
        pts = np.zeros((len(self.routes), P, 2))
        cum = np.zeros((len(self.routes), P))
        valid = np.zeros((len(self.routes), P - 1), dtype=bool)
        for i, r in enumerate(self.routes):
            n = len(r.points)
            pts[i, :n], pts[i, n:] = r.points, r.points[-1]
            cum[i, :n], cum[i, n:] = r.cumlen, r.cumlen[-1]
            valid[i, : n - 1] = True
        return pts, cum, valid, np.array([r.goal for r in self.routes])


def _close(mask: np.ndarray) -> np.ndarray:
    """Binary closing with a 3x3 square (dilate, then erode): fills holes up to two cells wide."""
    def dilate(m: np.ndarray) -> np.ndarray:
        p = np.pad(m, 1)
        out = np.zeros_like(m)
        for dy in (0, 1, 2):
            for dx in (0, 1, 2):
                out |= p[dy : dy + m.shape[0], dx : dx + m.shape[1]]
        return out

    return ~dilate(~dilate(mask))


def _mtimes(folder: Path) -> tuple:
    return tuple(sorted((p.name, p.stat().st_mtime_ns) for p in folder.iterdir() if p.is_file()))


@functools.lru_cache(maxsize=16)
def _load(folder: str, stamp: tuple, events_key: tuple, obs_key: tuple) -> Scenario:
    return Scenario(Path(folder), EventConfig(*events_key), ObservationConfig(*obs_key))


def load_scenario(scenario: str | Path, events: EventConfig | None = None, obs: ObservationConfig | None = None) -> Scenario:
    """Load (or fetch from the in-process cache) a scenario by built-in name or folder path."""
    import dataclasses

    folder = scenario_dir(scenario)
    events = events or EventConfig()
    obs = obs or ObservationConfig()
    return _load(str(folder), _mtimes(folder), dataclasses.astuple(events), dataclasses.astuple(obs))
