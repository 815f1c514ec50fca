"""Replay memory of agent-transitions, compact by construction.

Each row holds one agent's observation at one decision, stored once: the vehicle features as
float16, masks as bools, and each static polyline as its id + ego-relative pose (the P x 6 point
features are rebuilt from the network's polyline table, see features.static_table). A transition is
a row plus (action, reward, terminal, next_row): the next observation is the row written for the same
agent one decision later, so no observation is stored twice. About 3 KB per agent-transition with
the default sizes (`bytes_per_row`): 10^6 transitions take about 3 GB.

Rows are a ring: writing over the oldest row also drops its transition; a row's next row is always
newer, so a live transition never points at an overwritten row.
"""
from __future__ import annotations

import numpy as np
import torch

from ..config import ObservationConfig
from ..features import observation_space
from ..methods import STORED_TERMS, Method, get_method, reward_terms
from ..tensors import policy_inputs

STORED = {
    "vehicles": np.float16,
    "vehicles_mask": np.bool_,
    "vehicle_type": np.int8,
    "static_id": np.int16,
    "static_pose": np.float16,
}


class ReplayBuffer:
    def __init__(self, capacity: int, obs_cfg: ObservationConfig, method: Method | str, fields: dict | None = None):
        """`fields`: per-transition extras a learner needs ({name: dtype}, its `transition_fields`)."""
        space = observation_space(obs_cfg)
        self.capacity = int(capacity)
        self.method = get_method(method) if isinstance(method, str) else method
        self.obs = {k: np.zeros((self.capacity,) + space[k].shape, dtype=dt) for k, dt in STORED.items()}
        self.action = np.zeros((self.capacity, 2), dtype=np.float32)
        self.reward = np.zeros(self.capacity, dtype=np.float32)  # the method's training reward
        self.terms = {k: np.zeros(self.capacity, dtype=np.float32) for k in STORED_TERMS}  # its ingredients
        self.extras = {k: np.zeros(self.capacity, dtype=dt) for k, dt in (fields or {}).items()}
        self.terminal = np.zeros(self.capacity, dtype=np.bool_)
        self.next_row = np.full(self.capacity, -1, dtype=np.int64)
        self.has_next = np.zeros(self.capacity, dtype=np.bool_)
        self.pos = 0  # next row to write
        self.size = 0  # rows written, capped at capacity
        self.transitions = 0  # transitions ever added

    @property
    def bytes_per_row(self) -> int:
        arrays = list(self.obs.values()) + list(self.terms.values()) + list(self.extras.values()) + [self.action, self.reward, self.terminal, self.next_row, self.has_next]
        return int(sum(a.nbytes for a in arrays) // self.capacity)

    def add_obs(self, obs: dict[str, np.ndarray], rows: np.ndarray) -> np.ndarray:
        """Store the observations of agents `rows` of a batched observation; returns their buffer rows."""
        n = len(rows)
        idx = (self.pos + np.arange(n)) % self.capacity
        for k in STORED:
            self.obs[k][idx] = obs[k][rows]
        self.has_next[idx] = False
        self.next_row[idx] = -1
        self.pos = int((self.pos + n) % self.capacity)
        self.size = int(min(self.size + n, self.capacity))
        return idx

    def add_transitions(self, rows: np.ndarray, actions: np.ndarray, rewards: np.ndarray, terminal: np.ndarray,
                        next_rows: np.ndarray, terms: dict[str, np.ndarray] | None = None,
                        extras: dict[str, np.ndarray] | None = None) -> None:
        """Complete the transitions starting at `rows` (all arrays over the same agents); `terms` holds the
        STORED_TERMS of these transitions (zeros when not given) and `extras` every one of the learner's fields."""
        missing = sorted(set(self.extras) - set(extras or {}))
        if missing:
            raise ValueError(f"the learner stores {missing} per transition: pass them as extras=")
        for k, v in self.extras.items():
            v[rows] = extras[k]
        self.action[rows] = actions
        self.reward[rows] = rewards
        for k, v in self.terms.items():
            v[rows] = terms[k] if terms is not None else 0.0
        self.terminal[rows] = terminal
        self.next_row[rows] = next_rows
        self.has_next[rows] = True
        self.transitions += len(rows)

    def start_episode(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """Store the first observations of an episode; returns (N,) the row of each agent's latest observation."""
        return self.add_obs(obs, np.arange(len(obs["vehicles"]))).astype(np.int64)

    def add_step(self, rows: np.ndarray, actions: np.ndarray, result, rewards: np.ndarray | None = None,
                 extras: dict[str, np.ndarray] | None = None) -> None:
        """Record one environment step: the new observations of the agents that acted and their
        transitions from `rows` (updated in place to the new rows). The reward is the method's training
        reward from the step's terms unless `rewards` (N,) is given; `extras` are (N,) per-agent values of
        the learner's fields."""
        terms = reward_terms(result)
        if rewards is None:
            rewards = self.method.reward(terms)
        acted = np.flatnonzero(result.active)
        new_rows = self.add_obs(result.obs, acted)
        self.add_transitions(rows[acted], actions[acted], rewards[acted], result.terminated[acted], new_rows,
                             {k: terms[k][acted] for k in STORED_TERMS},
                             {k: np.asarray(v)[acted] for k, v in extras.items()} if extras is not None else None)
        rows[acted] = new_rows

    def __len__(self) -> int:
        return int(self.has_next.sum())

    def _gather(self, rows: np.ndarray, device: torch.device) -> dict[str, torch.Tensor]:
        return policy_inputs({k: v[rows] for k, v in self.obs.items()}, self.method, device)

    def sample(self, batch: int, rng: np.random.Generator, device: torch.device) -> dict:
        """Uniform over stored transitions: obs, action, reward, terminal, next_obs (torch)."""
        rows = np.empty(0, dtype=np.int64)
        while len(rows) < batch:  # rejection: almost every row carries a transition
            draw = rng.integers(0, self.size, size=2 * (batch - len(rows)) + 8)
            rows = np.concatenate([rows, draw[self.has_next[draw]]])
        rows = rows[:batch]
        nxt = self.next_row[rows]
        return {
            "obs": self._gather(rows, device),
            "next_obs": self._gather(nxt, device),
            "action": torch.as_tensor(self.action[rows], device=device),
            "reward": torch.as_tensor(self.reward[rows], device=device),
            "reward_terms": {k: torch.as_tensor(v[rows], device=device) for k, v in self.terms.items()},
            "extras": {k: torch.as_tensor(v[rows], device=device) for k, v in self.extras.items()},
            "terminal": torch.as_tensor(self.terminal[rows].astype(np.float32), device=device),
        }

    # -------------------------------------------------------------- persistence
    def state(self) -> dict[str, np.ndarray]:
        """Arrays to save (only the filled part) plus the ring position."""
        n = self.size
        data = {f"obs_{k}": v[:n] for k, v in self.obs.items()}
        data.update(action=self.action[:n], reward=self.reward[:n], terminal=self.terminal[:n],
                    next_row=self.next_row[:n], has_next=self.has_next[:n],
                    **{f"term_{k}": v[:n] for k, v in self.terms.items()},
                    **{f"extra_{k}": v[:n] for k, v in self.extras.items()},
                    meta=np.array([self.pos, self.size, self.transitions, self.capacity], dtype=np.int64))
        return data

    def load_state(self, data) -> None:
        pos, size, transitions, capacity = (int(x) for x in data["meta"])
        if capacity != self.capacity:
            raise ValueError(f"saved replay buffer has capacity {capacity}, this run {self.capacity}")
        for k in self.obs:
            self.obs[k][:size] = data[f"obs_{k}"]
        for name in ("action", "reward", "terminal", "next_row", "has_next"):
            getattr(self, name)[:size] = data[name]
        for k, v in self.terms.items():  # memories saved before the terms were kept: zeros
            v[:size] = data[f"term_{k}"] if f"term_{k}" in data else 0.0
        for k, v in self.extras.items():
            if f"extra_{k}" not in data:
                raise ValueError(f"saved replay buffer lacks the learner's per-transition field {k!r}")
            v[:size] = data[f"extra_{k}"]
        self.pos, self.size, self.transitions = pos, size, transitions


def fill_with_random_episodes(env, buffer: ReplayBuffer, episodes: int, seed: int = 0, steer_scale: float = 0.2) -> None:
    """Play `episodes` episodes with uniform random actions (steering scaled down) into the buffer."""
    rng = np.random.default_rng(seed)
    for ep in range(episodes):
        rows = buffer.start_episode(env.reset(seed=seed + ep)[0])
        while not env.done:
            actions = rng.uniform(-1.0, 1.0, (env.n, 2)) * [1.0, steer_scale]
            buffer.add_step(rows, actions, env.step(actions))
