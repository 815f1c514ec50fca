"""SumoBridge: the only module that talks to libsumo (or traci, for sumo-gui viewing).

It defends against libsumo's sharp edges (../shared/notes/libsumo-facts.md):
- one simulation per process: a module-level owner token makes a second bridge fail loudly
  instead of silently reloading the first one's simulation;
- startup errors come back as "Process Error" with the reason on stderr only: stderr is
  captured around start/load and put into the exception;
- every value handed to libsumo is cast to a Python float/int/str (SWIG rejects numpy scalars);
- non-finite poses never reach moveToXY;
- agents are tracked by our own registry: one missing from getIDList() after a step is reported,
  and the invalid-position sentinel -1073741824 is treated as "missing".

Coordinates: SUMO positions are the front bumper's centre and angles are degrees clockwise from
north. Everything outside this file uses the vehicle's centre and radians counter-clockwise from +x;
the conversion happens here and nowhere else.
"""
from __future__ import annotations

import math
import os
import tempfile
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .config import EnvConfig
from .networks import sumo_tool
from .scenario import Scenario

INVALID_DOUBLE = -1073741824.0  # libsumo's INVALID_DOUBLE_VALUE, returned for vehicles not on the network
AGENT_PREFIX = "agent_"
AGENT_TYPE = "agent"
BACKGROUND_TYPE = "background"

_owner: "weakref.ref[SumoBridge] | None" = None


class SumoError(RuntimeError):
    """SUMO refused to start, or the simulation died; the message carries SUMO's own text."""


class SumoBusyError(SumoError):
    """A second simulation was requested in a process whose libsumo is already in use."""


class TraciConnection:
    """traci behind libsumo's module interface (vehicle, simulation, simulationStep, constants, the
    exception types), on a connection of its own label, so several can run in one process."""

    _count = 0

    def __init__(self):
        import traci

        TraciConnection._count += 1
        self.label = f"sumo_svo_{os.getpid()}_{TraciConnection._count}"
        self._traci = traci
        self.TraCIException, self.FatalTraCIError, self.constants = traci.TraCIException, traci.FatalTraCIError, traci.constants
        self.conn = None

    def start(self, args: list[str]) -> None:
        # traci.start() polls the new SUMO once a second; connecting ourselves at 20 ms saves ~1 s per episode.
        import contextlib
        import io
        import subprocess

        self.close()  # a connection of an earlier (or dead) simulation would block this label
        port = self._traci.getFreeSocketPort()
        proc = subprocess.Popen(args + ["--remote-port", str(port)], stdout=subprocess.DEVNULL)
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # traci prints every retry
                self.conn = self._traci.connect(port, numRetries=1000, proc=proc, waitBetweenRetries=0.02, label=self.label)
        except BaseException:
            proc.kill()
            proc.wait()
            raise
        self.vehicle, self.simulation = self.conn.vehicle, self.conn.simulation

    def simulationStep(self) -> None:
        self.conn.simulationStep()

    def close(self) -> None:
        if self.conn is not None:
            try:
                self.conn.close()
            except Exception:  # noqa: BLE001 - a dead SUMO: the label is freed below all the same
                pass
            self.conn = None
        if self._traci.connection.has(self.label):
            try:
                self._traci.connection.get(self.label).close()
            except Exception:  # noqa: BLE001
                pass


def is_missing(xy: tuple[float, float] | np.ndarray) -> bool:
    """True for libsumo's "no position" sentinel (vehicle pending, teleporting or off the network)."""
    x, y = float(xy[0]), float(xy[1])
    return x <= INVALID_DOUBLE + 1.0 or y <= INVALID_DOUBLE + 1.0 or not (math.isfinite(x) and math.isfinite(y))


def centre_to_sumo(poses: np.ndarray, length: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, >=3) centre poses [x, y, heading rad CCW from +x] -> front-bumper x, y and SUMO angle (deg CW from north)."""
    x = poses[:, 0] + 0.5 * length * np.cos(poses[:, 2])
    y = poses[:, 1] + 0.5 * length * np.sin(poses[:, 2])
    angle = np.mod(90.0 - np.degrees(poses[:, 2]), 360.0)
    return x, y, angle


def sumo_to_centre(front_xy: np.ndarray, angle_deg: np.ndarray, length: float | np.ndarray) -> np.ndarray:
    """Front-bumper positions (M, 2) and SUMO angles (M,) -> centre poses (M, 3) [x, y, heading]."""
    heading = np.radians(90.0 - np.asarray(angle_deg, dtype=float))
    heading = (heading + np.pi) % (2 * np.pi) - np.pi
    x = front_xy[:, 0] - 0.5 * length * np.cos(heading)
    y = front_xy[:, 1] - 0.5 * length * np.sin(heading)
    return np.stack([x, y, heading], axis=1)


@dataclass
class StepReadout:
    """What one SUMO step tells the environment."""

    missing: list[str] = field(default_factory=list)
    """Agent ids no longer in the simulation (removed or arrived by SUMO's own logic)."""
    arrived: set[str] = field(default_factory=set)
    """Agent ids SUMO reports as arrived at the end of their route."""
    sumo_collisions: list[tuple[str, str]] = field(default_factory=list)
    """(collider, victim) pairs from simulation.getCollisions() in this step."""
    background_ids: list[str] = field(default_factory=list)
    background_poses: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    """(B, 4) [x, y, heading, speed] of SUMO-driven vehicles, centre reference."""


def sumo_command(scenario: Scenario, cfg: EnvConfig, seed: int, routes_file: Path, binary: str = "sumo") -> list[str]:
    """The SUMO argv for one episode. Always deterministic (--seed, no threads, no teleports)."""
    args = [
        sumo_tool(binary),
        "--net-file", str(scenario.net_path),
        "--route-files", str(routes_file),
        "--step-length", f"{cfg.decision_dt:.3f}",
        "--seed", str(int(seed)),
        "--collision.action", cfg.collision_action,
        "--collision.check-junctions", "true",
        "--collision.mingap-factor", "0",
        "--time-to-teleport", "-1",
        "--no-step-log", "true",
        "--no-warnings", "true",
        "--end", f"{cfg.horizon * cfg.decision_dt + 10 * cfg.decision_dt:.3f}",
    ]
    if cfg.fcd_output:
        args += ["--fcd-output", str(cfg.fcd_output)]
    return args


class SumoBridge:
    """One SUMO simulation, restarted per episode (`start`), with agents placed by moveToXY."""

    def __init__(self, scenario: Scenario, cfg: EnvConfig):
        self.scenario = scenario
        self.cfg = cfg
        self._tmp = tempfile.TemporaryDirectory(prefix="sumo_svo_")
        self.routes_file = Path(self._tmp.name) / "routes.rou.xml"
        self._write_routes()
        self.api = None
        self._running = False
        self._background: set[str] = set()
        self._finalizer = weakref.finalize(self, SumoBridge._release, self._tmp)

    # ------------------------------------------------------------------ lifecycle
    def _write_routes(self) -> None:
        cfg, v = self.cfg, self.cfg.vehicle
        lines = [
            "<routes>",
            f'  <vType id="{AGENT_TYPE}" length="{v.length}" width="{v.width}" minGap="0.5" maxSpeed="{v.max_speed}" '
            f'accel="{v.max_accel}" decel="{v.max_accel}" emergencyDecel="9" sigma="0"/>',
            f'  <vType id="{BACKGROUND_TYPE}" length="{v.length}" width="{v.width}" minGap="2.0" maxSpeed="{cfg.background_speed}" '
            'carFollowModel="IDM" accel="2.0" decel="4.5" sigma="0.3" lcStrategic="1.0" lcCooperative="1.0" color="0.6,0.6,0.6"/>',
        ]
        for route in self.scenario.routes:
            lines.append(f"  <route id={quoteattr('r_' + route.id)} edges={quoteattr(' '.join(route.edges))}/>")
        if cfg.background_rate > 0:
            end = cfg.horizon * cfg.decision_dt
            for route in self.scenario.routes:
                lane_index = self.scenario.lanes[route.lanes[0]].getIndex()
                lines.append(
                    f"  <flow id={quoteattr('bg_' + route.id)} type=\"{BACKGROUND_TYPE}\" route={quoteattr('r_' + route.id)} "
                    f'begin="0" end="{end:.2f}" vehsPerHour="{cfg.background_rate}" departLane="{lane_index}" '
                    'departPos="base" departSpeed="desired"/>'
                )
        lines.append("</routes>")
        self.routes_file.write_text("\n".join(lines) + "\n")

    @staticmethod
    def libsumo_busy(me: "SumoBridge | None" = None) -> bool:
        holder = _owner() if _owner is not None else None
        return holder is not None and holder is not me and holder._running

    def _acquire(self) -> None:
        global _owner
        if self.libsumo_busy(self):
            raise SumoBusyError(
                "libsumo already runs a simulation in this process (another environment is open). libsumo holds "
                "one simulation per process and a second start would silently reset the first: close() the other "
                "environment first, run each environment in its own process (e.g. multiprocessing or Ray), or use "
                "sumo_backend='auto' / 'traci' (a SUMO subprocess over traci, slower)."
            )
        _owner = weakref.ref(self)

    @property
    def backend(self) -> str:
        """"libsumo" or "traci": decided at the first start and kept for the bridge's life."""
        if getattr(self, "_backend", None) is None:
            wanted = self.cfg.sumo_backend
            if self.cfg.gui or wanted == "traci" or (wanted == "auto" and self.libsumo_busy(self)):
                self._backend = "traci"
            else:
                self._backend = "libsumo"
        return self._backend

    def start(self, seed: int) -> None:
        """(Re)start the simulation for a new episode with SUMO seed `seed`."""
        binary = "sumo-gui" if self.cfg.gui else "sumo"
        if self.backend == "libsumo":
            import libsumo as api

            self._acquire()
        else:
            api = self.api if isinstance(self.api, TraciConnection) else TraciConnection()
        args = sumo_command(self.scenario, self.cfg, seed, self.routes_file, binary)
        if self._running:
            self.close_simulation()
        self.api = api
        extra = ["--start", "--quit-on-end"] if self.cfg.gui else []
        error, text = _run_capturing_stderr(lambda: api.start(args + extra))
        if error is not None:
            self.api = None
            raise SumoError(f"SUMO failed to start ({error}): {text.strip() or 'no message'}\ncommand: {' '.join(args)}") from None
        self._running = True
        self._background = set()

    def close_simulation(self) -> None:
        if isinstance(self.api, TraciConnection):  # also after SUMO died: free the connection and its label
            self.api.close()
            self._running = False
            return
        if self._running and self.api is not None:
            # (a traci connection object is kept for the next start; it reconnects under the same label)
            try:
                self.api.close()
            except Exception:
                pass
        self._running = False

    def close(self) -> None:
        """End the simulation and free the process's libsumo; safe to call twice. The bridge's temp
        files live until it is garbage-collected, so a later start() still works."""
        global _owner
        self.close_simulation()
        if _owner is not None and _owner() is self:
            _owner = None

    @staticmethod
    def _release(tmp: tempfile.TemporaryDirectory) -> None:
        tmp.cleanup()

    # ------------------------------------------------------------------ agents
    def add_agents(self, ids: list[str], route_index: np.ndarray, poses: np.ndarray) -> None:
        """Insert agents (centre poses (N, 4)) on their routes and place them exactly with moveToXY."""
        v = self.api.vehicle
        for vid, r in zip(ids, route_index):
            route = self.scenario.routes[int(r)]
            v.add(str(vid), "r_" + route.id, typeID=AGENT_TYPE, depart="now", departLane="best", departSpeed="0")
            v.setSpeedMode(str(vid), 0)
            v.setLaneChangeMode(str(vid), 0)
        self.move_agents(ids, poses)

    def move_agents(self, ids: list[str], poses: np.ndarray) -> None:
        """moveToXY(keepRoute=2) every listed agent to its centre pose; SUMO applies it in the next step."""
        if not np.all(np.isfinite(poses[:, :3])):
            raise SumoError(f"non-finite agent poses would be sent to SUMO: {poses[~np.isfinite(poses[:, :3]).all(1)]}")
        x, y, angle = centre_to_sumo(poses, self.cfg.vehicle.length)
        move = self.api.vehicle.moveToXY
        unknown = self.api.TraCIException
        for i, vid in enumerate(ids):
            try:
                move(vid, "", -1, float(x[i]), float(y[i]), float(angle[i]), 2)
            except unknown:
                pass  # removed behind our back: step() reports it as missing (removed_by_sumo)

    def remove_agents(self, ids: list[str]) -> None:
        """Take finished agents out of SUMO; an agent already gone is ignored."""
        for vid in ids:
            try:
                self.api.vehicle.remove(vid)
            except self.api.TraCIException:
                pass

    # ------------------------------------------------------------------ stepping
    def step(self, agent_ids: list[str]) -> StepReadout:
        """One SUMO step; then what happened to the listed agents and where the background vehicles are."""
        api = self.api
        try:
            api.simulationStep()
            present = set(api.vehicle.getIDList())
            arrived = set(api.simulation.getArrivedIDList())
            collisions = [(c.collider, c.victim) for c in api.simulation.getCollisions()]
            for vid in api.simulation.getDepartedIDList():
                if not vid.startswith(AGENT_PREFIX):
                    api.vehicle.subscribe(vid, [api.constants.VAR_POSITION, api.constants.VAR_ANGLE, api.constants.VAR_SPEED])
                    self._background.add(vid)
            results = api.vehicle.getAllSubscriptionResults()
        except api.FatalTraCIError as exc:
            self._running = False
            raise SumoError(f"the SUMO simulation died: {exc}") from None
        self._background &= present
        c = api.constants
        bg_ids, rows = [], []
        for vid in sorted(self._background):
            res = results.get(vid)
            if not res or is_missing(res[c.VAR_POSITION]):
                continue
            bg_ids.append(vid)
            rows.append((*res[c.VAR_POSITION], res[c.VAR_ANGLE], res[c.VAR_SPEED]))
        if rows:
            arr = np.asarray(rows, dtype=float)
            centre = sumo_to_centre(arr[:, :2], arr[:, 2], self.cfg.vehicle.length)
            bg = np.concatenate([centre, arr[:, 3:4]], axis=1)
        else:
            bg = np.zeros((0, 4))
        missing = [a for a in agent_ids if a not in present]
        return StepReadout(missing, arrived & set(agent_ids), collisions, bg_ids, bg)


def _run_capturing_stderr(fn):
    """Run fn() with file descriptor 2 redirected to a temp file (libsumo prints startup errors there only).

    Returns (the exception or None, the captured text); on success the text is passed on to stderr.
    """
    import sys

    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        error = None
        try:
            fn()
        except BaseException as exc:  # libsumo raises TraCIException('Process Error') and friends
            error = exc
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        tmp.seek(0)
        text = tmp.read().decode(errors="replace")
    if error is None and text.strip():
        sys.stderr.write(text)
    return error, text
