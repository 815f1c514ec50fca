"""Trained decision policies for evaluation: load a checkpoint, drive the batched core with it.

Nothing of the training machinery (run lock, stop flag, replay memory, optimisers) is imported here, so
evaluation, data collection and the recognition pipeline load a policy without it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from . import checkpoint as ckpt
from .config import ConfigError, TrainConfig
from .methods import get_method
from .nn.decision import ActingPolicy, acting_state
from .tensors import policy_inputs, resolve_device
from .svo_sources import LCFInput, SVOSource, parse_ego


class LearnedPolicy:
    """A decision policy as a `policy(env) -> actions (N, 2)` callable: one forward for all live agents.

    `source` fills the neighbours' SVO inputs (default: the method's training source); the ego's slot
    follows the method, or `ego` (an ego input, svo_sources.parse_ego: CoPO's coordination factors).
    `reset(seed)` (called by `evaluate.run_episode`) re-seeds the source and the ego input per episode.
    """

    def __init__(self, policy: torch.nn.Module, method: str, deterministic: bool = True,
                 source: SVOSource | None = None, device: torch.device | str = "cpu", ego: LCFInput | None = None):
        self.policy, self.method, self.deterministic = policy, get_method(method), deterministic
        self.source = source or self.method.source()
        self.ego = ego
        self.device = resolve_device(device) if isinstance(device, str) else torch.device(device)
        self.name = self.method.name

    def with_source(self, source: SVOSource | None) -> "LearnedPolicy":
        """The same network, method and ego input with another neighbour-SVO source (None: the training source)."""
        return LearnedPolicy(self.policy, self.method.name, self.deterministic, source, self.device, self.ego)

    def with_ego(self, ego: LCFInput | None) -> "LearnedPolicy":
        """The same network, method and source with another ego input (svo_sources.parse_ego)."""
        return LearnedPolicy(self.policy, self.method.name, self.deterministic, self.source, self.device, ego)

    def reset(self, seed: int | None) -> None:
        self.source.reset(seed)
        if self.ego is not None:
            self.ego.reset(seed)

    def inputs(self, env) -> tuple[np.ndarray, dict[str, torch.Tensor]]:
        """The live rows and the decision policy's torch inputs for them."""
        rows = np.flatnonzero(env.active)
        ego = self.ego.values(env.n)[rows] if self.ego is not None else None
        return rows, policy_inputs(env.obs, self.method, self.device, rows=rows, source=self.source, env=env, ego=ego)

    def __call__(self, env) -> np.ndarray:
        actions = np.zeros((env.n, 2))
        rows, obs = self.inputs(env)
        if len(rows):
            was_training = self.policy.training
            self.policy.eval()
            actions[rows] = self.policy.act(obs, self.deterministic).cpu().numpy().astype(np.float64)
            self.policy.train(was_training)
        return actions


def actor_weights(state: dict, cfg: TrainConfig) -> dict[str, torch.Tensor]:
    """The acting network's weights of a checkpoint state: its "actor" entry, or, in a checkpoint written
    before the learner seam, the actor's part of the SAC policy."""
    if "actor" in state:
        return state["actor"]
    if "sac" in state:
        return acting_state(state["sac"]["policy"], cfg.model.shared_encoder)
    raise ckpt.IncompatibleCheckpointError("the checkpoint holds no actor (neither 'actor' nor an old 'sac' entry)")


def load_policy(path: str | Path, device: str = "cpu", env=None) -> tuple[ActingPolicy, TrainConfig]:
    """The acting network of a checkpoint (.pt with its manifest) and the run's config, for evaluation:
    an encoder and the actor head, nothing of the learner (critics, targets, optimisers). `env` is the
    environment the policy will drive (its map polylines feed the static encoder)."""
    policy, cfg, _ = load_policy_and_manifest(path, device, env)
    return policy, cfg


def load_policy_and_manifest(path: str | Path, device: str = "cpu", env=None) -> tuple[ActingPolicy, TrainConfig, dict]:
    """load_policy, plus the checkpoint's manifest (its "sha256" verified against the file on load, so a
    caller recording the checkpoint's hash need not read the file again)."""
    if env is None:
        raise ConfigError("load_policy needs the environment the policy will drive (its map polylines)")
    state, manifest = ckpt.load(Path(path))
    cfg = TrainConfig.from_saved(manifest["config"])
    cfg.device = device
    mine, theirs = env.cfg, cfg.env
    for what, a, b in (("observation", mine.observation, theirs.observation), ("vehicle", mine.vehicle, theirs.vehicle),
                       ("decision_dt", mine.decision_dt, theirs.decision_dt)):
        if a != b:
            raise ckpt.IncompatibleCheckpointError(
                f"{path} was trained with {what} {b}, this environment has {a}: evaluate it with the settings it was "
                "trained with (--set)")
    table = {k: torch.as_tensor(v) for k, v in env.features.static_table().items()}
    policy = ActingPolicy(cfg.model, table, cfg.env.observation.perception_range).to(resolve_device(device))
    try:
        policy.load_state_dict(actor_weights(state, cfg))
    except RuntimeError as exc:
        raise ckpt.IncompatibleCheckpointError(f"{path}: the saved networks do not fit ({exc})") from None
    policy.eval()
    return policy, cfg, manifest


def load_learned(path: str | Path, env, device: str = "cpu", deterministic: bool = True,
                 source: SVOSource | None = None) -> tuple[LearnedPolicy, TrainConfig, dict]:
    """(the LearnedPolicy of a checkpoint for `env`, the run's config, the manifest): load_policy_and_manifest
    plus the ego input the checkpoint records ("ego_input", e.g. CoPO's learned lcf:MU,SIGMA)."""
    net, cfg, manifest = load_policy_and_manifest(path, device, env)
    policy = LearnedPolicy(net, cfg.method, deterministic=deterministic, source=source, device=device,
                           ego=parse_ego(manifest.get("ego_input")))
    return policy, cfg, manifest


def trained_layout(path: str | Path) -> dict:
    """The spawn layout and density knobs a checkpoint was trained on, as EnvConfig fields (configs saved
    before named layouts: the layout of that time), for scripts that build their own environment."""
    cfg = TrainConfig.from_saved(ckpt.read_manifest(Path(path))["config"]).validate().env
    return {"spawn": cfg.spawn, "spawn_length": cfg.spawn_length, "spawn_spacing": cfg.spawn_spacing}
