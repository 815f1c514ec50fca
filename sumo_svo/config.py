"""Configuration dataclasses: one per concern, each field with its unit and meaning.

`EnvConfig` gathers the others. Every dataclass round-trips through plain dicts (`to_dict` /
`from_dict`), so a run can write its resolved configuration as JSON next to its outputs, and
the CLI can override any field with `--set section.field=value`.
"""
from __future__ import annotations

import copy
import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import ConfigError  # noqa: F401 (re-exported: `from sumo_svo.config import ConfigError` keeps working)


@dataclass
class VehicleConfig:
    """Body, kinematic bicycle and PID settings of a learned agent (units in brackets)."""

    control: str = "pid"
    """How an action drives the bicycle model. "pid" (the paper's text, P:226): action speed in [-1, 1] ->
    a target speed in [0, max_speed], steer -> a target steering angle, both tracked by the PIDs below.
    "direct" (the authors' code, Universe `vehicle_neural.py`): speed -> an acceleration speed * max_accel
    and steer -> the steering angle steer * max_steer, applied at once with no PID, moving the authors'
    kinematic model (no slip angle, yaw rate v tan(delta) / wheelbase, explicit Euler), the speed clipped
    to [0, max_speed] (docs/paper-differences.md)."""

    length: float = 4.2
    """Body length [m] (the authors' vehicles are 4.2 m x 2.0 m)."""
    width: float = 2.0
    """Body width [m]."""
    wheelbase: float = 2.6
    """Distance between the axles [m]; the centre of gravity sits midway."""
    max_speed: float = 6.0
    """Target speed for action speed=+1 [m/s]; action -1 maps to 0 m/s ("direct": the speed limit)."""
    max_steer: float = math.pi / 4
    """Steering angle for action steer=+-1 [rad]."""
    max_accel: float = 5.0
    """Acceleration limit of the speed controller, both signs [m/s^2] ("direct": the acceleration of action speed=+1)."""
    max_steer_rate: float = math.pi
    """Physical steering rate limit [rad/s]."""
    speed_kp: float = 3.0
    """Speed PID proportional gain [1/s]: accel = kp*e + ki*int(e) + kd*de/dt."""
    speed_ki: float = 0.2
    """Speed PID integral gain [1/s^2]."""
    speed_kd: float = 0.0
    """Speed PID derivative gain [-]."""
    speed_integral_limit: float = 2.0
    """Anti-windup bound on the integral of the speed error [m]."""
    steer_kp: float = 12.0
    """Steering PID proportional gain [1/s]: steer rate = kp*(target - current) + ..."""
    steer_ki: float = 0.0
    """Steering PID integral gain [1/s^2]."""
    steer_kd: float = 0.0
    """Steering PID derivative gain [-]."""


CONTROL_MODES = ("pid", "direct")
"""VehicleConfig.control: the action mappings (see there)."""

DEFAULT_NEIGHBOUR_DISTANCE = 50.0
"""d [m] for scenarios whose scenario.toml does not set one (issue 2: d = 50 m by default)."""

SCENARIO_REWARD_KEYS = ("neighbour_distance",)
"""RewardConfig fields a scenario.toml may default in its [reward] table (fields that depend on the
traffic density of the network rather than on the method)."""


@dataclass
class RewardConfig:
    """Individual reward r_i (authors' terms) and SVO mixing over neighbours."""

    collision: float = -5.0
    """Reward added in the step an agent collides."""
    departure: float = -5.0
    """Reward added in the step an agent goes off-road, off-route or into a wrong lane (once, not per kind)."""
    speed: float = 0.07
    """Weight of clip((v - v_max/2) / (v_max/2), -1, 1), paid every step."""
    alive: float = 0.0
    """Added to r_i in every step the agent acts (0 = the authors' reward); a positive value makes
    staying in the episode worth something, whatever the traffic around."""
    neighbour_distance: float | None = None
    """d: learned agents within this Euclidean distance [m] enter the neighbour mean r^s_i. None (the
    default) takes the scenario's value, `[reward] neighbour_distance` in its scenario.toml, or
    DEFAULT_NEIGHBOUR_DISTANCE when it names none; `EnvConfig.validate` fills it in, so saved configs
    always hold a number."""
    include_self: bool = False
    """True: the agent itself belongs to the set it averages over (the paper's D = {j : |p_i - p_j| <= d}
    read literally); False: only the other agents (j != i)."""
    no_neighbour: str = "self"
    """r^s_i when no other agent is within d: "self" (r^s_i = r_i) or "zero" (r^s_i = 0)."""
    own_penalty: str = "full"
    """How the agent's own crash penalty enters R_i: "full" (paid in full whatever its SVO; the SVO mixes
    the speed terms and the neighbours' rewards) or "mixed" (weighted by cos(pi/2 phi) like the rest of
    r_i: the paper's formula as written). See reward.py for why "full" is the default. It rules copo-fixed's
    group mean the same way: "full" keeps the agent's own crash penalty out of the mean it shares with its
    neighbours; "mixed" divides it among them (the authors' form; docs/copo.md)."""


@dataclass
class EventConfig:
    """Thresholds of the per-agent outcome classification (authors' definitions)."""

    offroad_box_scale: float = 0.6
    """Off-road when the agent's box, scaled by this factor about its centre, leaves the drivable area."""
    offroute_distance: float = 6.0
    """Off-route when the lateral distance to the agent's global path exceeds this [m]."""
    wrong_lane_angle: float = math.pi / 2
    """Wrong lane when, outside junctions, the heading differs from the nearest lane centreline by more than this [rad]."""
    arrive_distance: float = 3.0
    """Arrived when the agent's centre is within this of its route's end [m]. Kept above half the body
    length, so we see the arrival before SUMO (which removes a vehicle whose front passes the route end)."""
    raster_resolution: float = 0.1
    """Cell size of the drivable-area and junction rasters used by the off-road and wrong-lane checks [m]."""


@dataclass
class ObservationConfig:
    """VectorNet element layout (counts are maxima; unused slots are zero and masked)."""

    perception_range: float = 50.0
    """Elements and vehicles farther than this from the ego [m] are not observed; also the x/y normaliser."""
    history: int = 10
    """Decision steps of each vehicle's pose history."""
    max_vehicles: int = 17
    """Vehicle elements including the ego (slot 0); the others are the nearest neighbours, nearest first."""
    max_map_elements: int = 40
    """Nearest centreline and sideline polylines."""
    max_route_elements: int = 6
    """Nearest polylines of the agent's own global path."""
    points_per_element: int = 10
    """P: points per static polyline."""
    point_spacing: float = 2.0
    """Distance between consecutive points of static polylines [m]."""


@dataclass
class EnvConfig:
    """One environment: scenario, agents, timing, SUMO options and the sub-configs."""

    scenario: str = "bottleneck"
    """Built-in scenario name (`networks/<name>/`) or the path of a scenario folder."""
    n_agents: int | None = None
    """Fixed number of agents per episode; None draws it uniformly from [min_agents, max_agents]."""
    min_agents: int = 8
    """Smallest agent count drawn when n_agents is None."""
    max_agents: int = 20
    """Largest agent count drawn when n_agents is None; also the size of PettingZoo's possible_agents."""
    svo: str = "random"
    """"random" draws phi ~ U[0, 1] per agent and episode; a number in [0, 1] gives every agent that SVO;
    "choice:a,b,..." draws each agent's phi uniformly from the listed values (e.g. "choice:0,1": egoists
    and altruists only); "normal:MU,SD" draws phi ~ N(MU, SD) clipped to [0, 1]."""
    svo_redraw: bool = False
    """True: before every decision each agent's SVO is drawn again as `svo` says (the authors' CoPO runs,
    method copo-fixed); False: one SVO per agent and episode."""
    decision_dt: float = 0.25
    """Time between decisions [s] (4 Hz, as the authors)."""
    control_dt: float = 0.025
    """Integration step of the PID + bicycle model inside a decision [s] (40 Hz)."""
    horizon: int = 100
    """Decisions per episode (100 x 0.25 s = 25 s)."""
    spawn: str = ""
    """Named spawn layout of the scenario (`[[spawn.NAME]]` in its scenario.toml; "" = the scenario's
    `[spawn] default`). `validate` fills in the name, so a saved config and CSV metadata always name it."""
    spawn_length: float | None = None
    """Density knob: every zone of the layout spans [start, start + spawn_length] m (None = its own end)."""
    spawn_spacing: float | None = None
    """Density knob: a slot every spawn_spacing m along each zone (None = the zone's own spacing)."""
    spawn_speed: tuple[float, float] = (0.0, 3.0)
    """Initial speed range [m/s], drawn uniformly per agent."""
    spawn_jitter: float = 1.0
    """Longitudinal jitter of spawn positions around their slot [m] (kept below the slot gap)."""
    background_rate: float = 0.0
    """SUMO-driven background vehicles per hour and route (0 = none)."""
    background_speed: float = 6.0
    """Maximum speed of background vehicles [m/s]."""
    collision_action: str = "warn"
    """SUMO --collision.action; only "warn" keeps collisions of moveToXY vehicles observable."""
    fcd_output: str | None = None
    """Path of a SUMO FCD XML output for replay in sumo-gui (None = off)."""
    gui: bool = False
    """Run sumo-gui through traci instead of libsumo (needs a display)."""
    sumo_backend: str = "auto"
    """"auto": libsumo (in-process, fast) unless another environment of this process holds it, then traci
    (a SUMO subprocess with its own connection label); "libsumo": refuse a second environment
    (SumoBusyError); "traci": always a subprocess."""
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    events: EventConfig = field(default_factory=EventConfig)
    observation: ObservationConfig = field(default_factory=ObservationConfig)

    def validate(self) -> "EnvConfig":
        """Raise ConfigError naming the first invalid field; else return a checked, resolved *copy* (the
        scenario's defaults filled in: reward.neighbour_distance). The caller's object is never changed."""
        self = copy.deepcopy(self)
        if self.n_agents is not None and self.n_agents < 1:
            raise ConfigError(f"n_agents={self.n_agents}: need at least 1 agent (or None to draw 8-20)")
        if not 1 <= self.min_agents <= self.max_agents:
            raise ConfigError(f"min_agents={self.min_agents}, max_agents={self.max_agents}: need 1 <= min <= max")
        if self.n_agents is not None and self.n_agents > self.max_agents:
            self.max_agents = self.n_agents
        if self.svo != "random":
            _svo_values(self.svo)  # raises ConfigError naming the forms
        if self.control_dt <= 0 or self.decision_dt <= 0:
            raise ConfigError(f"decision_dt={self.decision_dt}, control_dt={self.control_dt}: both must be > 0 [s]")
        steps = self.decision_dt / self.control_dt
        if abs(steps - round(steps)) > 1e-9:
            raise ConfigError(
                f"decision_dt={self.decision_dt} must be a positive multiple of control_dt={self.control_dt}"
            )
        if round(self.decision_dt * 1000) != self.decision_dt * 1000:
            raise ConfigError(f"decision_dt={self.decision_dt}: SUMO counts whole milliseconds")
        if self.horizon < 1:
            raise ConfigError(f"horizon={self.horizon}: need at least one decision")
        if self.vehicle.control not in CONTROL_MODES:
            raise ConfigError(f"vehicle.control={self.vehicle.control!r}: use one of {list(CONTROL_MODES)} "
                              "('pid': target speed and steering angle under PID; 'direct': acceleration and steering angle)")
        if self.sumo_backend not in ("auto", "libsumo", "traci"):
            raise ConfigError(f"sumo_backend={self.sumo_backend!r}: use 'auto', 'libsumo' or 'traci'")
        if self.collision_action != "warn":
            raise ConfigError(
                f"collision_action={self.collision_action!r}: only 'warn' is allowed. With 'teleport' SUMO misses "
                "collisions of moveToXY-controlled vehicles (eclipse-sumo/sumo#6327), 'none' skips the check "
                "altogether and 'remove' never removes remote-controlled vehicles"
            )
        if self.reward.neighbour_distance is None:
            self.reward.neighbour_distance = scenario_reward_defaults(self.scenario).get(
                "neighbour_distance", DEFAULT_NEIGHBOUR_DISTANCE)
        if not _is_distance(self.reward.neighbour_distance):
            raise ConfigError(f"reward.neighbour_distance={self.reward.neighbour_distance}: need a distance > 0 [m]")
        self.reward.neighbour_distance = float(self.reward.neighbour_distance)
        if self.reward.no_neighbour not in ("self", "zero"):
            raise ConfigError(f"reward.no_neighbour={self.reward.no_neighbour!r}: use 'self' or 'zero'")
        if self.reward.own_penalty not in ("full", "mixed"):
            raise ConfigError(f"reward.own_penalty={self.reward.own_penalty!r}: use 'full' or 'mixed'")
        if not self.vehicle.max_speed > 0 or not self.observation.perception_range > 0:
            raise ConfigError(f"vehicle.max_speed={self.vehicle.max_speed}, observation.perception_range="
                              f"{self.observation.perception_range}: both must be > 0 (they normalise the features)")
        if not self.vehicle.max_accel > 0 or not self.vehicle.max_steer > 0:
            raise ConfigError(f"vehicle.max_accel={self.vehicle.max_accel}, vehicle.max_steer={self.vehicle.max_steer}: "
                              "both must be > 0 (they scale the actions)")
        if self.observation.max_vehicles < 1 or self.observation.history < 1:
            raise ConfigError("observation.max_vehicles and observation.history must be >= 1")
        if self.observation.points_per_element < 2:
            raise ConfigError("observation.points_per_element must be >= 2")
        self.spawn = scenario_spawn_layout(self.scenario, self.spawn)
        for knob in ("spawn_length", "spawn_spacing"):
            value = getattr(self, knob)
            if value is not None and not _is_distance(value):
                raise ConfigError(f"{knob}={value}: need a distance > 0 [m] (or leave it unset for the layout's own)")
        if len(self.spawn_speed) != 2:
            raise ConfigError(f"spawn_speed={list(self.spawn_speed)}: give [low, high] in m/s")
        lo, hi = self.spawn_speed
        if not 0 <= lo <= hi <= self.vehicle.max_speed:
            raise ConfigError(f"spawn_speed={self.spawn_speed}: need 0 <= low <= high <= vehicle.max_speed")
        return _mark_validated(self)

    @property
    def substeps(self) -> int:
        """Control steps per decision."""
        return int(round(self.decision_dt / self.control_dt))

    def fixed_svo(self) -> float | None:
        """The shared SVO when `svo` is fixed, else None."""
        if self.svo == "random" or self.svo.startswith(("choice:", "normal:")):
            return None
        return float(self.svo)

    def svo_choices(self) -> tuple[float, ...] | None:
        """The listed values of `svo="choice:..."`, else None."""
        return _svo_values(self.svo) if self.svo.startswith("choice:") else None

    def draw_svo(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n,) SVOs of an episode's agents, drawn as `svo` says."""
        fixed, choices = self.fixed_svo(), self.svo_choices()
        if self.svo.startswith("normal:"):
            # By the inverse CDF of n uniforms: the same draws from `rng` as svo=random, so that the rest of an
            # episode (spawn jitter and speeds, SUMO's seed) is the seed's whatever the SVO distribution, and a
            # method evaluated under its own normal (copo-fixed) stays paired with the others.
            from statistics import NormalDist

            mu, sd = _svo_values(self.svo)
            u = np.clip(rng.uniform(0.0, 1.0, n), 1e-12, 1.0 - 1e-12)
            inv = NormalDist(mu, sd).inv_cdf if sd > 0 else (lambda _: mu)
            return np.clip(np.array([inv(float(x)) for x in u]), 0.0, 1.0)
        if fixed is not None:
            return np.full(n, fixed)
        if choices is not None:
            return np.asarray(choices)[rng.integers(0, len(choices), n)]
        return rng.uniform(0.0, 1.0, n)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "EnvConfig":
        return _from_dict(cls, data)

    @classmethod
    def from_saved(cls, data: dict[str, Any]) -> "EnvConfig":
        """An environment config as saved by a run, a dataset or a CSV's metadata, with the meaning it had:
        one saved before named spawn layouts meant the layout of that time (LEGACY_SPAWN), not today's
        default."""
        return _from_dict(cls, legacy_env_dict(data))

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)


def _is_distance(value: Any) -> bool:
    """A number > 0 (bools, strings and NaN are not)."""
    return not isinstance(value, bool) and isinstance(value, (int, float)) and value > 0


def scenario_reward_defaults(scenario: str) -> dict[str, Any]:
    """The [reward] table of a scenario's scenario.toml (only SCENARIO_REWARD_KEYS; checked here)."""
    from .networks import read_scenario_toml, scenario_dir

    folder = scenario_dir(scenario)
    table = read_scenario_toml(folder).get("reward", {})
    if not isinstance(table, dict):
        raise ConfigError(f"{folder / 'scenario.toml'}: 'reward' must be a table ([reward])")
    unknown = sorted(set(table) - set(SCENARIO_REWARD_KEYS))
    if unknown:
        raise ConfigError(
            f"{folder / 'scenario.toml'}: [reward] may set only {', '.join(SCENARIO_REWARD_KEYS)}, not "
            f"{', '.join(unknown)}; set method-level reward terms with --set env.reward.FIELD=VALUE")
    d = table.get("neighbour_distance")
    if d is not None and not _is_distance(d):
        raise ConfigError(f"{folder / 'scenario.toml'}: [reward] neighbour_distance = {d!r}: need a number > 0 [m]")
    return {k: float(v) for k, v in table.items()}


LEGACY_SPAWN = {"bottleneck": "sparse", "merge": "sparse"}
"""The layout every run of a built-in scenario used before named layouts existed (configs saved without
`env.spawn`); another scenario's old config means its scenario.toml default."""


def legacy_spawn_layout(scenario: str) -> str:
    return LEGACY_SPAWN.get(str(scenario), "")


def legacy_env_dict(env: dict[str, Any]) -> dict[str, Any]:
    """A saved EnvConfig dict with the fields added since filled as they were meant then (spawn)."""
    if "spawn" in env:
        return env
    return {**env, "spawn": legacy_spawn_layout(env.get("scenario", "bottleneck"))}


def scenario_spawn_layout(scenario: str, name: str = "") -> str:
    """The spawn layout `name` resolved against the scenario's scenario.toml ("" = its default)."""
    from .networks import scenario_dir, spawn_layouts

    default, layouts = spawn_layouts(scenario_dir(scenario))  # ScenarioError names a missing or bad scenario
    name = name or default
    if name not in layouts:
        raise ConfigError(f"spawn={name!r}: scenario {scenario!r} has the spawn layouts {sorted(layouts)} "
                          f"(default {default!r}); pick one with --set env.spawn=NAME")
    return name


def _fingerprint(cfg: Any) -> str:
    return json.dumps(dataclasses.asdict(cfg), sort_keys=True, default=str)


def _mark_validated(cfg: Any) -> Any:
    """Remember that `cfg`, as it is now, passed validate() (not a field: it never reaches a saved config)."""
    cfg._validated_as = _fingerprint(cfg)
    return cfg


def validated(cfg: Any) -> Any:
    """`cfg` itself when it passed validate() and has not changed since (a command validates its config
    once and hands it down; the environment and the trainer then do not read scenario.toml again), else
    `cfg.validate()`."""
    if getattr(cfg, "_validated_as", None) == _fingerprint(cfg):
        return cfg
    return cfg.validate()


def _from_dict(cls: type, data: dict[str, Any]) -> Any:
    """Build dataclass `cls` from a (possibly partial) nested dict; unknown keys are errors."""
    names = {f.name: f for f in dataclasses.fields(cls)}
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        if key not in names:
            raise ConfigError(f"{cls.__name__} has no field {key!r}; known fields: {', '.join(sorted(names))}")
        default = getattr(cls(), key)
        if dataclasses.is_dataclass(default) and isinstance(value, dict):
            kwargs[key] = _from_dict(type(default), value)
        elif isinstance(default, tuple) and isinstance(value, list):
            kwargs[key] = tuple(value)
        else:
            kwargs[key] = value
    return cls(**kwargs)


def apply_overrides(config: Any, overrides: list[str]) -> Any:
    """Apply `section.field=value` strings to `config` (value parsed as JSON when it parses, else a
    string), each checked against its field's declared type. The one path by which options change a
    configuration (`--set` on the command line, keyword options of the environments)."""
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"override {item!r}: expected the form section.field=value, e.g. reward.speed=0.1")
        path, raw = item.split("=", 1)
        try:
            value = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        target = config
        parts = path.split(".")
        for depth, part in enumerate(parts[:-1]):
            if not _is_section(getattr(target, part, None)):
                raise _unknown_key(item, config, target, parts, depth, "section")
            target = getattr(target, part)
        fields = {f.name: f for f in dataclasses.fields(target)} if dataclasses.is_dataclass(target) else {}
        if parts[-1] not in fields:
            raise _unknown_key(item, config, target, parts, len(parts) - 1, "field")
        declared = str(fields[parts[-1]].type)
        if declared.replace(" ", "").split("|")[0] == "str" and not isinstance(value, str) and value is not None:
            value = raw  # a string field takes the text as typed (--set svo=0.3)
        setattr(target, parts[-1], _typed(item, path, declared, value))
    return config


def _is_section(obj: Any) -> bool:
    return dataclasses.is_dataclass(obj) and not isinstance(obj, type)


def _has_key(config: Any, parts: list[str]) -> bool:
    """Whether the dotted key `parts` names a field of `config` (through its sections)."""
    for part in parts[:-1]:
        config = getattr(config, part, None)
        if not _is_section(config):
            return False
    return _is_section(config) and parts[-1] in {f.name for f in dataclasses.fields(config)}


def _unknown_key(item: str, config: Any, target: Any, parts: list[str], depth: int, what: str) -> ConfigError:
    """The error for a key whose part `depth` names nothing in `target`: where the key does exist (under
    `env.` of a training config, or without `env.` in an environment config), else the nearest name."""
    import difflib

    head = f"override {item!r}: no {what} {parts[depth]!r} in {type(target).__name__}"
    value = item.split("=", 1)[1]
    if _is_section(getattr(config, "env", None)) and _has_key(config.env, parts):
        return ConfigError(f"{head}; environment settings sit under env. here: --set env.{'.'.join(parts)}={value}")
    if parts[0] == "env" and len(parts) > 1 and _has_key(config, parts[1:]):
        return ConfigError(f"{head}; this command takes environment settings without the env. prefix: "
                           f"--set {'.'.join(parts[1:])}={value}")
    names = [f.name for f in dataclasses.fields(target)] if _is_section(target) else []
    close = difflib.get_close_matches(parts[depth], names, n=1, cutoff=0.6)
    if close:
        return ConfigError(f"{head}; did you mean {'.'.join([*parts[:depth], close[0]])}?")
    return ConfigError(f"{head}; its fields: {', '.join(names)}" if names else head)


def _typed(item: str, path: str, declared: str, value: Any) -> Any:
    """`value` as the declared field type ('int', 'float | None', 'tuple[float, float]', ...), or a ConfigError."""
    t = declared.replace(" ", "")
    optional = "|None" in t or t.startswith("None|")
    base = t.replace("|None", "").replace("None|", "")
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if value is None and optional:
        return None
    if base == "bool" and isinstance(value, bool):
        return value
    if base == "int" and isinstance(value, int) and not isinstance(value, bool):
        return value
    if base == "float" and number:
        return float(value)
    if base == "str" and isinstance(value, str):
        return value
    if base.startswith("tuple") and isinstance(value, (list, tuple)) and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return tuple(float(v) for v in value)
    kinds = {"int": "an int", "float": "a float", "str": "a string", "bool": "a bool (true or false)"}
    kind = kinds.get(base, "a tuple (a JSON list, e.g. [0, 3])" if base.startswith("tuple") else f"a {base} section")
    raise ConfigError(f"override {item!r}: {path} is {kind}{' or null' if optional else ''}, got {value!r}")


@dataclass
class ModelConfig:
    """Decision-policy network sizes (the paper's by default) and the speed/architecture options."""

    d_vehicle: int = 128
    """Vehicle element feature from the DeepSet [paper: 128]."""
    d_svo: int = 32
    """SVO projection concatenated to each vehicle feature [paper: 32]; tokens are d_vehicle + d_svo wide."""
    point_hidden: int = 64
    """Width of the per-point MLP phi inside each DeepSet."""
    heads: int = 4
    """Attention heads (d_vehicle + d_svo must be divisible by it)."""
    head_hidden: int = 256
    """Hidden width of the actor and Q heads."""
    static_encoding: str = "per_network"
    """"per_network": each map polyline encoded once per forward in its own frame + an ego-relative pose
    embedding (fast); "per_sample": every agent's polylines in its own frame, as the paper."""
    shared_encoder: bool = True
    """True: one encoder trained by the critic, read detached by the actor (fast); False: the actor and
    each critic own an encoder, as the paper."""
    use_map: bool = True
    """False = the "without map" ablation: static polylines are not attended to."""
    attention: bool = True
    """False = the "without attention" ablation: a masked mean of the tokens replaces the attention."""

    def validate(self) -> "ModelConfig":
        if self.static_encoding not in ("per_network", "per_sample"):
            raise ConfigError(f"model.static_encoding={self.static_encoding!r}: use 'per_network' or 'per_sample'")
        if (self.d_vehicle + self.d_svo) % self.heads:
            raise ConfigError(f"model: d_vehicle + d_svo = {self.d_vehicle + self.d_svo} is not divisible by heads={self.heads}")
        return self

    @classmethod
    def preset(cls, name: str) -> "ModelConfig":
        """"paper": the paper's sizes and layout (per-sample static encoding, separate encoders);
        "paper-fast": the paper's sizes, per-network static encoding and a shared encoder;
        "small": 64-wide tokens (48 + 16), phi width 32, heads of 128, per-network + shared: the
        training default on 2 CPU cores (see docs/RESULTS.md, "Training speed")."""
        presets = {
            "paper": cls(static_encoding="per_sample", shared_encoder=False),
            "paper-fast": cls(),
            "small": cls(d_vehicle=48, d_svo=16, point_hidden=32, head_hidden=128),
        }
        if name not in presets:
            raise ConfigError(f"model preset {name!r}: use one of {', '.join(presets)}")
        return presets[name]


RECOGNITION_VARIANTS = ("full", "wo-map", "wo-attention")


@dataclass
class RecognitionModelConfig:
    """Recognition network sizes (the paper's by default) and its variant (nn/recognition.py)."""

    variant: str = "full"
    """"full"; "wo-map" (keys/values: ego, vehicles and the own route only); "wo-attention" (a per-neighbour
    MLP on its own trajectory)."""
    d_token: int = 160
    """Token width [paper: 160]."""
    point_hidden: int = 64
    """Width of the per-point MLP inside each DeepSet."""
    heads: int = 4
    """Attention heads [paper: 4]; d_token must be divisible by it."""
    decoder_hidden: int = 256
    """Hidden width of the decoder MLP (and of the wo-attention trajectory MLP)."""

    def validate(self) -> "RecognitionModelConfig":
        if self.variant not in RECOGNITION_VARIANTS:
            raise ConfigError(f"recognition variant {self.variant!r}: use one of {', '.join(RECOGNITION_VARIANTS)}")
        if self.d_token % self.heads:
            raise ConfigError(f"recognition model: d_token={self.d_token} is not divisible by heads={self.heads}")
        return self

    @classmethod
    def preset(cls, name: str, variant: str = "full") -> "RecognitionModelConfig":
        """"paper": tokens of 160, 4 heads; "small": tokens of 64, phi width 32, decoder 128 (2-core budget)."""
        presets = {"paper": cls(variant=variant),
                   "small": cls(variant=variant, d_token=64, point_hidden=32, decoder_hidden=128)}
        if name not in presets:
            raise ConfigError(f"recognition model preset {name!r}: use one of {', '.join(presets)}")
        return presets[name].validate()


@dataclass
class RecognitionTrainConfig:
    """Training of the recognition network on a collected dataset (recognition/train.py)."""

    model: RecognitionModelConfig = field(default_factory=lambda: RecognitionModelConfig.preset("small"))
    lr: float = 3e-4
    """Adam learning rate [authors: 3e-4]."""
    batch_size: int = 128
    """Samples (agents x decisions) per update [authors: 128]."""
    updates: int = 150_000
    """Budget in updates [authors: about 150,000]."""
    eval_every: int = 2_000
    """Updates between validation passes (an 'epoch' of the CSV) and checkpoints."""
    patience: int = 8
    """Stop after this many validation passes without a new best validation error."""
    val_fraction: float = 0.1
    """Share of the dataset's episodes held out for validation (split by episode, never by step)."""
    seed: int = 0
    threads: int = 1
    """torch intra-op threads (0 = torch's default)."""
    device: str = "cpu"

    def validate(self) -> "RecognitionTrainConfig":
        self.model.validate()
        if not 0.0 < self.val_fraction < 1.0:
            raise ConfigError(f"val_fraction={self.val_fraction}: need a share in (0, 1)")
        for name in ("batch_size", "updates", "eval_every", "patience"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name}={getattr(self, name)}: need at least 1")
        return self

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "RecognitionTrainConfig":
        return _from_dict(cls, data)


@dataclass
class SACConfig:
    """Soft actor-critic with one set of parameters shared by all agents (independent learners)."""

    gamma: float = 0.99
    """Discount per decision (0.25 s)."""
    tau: float = 0.005
    """Polyak rate of the target critics."""
    lr: float = 3e-4
    """Adam learning rate of actor, critics and temperature."""
    batch_size: int = 256
    """Agent-transitions per update."""
    buffer_size: int = 1_000_000
    """Replay capacity in agent-transitions (about 3 KB each, see rl/buffer.py)."""
    learning_starts: int = 5000
    """Agent-transitions collected with uniform random actions before the first update."""
    updates_per_step: int = 1
    """Gradient updates per environment decision (all agents' transitions of that decision)."""
    target_entropy: float | None = None
    """Entropy target of the automatic temperature; None = -action_dim."""
    update_every: int = 1
    """Decisions between update rounds (each of `updates_per_step` updates): 2 halves the update-to-data
    ratio and the update time."""
    alpha_min: float = 0.0
    """Floor on the entropy temperature (0 = none): keeps exploration from collapsing late in training."""
    init_alpha: float = 0.1
    """Initial temperature."""
    grad_clip: float = 10.0
    """Gradient-norm clip of each optimiser step (0 = off)."""


@dataclass
class CoPOConfig:
    """CoPO's coordination factor (LCF) and its global-coordination update (rl/copo.py, docs/copo.md)."""

    lcf_lr: float = 1e-4
    """Adam learning rate of the LCF distribution's parameters (the original's)."""
    lcf_update_every: int = 10
    """SAC updates per LCF step, whose meta-gradients it averages. Adam moves p0 by about lr per step whatever
    the gradient's size, so a 100k-update run takes 10^4 steps and p0 can travel about 1 (mu up to
    tanh(1) = 0.76): the order of the original, which takes 5 passes of minibatch steps over each PPO
    iteration's batch (`svo_num_iters`, several thousand iterations). At 100 (before 2026-12-17) mu could not
    leave +-0.1 in a run; at 1 it could travel 10 on any consistent signal, however weak."""
    lcf_init_mu: float = 0.0
    """Initial mean of the LCF distribution, in (-1, 1) (mu = tanh(p0); the original starts at 0, selfish)."""
    lcf_init_sigma: float = 0.1
    """Initial standard deviation, in [0.001, 1] (sigma = exp(clip(p1, -7, 0)); the original's 0.1)."""


@dataclass
class TrainConfig:
    """A training run: environment, method, model, SAC, budget and bookkeeping."""

    env: EnvConfig = field(default_factory=EnvConfig)
    model: ModelConfig = field(default_factory=lambda: ModelConfig.preset("small"))
    sac: SACConfig = field(default_factory=SACConfig)
    copo: CoPOConfig = field(default_factory=CoPOConfig)
    """Read by the copo method's learner only."""
    method: str = "truesvo"
    """A registered method (sumo_svo.methods.METHODS): "truesvo" (SVO-mixed rewards, its own and its
    neighbours' true SVOs as inputs), "ownsvo" (the same reward, only its own SVO) or "macad" (selfish,
    no SVO inputs)."""
    seed: int = 0
    """Seeds torch, the action sampler and the training episodes (episode k uses seed + k)."""
    total_steps: int = 100_000
    """Budget in environment decisions (each moves all live agents)."""
    eval_every: int = 10_000
    """Decisions between deterministic evaluations (0 = only at the end)."""
    eval_episodes: int = 50
    """Episodes per evaluation, on fixed seeds 10^6 + k, at eval_agents agents (best.pt is selected on
    them: 20-episode evaluations swung by 30 points between neighbouring checkpoints)."""
    eval_agents: int = 20
    best_min_speed: float = 40.0
    """best.pt is the evaluation with the highest success among those whose mean speed (% of
    vehicle.max_speed) is at least this; while none is, the highest success of all. On success alone a
    policy that barely moves wins: nothing crashes in 25 s at 16 % speed (86.9 % success at 10k
    decisions on the bottleneck, seed 1). 40 changes none of the seed-0 default selections."""
    checkpoint_every: int = 10_000
    """Decisions between checkpoints (written at the end of the episode that crosses the boundary)."""
    save_buffer: bool = True
    """Save the replay memory with each checkpoint (to <out>/buffer/), so a resumed run continues exactly."""
    device: str = "cpu"
    """"cpu", "cuda", "cuda:N" or "auto" (cuda when available)."""
    threads: int = 0
    """torch intra-op threads (0 = torch's default)."""
    tensorboard: bool = False
    """Also log scalars to <out>/tb (needs the tensorboard package)."""

    def validate(self) -> "TrainConfig":
        """A checked, resolved copy (see EnvConfig.validate); the caller's object is never changed. The
        method name is checked by the registry (`methods.get_method`), where the methods are."""
        self = copy.deepcopy(self)
        self.env = self.env.validate()
        self.model.validate()
        if self.sac.update_every < 1 or self.sac.alpha_min < 0:
            raise ConfigError(f"sac.update_every={self.sac.update_every} must be >= 1 and sac.alpha_min={self.sac.alpha_min} >= 0")
        if self.sac.batch_size < 1 or self.sac.buffer_size < self.sac.batch_size:
            raise ConfigError("sac.buffer_size must be >= sac.batch_size >= 1")
        c = self.copo
        if not (c.lcf_lr > 0 and c.lcf_update_every >= 1 and -1.0 < c.lcf_init_mu < 1.0 and 1e-3 <= c.lcf_init_sigma <= 1.0):
            raise ConfigError(f"copo: need lcf_lr > 0 (got {c.lcf_lr}), lcf_update_every >= 1 (got {c.lcf_update_every}), "
                              f"lcf_init_mu in (-1, 1) (got {c.lcf_init_mu}) and lcf_init_sigma in [0.001, 1] "
                              f"(got {c.lcf_init_sigma})")
        if not 0.0 <= self.best_min_speed <= 100.0:
            raise ConfigError(f"best_min_speed={self.best_min_speed}: a mean speed in % of max_speed, in [0, 100]")
        if self.total_steps < 1:
            raise ConfigError(f"total_steps={self.total_steps}: need at least 1")
        return _mark_validated(self)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "TrainConfig":
        return _from_dict(cls, data)

    @classmethod
    def from_saved(cls, data: dict[str, Any]) -> "TrainConfig":
        """A run's saved (complete) config, with the meaning it had when saved: options added since
        take the value that reproduces the old behaviour (`env.reward.own_penalty` -> "mixed",
        `best_min_speed` -> 0)."""
        if "best_min_speed" not in data:  # selected on success alone
            data = {**data, "best_min_speed": 0.0}
        reward = data.get("env", {}).get("reward")
        if isinstance(reward, dict) and "own_penalty" not in reward:
            data = {**data, "env": {**data["env"], "reward": {**reward, "own_penalty": "mixed"}}}
        if isinstance(data.get("env"), dict):
            data = {**data, "env": legacy_env_dict(data["env"])}
        return _from_dict(cls, data)


def _svo_values(spec: str) -> tuple[float, ...]:
    """EnvConfig.svo other than "random": a number, "choice:a,b,..." (each in [0, 1]) or "normal:MU,SD"."""
    forms = "use 'random', a number in [0, 1], 'choice:a,b,...' with values in [0, 1], or 'normal:MU,SD'"
    if spec.startswith("normal:"):
        try:
            mu, sd = (float(v) for v in spec[len("normal:"):].split(","))
        except ValueError:
            raise ConfigError(f"svo={spec!r}: {forms}") from None
        if not (0.0 <= mu <= 1.0 and 0.0 <= sd):
            raise ConfigError(f"svo={spec!r}: need MU in [0, 1] and SD >= 0")
        return mu, sd
    body = spec[len("choice:"):] if spec.startswith("choice:") else spec
    try:
        values = tuple(float(v) for v in body.split(","))
    except ValueError:
        raise ConfigError(f"svo={spec!r}: {forms}") from None
    if not values or (len(values) > 1 and not spec.startswith("choice:")):
        raise ConfigError(f"svo={spec!r}: {forms}")
    if not all(0.0 <= v <= 1.0 for v in values):
        raise ConfigError(f"svo={spec!r}: every SVO must lie in [0, 1]")
    return values
