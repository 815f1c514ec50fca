"""Soft actor-critic (Haarnoja et al. 2018) with one set of parameters for all agents.

Independent learners with shared parameters: every agent's transitions go to one replay buffer and
train one actor and one pair of critics; at acting time one forward serves all live agents.
Twin Q with Polyak-averaged targets, automatic entropy temperature, Adam.
"""
from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F

from ..config import ConfigError, TrainConfig
from ..errors import DeviceError  # noqa: F401 (re-exported)
from ..nn.decision import DecisionPolicy
from ..tensors import resolve_device  # noqa: F401 (re-exported)


class SAC:
    """The learner (rl/learner.py's protocol): networks, optimisers, temperature and the update."""

    loss_names = ("alpha", "critic_loss", "actor_loss")
    transition_fields: dict = {}  # learns from observation, action, reward and terminal alone

    def __init__(self, cfg: TrainConfig, static_table: dict[str, np.ndarray], device: torch.device):
        self.cfg = cfg
        self.device = device
        table = {k: torch.as_tensor(v) for k, v in static_table.items()}
        self.policy = DecisionPolicy(cfg.model, table, cfg.env.observation.perception_range).to(device)
        sac = cfg.sac
        self.critic_opt = torch.optim.Adam(self.policy.critic.parameters(), lr=sac.lr)
        self.actor_opt = torch.optim.Adam(self.policy.actor_parameters(), lr=sac.lr)
        self.log_alpha = torch.tensor(math.log(sac.init_alpha), device=device, requires_grad=True)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=sac.lr)
        self.target_entropy = sac.target_entropy if sac.target_entropy is not None else -2.0
        self.updates = 0

    def act(self, obs: dict[str, torch.Tensor], deterministic: bool = False) -> np.ndarray:
        """Actions (n, 2) in [-1, 1] for a batch of observations: one forward for all agents."""
        self.policy.eval()
        action = self.policy.act(obs, deterministic)
        self.policy.train()
        return action.cpu().numpy().astype(np.float64)

    def _step(self, opt: torch.optim.Optimizer, loss: torch.Tensor, params) -> None:
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if self.cfg.sac.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(params, self.cfg.sac.grad_clip)
        opt.step()

    def update(self, batch: dict) -> dict[str, float]:
        """One SAC update on a sampled batch; returns the losses and the temperature."""
        sac, pol = self.cfg.sac, self.policy
        obs, next_obs = batch["obs"], batch["next_obs"]
        action, reward, terminal = batch["action"], batch["reward"], batch["terminal"]
        alpha = self.log_alpha.exp().detach()

        # Critic target: r + gamma (1 - terminal) (min Q'(s', a') - alpha log pi(a' | s')), a' ~ pi(s').
        with torch.no_grad():
            _, _, soft_value = self._next_state(next_obs, alpha)
            target = reward + sac.gamma * (1.0 - terminal) * soft_value

        # Critic: regress both Q heads on the target.
        feats = pol.critic.features(obs)
        q1, q2 = pol.critic(action=action, feats=feats)
        critic_loss = F.mse_loss(q1, target) + F.mse_loss(q2, target)
        self._step(self.critic_opt, critic_loss, pol.critic.parameters())

        # Actor: maximise min Q(s, a~pi) - alpha log pi, through the action only (features detached).
        detached = (feats[0].detach(), feats[1].detach())
        pi_action, log_prob = pol.actor(pol.actor_features(obs, critic_feat=feats[0]))
        pq1, pq2 = pol.critic(action=pi_action, feats=detached)
        actor_loss = (alpha * log_prob - torch.min(pq1, pq2)).mean()
        self._step(self.actor_opt, actor_loss, pol.actor_parameters())

        self._update_temperature(log_prob)
        self._follow_targets([(pol.critic, pol.critic_target)])
        self.updates += 1
        return {
            "critic_loss": float(critic_loss.detach()),
            "actor_loss": float(actor_loss.detach()),
            "alpha": float(alpha),
            "q": float(q1.detach().mean()),
            "entropy": float(-log_prob.detach().mean()),
        }

    def _next_state(self, next_obs: dict[str, torch.Tensor], alpha: torch.Tensor):
        """(the target critic's features of s', a' ~ pi(s'), the soft value min Q'(s', a') - alpha log pi(a'|s'))
        for the critic targets; call under torch.no_grad()."""
        pol = self.policy
        target_feats = pol.critic_target.features(next_obs)
        next_feat = pol.actor_encoder(next_obs) if pol.actor_encoder is not None else target_feats[0]
        next_action, next_log_prob = pol.actor(next_feat)
        tq1, tq2 = pol.critic_target(action=next_action, feats=target_feats)
        return target_feats, next_action, torch.min(tq1, tq2) - alpha * next_log_prob

    def _update_temperature(self, log_prob: torch.Tensor) -> None:
        """Keep the policy's entropy near the target (and the temperature above sac.alpha_min)."""
        alpha_loss = -(self.log_alpha * (log_prob.detach() + self.target_entropy)).mean()
        self.alpha_opt.zero_grad(set_to_none=True)
        alpha_loss.backward()
        self.alpha_opt.step()
        if self.cfg.sac.alpha_min > 0:
            with torch.no_grad():
                self.log_alpha.clamp_(min=math.log(self.cfg.sac.alpha_min))

    def _follow_targets(self, pairs) -> None:
        """Polyak averaging: each target network of (network, target) pairs follows its network slowly."""
        tau = self.cfg.sac.tau
        with torch.no_grad():
            for net, target in pairs:
                for p, tp in zip(net.parameters(), target.parameters()):
                    tp.mul_(1.0 - tau).add_(p, alpha=tau)

    # -------------------------------------------------------------- seam
    def acting_policy(self) -> DecisionPolicy:
        return self.policy

    def actor_state(self) -> dict[str, torch.Tensor]:
        return self.policy.acting_state()

    def episode_extras(self, env, rng: np.random.Generator) -> dict[str, np.ndarray]:
        return {}

    # -------------------------------------------------------------- state
    def state_dict(self) -> dict:
        return {
            "policy": self.policy.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "alpha_opt": self.alpha_opt.state_dict(),
            "log_alpha": self.log_alpha.detach().clone(),
            "updates": self.updates,
        }

    def load_state_dict(self, state: dict, policy_only: bool = False) -> None:
        self.policy.load_state_dict(state["policy"])
        if policy_only:
            return
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.alpha_opt.load_state_dict(state["alpha_opt"])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        self.updates = int(state["updates"])
