"""The environment: `SVOEnv`, a batched core over all agents (for trainers), and `SVOParallelEnv`,
the PettingZoo ParallelEnv view of it (dicts keyed by agent id).

One step (decision_dt = 0.25 s): actions (N, 2) -> PID + bicycle model integrated at control_dt in
numpy -> one moveToXY per live agent -> one SUMO step (background traffic reacts) -> outcomes ->
rewards (SVO-mixed) -> observations. SUMO is stepped once per decision because only the agents'
sub-step motion needs 40 Hz, and that is ours; see README "Timing".
"""
from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from . import dynamics as dyn
from .config import ConfigError, EnvConfig, validated
from .events import CRASH_KINDS, Outcome, classify
from .features import FeatureBuilder, VehicleHistory
from .reward import individual_reward, neighbour_mask, svo_mix, team_terms
from .errors import ScenarioError
from .scenario import load_scenario
from .sim import AGENT_PREFIX, SumoBridge

RESET_OPTIONS = ("svo", "n_agents")
"""The keys of SVOEnv.reset(options=...)."""

EVENT_KINDS = CRASH_KINDS + ("arrived", "removed_by_sumo")
"""Per-agent termination events; "removed_by_sumo" = SUMO dropped the agent (never silently)."""


class EnvFinishedError(RuntimeError):
    """step() was called on an episode that has ended; call reset()."""


class ActionError(ValueError):
    """Actions of the wrong shape, or containing NaN/inf."""


@dataclass
class StepResult:
    """Arrays over all N agents of the episode; rows of agents that were not active are zero/False."""

    obs: dict[str, np.ndarray]
    reward: np.ndarray  # (N,) SVO-mixed R_i
    terminated: np.ndarray  # (N,) bool
    truncated: np.ndarray  # (N,) bool
    active: np.ndarray  # (N,) bool: agents that acted in this step (the rows that mean something)
    info: dict


class SVOEnv:
    """Batched multi-agent environment. All per-agent quantities are arrays over the episode's N agents."""

    metadata = {"name": "sumo_svo_v0"}

    def __init__(self, config: EnvConfig | None = None, **overrides):
        fields = {f.name for f in dataclasses.fields(EnvConfig)}
        unknown = sorted(set(overrides) - fields)
        if unknown:
            raise ConfigError(f"unknown environment option(s) {unknown}; see sumo_svo.config.EnvConfig")
        # One override path: keyword options replace fields of a copy; the caller's config is never changed.
        if config is not None and not overrides:
            self.cfg = cfg = copy.deepcopy(validated(config))  # validated once per command, never the caller's object
        else:
            self.cfg = cfg = dataclasses.replace(config or EnvConfig(), **overrides).validate()
        self.scenario = load_scenario(cfg.scenario, cfg.events, cfg.observation)
        try:
            self.slots = self.scenario.spawn_slots(cfg.spawn, cfg.spawn_length, cfg.spawn_spacing)
        except ScenarioError as exc:
            raise ConfigError(str(exc)) from None
        most = cfg.n_agents if cfg.n_agents is not None else cfg.max_agents
        if most > self.slots.capacity:
            raise ConfigError(
                f"{most} agents requested but spawn layout {cfg.spawn!r} of scenario {self.scenario.name!r} "
                f"(spawn_length={cfg.spawn_length}, spawn_spacing={cfg.spawn_spacing}) holds {self.slots.capacity}; "
                f"ask for at most {self.slots.capacity} agents, a longer env.spawn_length, a smaller env.spawn_spacing "
                "or another layout (env.spawn)"
            )
        # Two agents jittered towards each other must not start overlapping.
        need = cfg.vehicle.length + 2 * cfg.spawn_jitter
        if self.slots.min_gap() < need - 1e-6:
            raise ConfigError(
                f"spawn layout {cfg.spawn!r} puts slots {self.slots.min_gap():.2f} m apart; agents of length "
                f"{cfg.vehicle.length} m jittered by +-{cfg.spawn_jitter} m need {need:.2f} m: raise env.spawn_spacing "
                "or lower env.spawn_jitter"
            )
        self.features = FeatureBuilder(self.scenario, cfg.observation, cfg.vehicle)
        self.observation_space = self.features.space
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.bridge = SumoBridge(self.scenario, cfg)
        self.np_random, _ = seeding.np_random(None)
        self._done = True
        self._started = False
        self.n = 0

    # ------------------------------------------------------------------ pickling
    def __getstate__(self) -> dict:
        """Only the configuration travels: SUMO, sumolib and the episode are rebuilt in the receiving
        process (an unpickled environment must be reset before it steps)."""
        return {"config": self.cfg.to_dict()}

    def __setstate__(self, state: dict) -> None:
        self.__init__(EnvConfig.from_dict(state["config"]))

    # ------------------------------------------------------------------ episode set-up
    def reset(self, seed: int | None = None, n_agents: int | None = None,
              options: dict | None = None) -> tuple[dict[str, np.ndarray], dict]:
        """Start an episode: draw the agent count (unless `n_agents` overrides the config for this
        episode), spawn slots, routes and SVOs, restart SUMO.

        `options` (PettingZoo's convention): {"svo": (n,) values in [0, 1]} gives the episode's SVOs (a
        method may hand its agents' coefficients this way); the agent count is then n. Everything else is
        drawn as without it: the same seed and agent count give the same spawns, routes and SUMO seed
        whatever SVOs are given. {"n_agents": n} is the same as the argument."""
        given_svo, n_agents = self._reset_options(options, n_agents)
        self._done = True  # until the new episode has started (a failed start leaves no half episode)
        if seed is not None:
            self.np_random, _ = seeding.np_random(seed)
        cfg, sc, rng = self.cfg, self.slots, self.np_random
        if n_agents is not None and not 1 <= n_agents <= sc.capacity:
            raise ConfigError(f"n_agents={n_agents}: spawn layout {cfg.spawn!r} of {self.scenario.name!r} holds 1..{sc.capacity} agents")
        if n_agents is None:
            n_agents = cfg.n_agents
        n = n_agents if n_agents is not None else int(rng.integers(cfg.min_agents, cfg.max_agents + 1))
        slots = rng.choice(sc.capacity, size=n, replace=False)
        route_index = np.array([sc.routes[s][int(rng.integers(len(sc.routes[s])))] for s in slots])
        svo = cfg.draw_svo(rng, n)  # drawn even when given, so that the rest of the episode stays the seed's
        if given_svo is not None:
            svo = given_svo
        heading = sc.heading[slots]
        shift = rng.uniform(-cfg.spawn_jitter, cfg.spawn_jitter, n)
        xy = sc.xy[slots] + shift[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=1)
        speed = rng.uniform(cfg.spawn_speed[0], cfg.spawn_speed[1], n)
        sumo_seed = int(rng.integers(0, 2**31 - 1))
        poses = np.concatenate([xy, heading[:, None], speed[:, None]], axis=1)

        self.n = n
        self.agent_ids = [f"{AGENT_PREFIX}{i}" for i in range(n)]
        self._index = {a: i for i, a in enumerate(self.agent_ids)}
        self.route_index = route_index
        self.svo = svo
        self.sumo_seed = sumo_seed
        self.t = 0
        self.active = np.ones(n, dtype=bool)
        self.dynamics = dyn.AgentDynamics(poses, cfg.vehicle)
        self.history = VehicleHistory(n, cfg.observation.history)
        self.history.push(poses, self.active, [], np.zeros((0, 4)))
        self.background_ids: list[str] = []
        self.background_poses = np.zeros((0, 4))
        self._events = {k: np.full(n, -1, dtype=np.int64) for k in EVENT_KINDS}  # step of each event, -1 = never
        self._speed_sum = np.zeros(n)
        self._steps_alive = np.zeros(n, dtype=np.int64)
        self._return = np.zeros(n)

        self.bridge.start(sumo_seed)
        self.bridge.add_agents(self.agent_ids, route_index, poses)
        self._done = False
        self._started = True
        obs, neighbours = self.features.build(self.history, self.active, svo, route_index)
        self.neighbour_index = neighbours
        self.obs = obs
        info = {"svo": svo.copy(), "route_index": route_index.copy(), "neighbour_index": neighbours, "sumo_seed": sumo_seed}
        return obs, info

    @staticmethod
    def _reset_options(options: dict | None, n_agents: int | None) -> tuple[np.ndarray | None, int | None]:
        """(the given SVOs or None, the episode's agent count or None) from reset's options."""
        if not options:
            return None, n_agents
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ConfigError(f"reset(options=...): unknown key(s) {unknown}; accepted: 'svo' ((n,) SVOs in [0, 1]), 'n_agents'")
        if "n_agents" in options:
            if n_agents is not None and n_agents != options["n_agents"]:
                raise ConfigError(f"reset: n_agents={n_agents} and options['n_agents']={options['n_agents']} disagree")
            n_agents = int(options["n_agents"])
        if options.get("svo") is None:
            return None, n_agents
        svo = np.asarray(options["svo"], dtype=np.float64).reshape(-1)
        if not len(svo) or not np.all(np.isfinite(svo)) or svo.min() < 0.0 or svo.max() > 1.0:
            raise ConfigError(f"reset(options={{'svo': ...}}): need one finite SVO in [0, 1] per agent, got {svo.tolist()}")
        if n_agents is not None and n_agents != len(svo):
            raise ConfigError(f"reset: {len(svo)} SVOs given for n_agents={n_agents}; give one per agent")
        return svo, len(svo)

    # ------------------------------------------------------------------ stepping
    def _check_actions(self, actions: np.ndarray) -> np.ndarray:
        actions = np.asarray(actions, dtype=np.float64)
        if actions.shape != (self.n, 2):
            raise ActionError(
                f"actions have shape {actions.shape}, expected ({self.n}, 2): one [speed, steer] row per agent of the "
                "episode (rows of finished agents are ignored)"
            )
        bad = ~np.isfinite(actions).all(axis=1) & self.active
        if bad.any():
            names = [self.agent_ids[i] for i in np.flatnonzero(bad)]
            raise ActionError(f"actions contain NaN or inf for {names}; out-of-range values are clipped to [-1, 1], non-finite ones are refused")
        return np.where(np.isfinite(actions), actions, 0.0)

    def step(self, actions: np.ndarray) -> StepResult:
        """Advance one decision for all active agents. actions: (N, 2) in [-1, 1] (clipped), rows of inactive agents ignored.

        After the episode has ended, step() changes nothing and returns a result with no active agent (as
        PettingZoo's own environments return empty dicts); before the first reset() (or after close()) it
        raises EnvFinishedError."""
        if self._done:
            if not self._started:
                raise EnvFinishedError("the episode never started (or the environment was closed): call reset() before step()")
            return self._empty_result()
        cfg = self.cfg
        actions = self._check_actions(actions)
        acting = self.active.copy()
        ids = [self.agent_ids[i] for i in np.flatnonzero(acting)]

        target_speed, target_steer = dyn.action_to_targets(actions, cfg.vehicle)
        self.dynamics.step(target_speed, target_steer, cfg.control_dt, cfg.substeps, acting)
        poses = self.dynamics.poses
        self.bridge.move_agents(ids, poses[acting])
        readout = self.bridge.step(ids)
        self.t += 1
        self.background_ids, self.background_poses = readout.background_ids, readout.background_poses

        index = self._index
        removed = np.zeros(self.n, dtype=bool)
        sumo_arrived = np.zeros(self.n, dtype=bool)
        for vid in readout.missing:
            (sumo_arrived if vid in readout.arrived else removed)[index[vid]] = True
        sumo_pairs = np.zeros(self.n, dtype=bool)
        for a, b in readout.sumo_collisions:
            for me, other in ((a, b), (b, a)):
                if me in index and not other.startswith(AGENT_PREFIX):
                    sumo_pairs[index[me]] = True

        outcome = classify(self.scenario, poses, self.route_index, acting, self.background_poses, cfg.vehicle, cfg.events, sumo_pairs)
        outcome.arrived |= sumo_arrived & ~outcome.crash
        removed &= ~(outcome.crash | outcome.arrived)

        speed = poses[:, 3]
        parts = individual_reward(outcome, speed, cfg.reward, cfg.vehicle)
        nbr = neighbour_mask(poses[:, :2], acting, cfg.reward.neighbour_distance)
        own = parts["collision"] + parts["departure"] if cfg.reward.own_penalty == "full" else None
        reward, r_s = svo_mix(parts["total"], self.svo, nbr, cfg.reward.no_neighbour, own, cfg.reward.include_self)
        reward = np.where(acting, reward, 0.0)
        team = team_terms(parts["total"], nbr, acting, own)  # copo-fixed's group mean and CoPO's global mean

        terminated = (outcome.crash | outcome.arrived | removed) & acting
        truncated = acting & ~terminated & (self.t >= cfg.horizon)
        self._record(outcome, removed, speed, acting, reward)

        finished = [self.agent_ids[i] for i in np.flatnonzero(terminated & ~removed & ~sumo_arrived)]
        self.bridge.remove_agents(finished)
        self.active = acting & ~terminated & ~truncated
        self._done = not self.active.any()

        self.history.push(poses, acting & ~removed, self.background_ids, self.background_poses)
        if cfg.svo_redraw:  # the next decision is taken under freshly drawn SVOs (the rewards above used the old)
            self.svo = cfg.draw_svo(self.np_random, self.n)
        obs, neighbours = self.features.build(self.history, acting, self.svo, self.route_index)
        self.neighbour_index = neighbours
        self.obs = obs  # the latest observation, for policies that are called with the env
        info = {
            "events": {k: getattr(outcome, k) & acting for k in CRASH_KINDS + ("arrived",)} | {"removed_by_sumo": removed},
            "reward_terms": {k: np.where(acting, v, 0.0) for k, v in parts.items()}
                            | {"neighbour_mean": np.where(acting, r_s, 0.0)} | team,
            "neighbour_index": neighbours,
            "progress": outcome.progress,
            "t": self.t,
        }
        return StepResult(obs, reward, terminated, truncated, acting, info)

    def _empty_result(self) -> StepResult:
        n = self.n
        none = np.zeros(n, dtype=bool)
        info = {"events": {k: none.copy() for k in EVENT_KINDS},
                "reward_terms": {k: np.zeros(n) for k in ("collision", "departure", "speed", "alive", "total", "neighbour_mean",
                                                          "group_mean", "global_mean")},
                "neighbour_index": self.neighbour_index, "progress": np.zeros(n), "t": self.t}
        return StepResult(self.obs, np.zeros(n), none.copy(), none.copy(), none.copy(), info)

    def _record(self, outcome: Outcome, removed: np.ndarray, speed: np.ndarray, acting: np.ndarray, reward: np.ndarray) -> None:
        for k in EVENT_KINDS:
            flag = removed if k == "removed_by_sumo" else getattr(outcome, k)
            first = flag & acting & (self._events[k] < 0)
            self._events[k][first] = self.t
        self._speed_sum += np.where(acting, np.clip(speed / self.cfg.vehicle.max_speed, 0.0, 1.0), 0.0)
        self._steps_alive += acting
        self._return += reward

    # ------------------------------------------------------------------ results
    @property
    def done(self) -> bool:
        return self._done

    def agent_results(self) -> dict[str, np.ndarray]:
        """Per-agent outcome of the episode so far: (N,) arrays."""
        ev = {k: v >= 0 for k, v in self._events.items()}
        crashed = np.zeros(self.n, dtype=bool)
        for k in CRASH_KINDS:
            crashed |= ev[k]
        out = {
            "success": ~crashed & ~ev["removed_by_sumo"],
            "crash": crashed,
            **ev,
            "speed": self._speed_sum / np.maximum(self._steps_alive, 1),
            "steps": self._steps_alive.copy(),
            "return": self._return.copy(),
        }
        out.update({f"{k}_step": v.copy() for k, v in self._events.items()})
        return out

    def episode_summary(self) -> dict[str, float]:
        """Rates over the episode's agents (fractions in [0, 1]) and the normalised speed."""
        res = self.agent_results()
        summary = {k: float(np.mean(res[k])) for k in ("success", "crash") + EVENT_KINDS}
        summary["speed"] = float(np.mean(res["speed"]))
        summary["steps"] = int(self.t)
        summary["n_agents"] = int(self.n)
        return summary

    def close(self) -> None:
        """Close SUMO; calling it twice is fine."""
        self._done = True
        self._started = False
        self.bridge.close()


STATE_FEATURES = ("x", "y", "cos_heading", "sin_heading", "speed", "svo", "alive")
"""Columns of the global state (`SVOParallelEnv.state()`): one row per possible agent, world metres."""


class SVOParallelEnv(ParallelEnv):
    """PettingZoo ParallelEnv over `SVOEnv`: observations, rewards, ... as dicts keyed by agent id.

    - `render_mode`: None, "rgb_array" (render() returns an (H, W, 3) uint8 frame) or "human" (a
      matplotlib window; needs a display).
    - Picklable: only the configuration travels; SUMO and sumolib are rebuilt in the receiving process
      (reset the copy before stepping it).
    - `state()`: a fixed-shape global state (max_agents, 7) for centralised critics, `state_space` its space.
    - Masks come as int8, the dtype of their MultiBinary spaces (the batched core keeps bools).
    - step() after the last agent finished returns five empty dicts (PettingZoo's convention); step()
      or state() before reset() raise EnvFinishedError.
    - `pad_finished=True`: every possible agent stays in every dict (zeros once finished), for vector clients.
    """

    metadata = {"name": "sumo_svo_v0", "render_modes": ["rgb_array", "human"], "is_parallelizable": True, "render_fps": 4}

    def __init__(self, config: EnvConfig | None = None, render_mode: str | None = None, pad_finished: bool = False,
                 **overrides):
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ConfigError(f"render_mode={render_mode!r}: use None, 'rgb_array' or 'human'")
        self.render_mode = render_mode
        self.pad_finished = bool(pad_finished)
        self.core = SVOEnv(config, **overrides)
        cfg = self.core.cfg
        most = cfg.n_agents if cfg.n_agents is not None else cfg.max_agents
        self.possible_agents = [f"{AGENT_PREFIX}{i}" for i in range(most)]
        self.agents: list[str] = []
        self._obs_space = self.core.observation_space
        self._act_space = self.core.action_space
        self.observation_spaces = {a: self._obs_space for a in self.possible_agents}
        self.action_spaces = {a: self._act_space for a in self.possible_agents}
        xmin, ymin, xmax, ymax = self.core.scenario.bounds
        pad = 50.0  # agents may leave the drawn area by a little before off-road ends them
        low = np.array([xmin - pad, ymin - pad, -1, -1, 0, 0, 0], dtype=np.float32)
        high = np.array([xmax + pad, ymax + pad, 1, 1, cfg.vehicle.max_speed, 1, 1], dtype=np.float32)
        self.state_space = spaces.Box(np.tile(low, (most, 1)), np.tile(high, (most, 1)), dtype=np.float32)
        self._window = None
        self._zero_obs = {k: np.zeros(sp.shape, dtype=sp.dtype) for k, sp in self._obs_space.spaces.items()}

    def __getstate__(self) -> dict:
        return {"config": self.core.cfg.to_dict(), "render_mode": self.render_mode, "pad_finished": self.pad_finished}

    def __setstate__(self, state: dict) -> None:
        self.__init__(EnvConfig.from_dict(state["config"]), render_mode=state["render_mode"],
                      pad_finished=state.get("pad_finished", False))

    def _pad(self, out: tuple[dict, ...], done: bool) -> tuple[dict, ...]:
        """pad_finished: every possible agent in every dict; agents that finished earlier (or are not in this
        episode) get zero observations and rewards; at the episode's end every agent is done."""
        obs, rew, term, trunc, infos = out
        for a in self.possible_agents:
            if a not in obs:
                obs[a], rew[a], term[a], trunc[a], infos[a] = self._zero_obs, 0.0, False, False, {"padded": True}
            if done and not term[a]:
                trunc[a] = True
        self.agents = [] if done else list(self.possible_agents)
        return obs, rew, term, trunc, infos

    def observation_space(self, agent: str) -> spaces.Space:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Space:
        return self._act_space

    @staticmethod
    def _row(obs: dict[str, np.ndarray], i: int) -> dict[str, np.ndarray]:
        return {k: (v[i].astype(np.int8) if v.dtype == np.bool_ else v[i]) for k, v in obs.items()}

    def reset(self, seed: int | None = None, options: dict | None = None):
        # The core's keys (svo, n_agents) go through; PettingZoo's API test passes arbitrary others, which
        # the view ignores (the batched core refuses them).
        known = {k: v for k, v in (options or {}).items() if k in RESET_OPTIONS}
        obs, info = self.core.reset(seed=seed, options=known or None)
        self.agents = list(self.core.agent_ids)
        infos = {
            a: {"svo": float(info["svo"][i]), "route": self.core.scenario.routes[info["route_index"][i]].id,
                "neighbours": self._neighbour_ids(info["neighbour_index"][i])}
            for i, a in enumerate(self.agents)
        }
        if self.render_mode == "human":
            self.render()
        out = {a: self._row(obs, i) for i, a in enumerate(self.agents)}
        if self.pad_finished:
            out.update({a: self._zero_obs for a in self.possible_agents if a not in out})
            infos.update({a: {"padded": True} for a in self.possible_agents if a not in infos})
            self.agents = list(self.possible_agents)
        return out, infos

    def _neighbour_ids(self, row: np.ndarray) -> list[str]:
        return [self.core.agent_ids[j] for j in row[1:] if j >= 0]

    def step(self, actions: dict[str, np.ndarray]):
        core = self.core
        if core.done:
            core.step(np.zeros((core.n, 2)))  # raises before the first reset; a no-op after the end
            return {}, {}, {}, {}, {}
        live = [core.agent_ids[i] for i in np.flatnonzero(core.active)]
        if self.pad_finished:  # actions of padded agents are ignored
            actions = {a: v for a, v in actions.items() if a in set(live)}
        unknown = set(actions) - set(live)
        missing = set(live) - set(actions)
        if unknown or missing:
            raise ActionError(
                f"actions must have one entry per live agent: missing {sorted(missing)}, not live {sorted(unknown)}"
            )
        batch = np.zeros((core.n, 2))
        for a, act in actions.items():
            act = np.asarray(act, dtype=np.float64)
            if act.shape != (2,):
                raise ActionError(f"action of {a} has shape {act.shape}, expected (2,) = [speed, steer]")
            batch[int(a[len(AGENT_PREFIX):])] = act
        res = core.step(batch)
        rows = np.flatnonzero(res.active)
        obs, rew, term, trunc, infos = {}, {}, {}, {}, {}
        for i in rows:
            a = core.agent_ids[i]
            obs[a] = self._row(res.obs, i)
            rew[a] = float(res.reward[i])
            term[a] = bool(res.terminated[i])
            trunc[a] = bool(res.truncated[i])
            events = [k for k, v in res.info["events"].items() if v[i]]
            infos[a] = {
                "events": events,
                "reason": events[0] if events else ("horizon" if trunc[a] else None),
                "reward_terms": {k: float(v[i]) for k, v in res.info["reward_terms"].items()},
                "neighbours": self._neighbour_ids(res.info["neighbour_index"][i]),
            }
        self.agents = [a for a in self.agents if a in obs and not (term[a] or trunc[a])]
        if self.render_mode == "human":
            self.render()
        if self.pad_finished:
            return self._pad((obs, rew, term, trunc, infos), core.done)
        return obs, rew, term, trunc, infos

    def state(self) -> np.ndarray:
        """(max_agents, 7) float32 `STATE_FEATURES` per possible agent: pose, speed, SVO and an alive flag;
        rows of agents not in the episode or finished are zero but for their SVO."""
        core = self.core
        if not core._started:
            raise EnvFinishedError("state() before reset(): the global state exists once an episode has started")
        out = np.zeros(self.state_space.shape, dtype=np.float32)
        n = core.n
        p = core.dynamics.poses
        alive = core.active
        out[:n, 0], out[:n, 1] = p[:, 0], p[:, 1]
        out[:n, 2], out[:n, 3] = np.cos(p[:, 2]), np.sin(p[:, 2])
        out[:n, 4] = np.clip(p[:, 3], 0.0, core.cfg.vehicle.max_speed)
        out[:n, :5] *= alive[:, None]
        out[:n, 5] = core.svo
        out[:n, 6] = alive
        return np.clip(out, self.state_space.low, self.state_space.high)

    def render(self):
        """"rgb_array": the current frame (H, W, 3) uint8; "human": draw it in a window; None: nothing."""
        if self.render_mode is None:
            return None
        from .render import render_frame

        core = self.core
        agents = (core.dynamics.poses, core.active, core.background_poses, core.svo) if core.n else (None,) * 4
        frame = render_frame(core.scenario, core.cfg.vehicle, *agents)
        if self.render_mode == "rgb_array":
            return frame
        import matplotlib.pyplot as plt

        if self._window is None:
            try:
                self._window = plt.figure("sumo-svo")
            except Exception as exc:  # noqa: BLE001 - no display
                raise ConfigError(f"render_mode='human' needs a display ({exc}); use render_mode='rgb_array'") from None
        plt.figure(self._window.number)
        plt.clf()
        plt.imshow(frame)
        plt.axis("off")
        plt.pause(0.001)
        return None

    def close(self) -> None:
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window)
            self._window = None
        self.core.close()


def parallel_env(scenario: str = "bottleneck", n_agents: int | None = 20, max_cycles: int | None = None,
                 render_mode: str | None = None, pad_finished: bool = False, **options) -> SVOParallelEnv:
    """PettingZoo-style factory: `sumo_svo.parallel_env(scenario="bottleneck", n_agents=20, svo="random", ...)`.

    `scenario` is a built-in name or a scenario folder; `max_cycles` is PettingZoo's name for the horizon
    (decisions per episode); `pad_finished=True` keeps every possible agent in every step (zero
    observations and rewards once finished; all done together at the end), which fixed-size vector
    clients (SuperSuit's pettingzoo_env_to_vec_env_v1, Stable-Baselines3) need; other keywords are
    EnvConfig fields.
    """
    if max_cycles is not None:
        if "horizon" in options and options["horizon"] != max_cycles:
            raise ConfigError(f"max_cycles={max_cycles} and horizon={options['horizon']} disagree: give one of them")
        options["horizon"] = int(max_cycles)
    cfg = EnvConfig(scenario=str(scenario), n_agents=n_agents)
    return SVOParallelEnv(cfg, render_mode=render_mode, pad_finished=pad_finished, **options)


def aec_env(scenario: str = "bottleneck", n_agents: int | None = 20, max_cycles: int | None = None,
            render_mode: str | None = None, **options):
    """The AEC (agent-by-agent) view of `parallel_env`, through PettingZoo's parallel_to_aec conversion."""
    from pettingzoo.utils.conversions import parallel_to_aec

    return parallel_to_aec(parallel_env(scenario, n_agents, max_cycles, render_mode, **options))
