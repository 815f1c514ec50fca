"""The decision policy: a tanh-squashed Gaussian actor and twin Q critics on top of
`ObservationEncoder` features.

With `shared_encoder` (the default) one encoder is trained by the critic loss and the actor reads its
features detached (as SAC-AE / DrQ do for image observations): one encoder pass per batch instead
of one per network. With `shared_encoder=False` (the paper's layout) the actor and each critic own
an encoder.
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from ..config import ModelConfig
from .encoders import ObservationEncoder, mlp

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


class Actor(nn.Module):
    """features (B, d) -> tanh-squashed Gaussian over [speed, steer] in [-1, 1]^2."""

    def __init__(self, d: int, hidden: int, action_dim: int = 2):
        super().__init__()
        self.body = mlp([d, hidden, hidden], last_activation=True)
        self.mean = nn.Linear(hidden, action_dim)
        self.log_std = nn.Linear(hidden, action_dim)

    def forward(self, feat: torch.Tensor, deterministic: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
        """Returns (action (B, 2), log-probability (B,)); the deterministic action is tanh(mean)."""
        h = self.body(feat)
        mean = self.mean(h)
        log_std = torch.tanh(self.log_std(h))
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (log_std + 1)
        if deterministic:
            return torch.tanh(mean), torch.zeros(mean.shape[0], device=mean.device)
        std = log_std.exp()
        u = mean + std * torch.randn_like(mean)
        log_prob = (-0.5 * ((u - mean) / std) ** 2 - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        # log |d tanh(u) / du| = 2 (log 2 - u - softplus(-2u)), numerically stable
        log_prob = log_prob - (2 * (math.log(2) - u - F.softplus(-2 * u))).sum(-1)
        return torch.tanh(u), log_prob


class QHead(nn.Module):
    def __init__(self, d: int, hidden: int, action_dim: int = 2):
        super().__init__()
        self.net = mlp([d + action_dim, hidden, hidden, 1])

    def forward(self, feat: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([feat, action], dim=-1)).squeeze(-1)


class Critic(nn.Module):
    """Twin Q. Shared mode: one encoder for both heads (and, detached, for the actor)."""

    def __init__(self, cfg: ModelConfig, make_encoder):
        super().__init__()
        self.shared = cfg.shared_encoder
        self.encoder = make_encoder()
        self.encoder2 = None if self.shared else make_encoder()
        d = self.encoder.d_model
        self.q1 = QHead(d, cfg.head_hidden)
        self.q2 = QHead(d, cfg.head_hidden)

    def features(self, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        f1 = self.encoder(obs)
        return f1, (f1 if self.shared else self.encoder2(obs))

    def forward(self, obs=None, action=None, feats: tuple[torch.Tensor, torch.Tensor] | None = None):
        f1, f2 = feats if feats is not None else self.features(obs)
        return self.q1(f1, action), self.q2(f2, action)


class ActingPolicy(nn.Module):
    """What acts, and all that evaluation loads: an observation encoder and the actor head. The same
    actions as the DecisionPolicy whose `acting_state()` it holds (in shared mode its encoder is the
    critic's, which the actor reads detached)."""

    def __init__(self, cfg: ModelConfig, static_table: dict[str, torch.Tensor], perception_range: float):
        super().__init__()
        self.cfg = cfg
        self.encoder = ObservationEncoder(cfg, static_table, perception_range)
        self.actor = Actor(self.encoder.d_model, cfg.head_hidden)

    def act(self, obs: dict[str, torch.Tensor], deterministic: bool = False) -> torch.Tensor:
        with torch.no_grad():
            action, _ = self.actor(self.encoder(obs), deterministic)
        return action


def acting_state(policy_state: dict[str, torch.Tensor], shared_encoder: bool) -> dict[str, torch.Tensor]:
    """The ActingPolicy weights inside a DecisionPolicy state dict (also one saved before actors were
    stored apart): the actor head and the encoder it reads."""
    enc = "critic.encoder." if shared_encoder else "actor_encoder."
    out = {"encoder." + k[len(enc):]: v for k, v in policy_state.items() if k.startswith(enc)}
    out.update({k: v for k, v in policy_state.items() if k.startswith("actor.")})
    return out


class DecisionPolicy(nn.Module):
    """Actor (+ its own encoder unless shared) and the twin critics with their target copies."""

    def __init__(self, cfg: ModelConfig, static_table: dict[str, torch.Tensor], perception_range: float):
        super().__init__()
        self.cfg = cfg

        def make_encoder() -> ObservationEncoder:
            return ObservationEncoder(cfg, static_table, perception_range)

        self.critic = Critic(cfg, make_encoder)
        self.critic_target = Critic(cfg, make_encoder)
        self.critic_target.load_state_dict(self.critic.state_dict())
        for p in self.critic_target.parameters():
            p.requires_grad_(False)
        self.actor_encoder = None if cfg.shared_encoder else make_encoder()
        self.actor = Actor(self.critic.encoder.d_model, cfg.head_hidden)

    def actor_features(self, obs: dict[str, torch.Tensor], critic_feat: torch.Tensor | None = None) -> torch.Tensor:
        if self.actor_encoder is not None:
            return self.actor_encoder(obs)
        feat = critic_feat if critic_feat is not None else self.critic.encoder(obs)
        return feat.detach()

    def act(self, obs: dict[str, torch.Tensor], deterministic: bool = False) -> torch.Tensor:
        with torch.no_grad():
            action, _ = self.actor(self.actor_features(obs), deterministic)
        return action

    def acting_state(self) -> dict[str, torch.Tensor]:
        """The weights an ActingPolicy loads to act as this policy does."""
        return acting_state(self.state_dict(), self.cfg.shared_encoder)

    def actor_parameters(self) -> list[nn.Parameter]:
        params = list(self.actor.parameters())
        if self.actor_encoder is not None:
            params += list(self.actor_encoder.parameters())
        return params
