"""The learner seam: what the training loop, the replay memory and checkpoints know of an algorithm.

A `Learner` acts on a batch of observations, updates on a sampled batch, names the losses it logs and
the per-transition fields it needs stored, and saves and loads its state. A method's registry entry
(sumo_svo.methods.Method.learner) names the learner class as "module:Class"; `build_learner` imports it,
so a new algorithm is one module plus that entry, and nothing here or in the trainer names SAC.

The actor is kept apart from the rest of the state (`actor_state`): checkpoints store it under its own
key, and evaluation (sumo_svo.learned) builds only the acting network from it.

Optional, for a learner whose agents see a value of their own in the ego's SVO slot (CoPO's coordination
factor): `ego_values(extras) -> (N,)` per agent of the episode (from its `episode_extras`), used while
training, and `ego_spec() -> str` (svo_sources.parse_ego's form, e.g. "lcf:MU,SIGMA"), which checkpoints
record as "ego_input" so that evaluation draws the same kind of values.
"""
from __future__ import annotations

import importlib
from typing import Any, Protocol, runtime_checkable

import numpy as np
import torch
from torch import nn

from ..errors import ConfigError
from ..methods import Method


@runtime_checkable
class Learner(Protocol):
    loss_names: tuple[str, ...]
    """The scalars `update` returns that train.csv logs as columns (in this order)."""
    transition_fields: dict[str, Any]
    """Per-transition extras it needs stored beside observation, action, reward, reward terms and
    terminal: {name: numpy dtype}. The trainer fills them from `episode_extras`."""
    updates: int
    """Gradient updates done so far."""

    def act(self, obs: dict[str, torch.Tensor], deterministic: bool = False) -> np.ndarray:
        """Actions (n, 2) in [-1, 1] for n observations (one forward for all agents)."""

    def update(self, batch: dict) -> dict[str, float]:
        """One update on a replay batch (ReplayBuffer.sample); returns at least `loss_names`."""

    def acting_policy(self) -> nn.Module:
        """The network that acts (`.act(obs, deterministic)`), for the trainer's own evaluations."""

    def actor_state(self) -> dict[str, torch.Tensor]:
        """The acting network's weights in the layout sumo_svo.nn.decision.ActingPolicy loads."""

    def episode_extras(self, env, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """(N,) per-agent values of the episode just reset, one per `transition_fields` name."""

    def state_dict(self) -> dict:
        """Everything needed to continue training (networks, optimisers, counters)."""

    def load_state_dict(self, state: dict) -> None:
        ...


def learner_class(method: Method) -> type:
    """The class a method's entry names ("package.module:Class")."""
    module, _, name = method.learner.partition(":")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"method {method.name!r} names the learner {method.learner!r}, which cannot be loaded: "
                          f"{type(exc).__name__}: {exc}") from exc


def build_learner(method: Method, cfg, static_table: dict[str, np.ndarray], device: torch.device) -> Learner:
    """The learner of `method` for a run (`cfg`: its TrainConfig), checked against the protocol."""
    learner = learner_class(method)(cfg, static_table, device)
    if not isinstance(learner, Learner):
        missing = [m for m in ("loss_names", "transition_fields", "updates", "act", "update", "acting_policy",
                               "actor_state", "episode_extras", "state_dict", "load_state_dict") if not hasattr(learner, m)]
        raise ConfigError(f"learner {method.learner!r} of method {method.name!r} lacks {missing} (see rl/learner.py)")
    return learner


def ego_values(learner, extras: dict[str, np.ndarray]) -> np.ndarray | None:
    """(N,) the ego-slot values of the episode's agents while training, or None (the method's ego slot)."""
    fn = getattr(learner, "ego_values", None)
    return None if fn is None else fn(extras)


def ego_spec(learner) -> str | None:
    """The ego input a checkpoint of this learner records ("lcf:MU,SIGMA"), or None."""
    fn = getattr(learner, "ego_spec", None)
    return None if fn is None else fn()
