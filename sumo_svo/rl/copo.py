"""CoPO (Peng et al., NeurIPS 2021) off-policy, on this project's SAC: the derivation is docs/copo.md.

Every agent carries a local coordination factor (LCF) phi_i = clip(mu + sigma eps_i, -1, 1), eps_i ~ N(0, 1)
drawn per agent and episode (the learner's per-transition field "lcf_eps"), with learnable mu = tanh(p0)
and sigma = exp(clip(p1, -7, 0)): the original's range, angle pi/2 phi in [-90, 90] degrees (phi < 0:
competitive), so that its start mu = 0 (selfish) lies inside the range and not on a clip edge where half
the draws carry no gradient. The agent sees its phi in its own SVO slot ([phi, 1]) and nobody's SVO.

- Critics on the shared encoder: twin Q^ego on the own reward r_i (SAC's soft target), Q^N on the neighbour
  mean r^N_i and Q^G on the global mean r^G (the replay memory's "neighbour_mean" and "global_mean" terms).
- Local coordination, the actor: alpha log pi - [cos(pi/2 phi) Q^ego + sin(pi/2 phi) k Q^N], k =
  std(Q^ego) / std(Q^N) over the batch (detached, clamped to [0.1, 10]): the two objectives at one scale,
  that of Q^ego, so that at phi = 0 the actor loss is SAC's on the own reward.
- Global coordination, the LCF: first-order meta-gradient through the actor step. With g = grad_theta
  E[Q^G(s, pi_theta(s))] and the actor gradient G(phi) = grad_theta L_pi(theta; phi), one step theta - eta G
  changes E[Q^G] by -eta g . G(phi), so (p0, p1) descend L_lcf = g . G(phi(p0, p1)) (Adam, copo.lcf_lr),
  their gradient averaged over `copo.lcf_update_every` updates per LCF step (Adam moves a parameter about lr
  per step whatever the gradient's size, so the number of steps bounds how far mu can go).
  phi enters G through the coordination weights (the actor's input holds it detached), as in the original,
  where the LCF enters the PPO objective through the advantage mixing.
"""
from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ..config import ConfigError, TrainConfig
from ..errors import IncompatibleCheckpointError
from ..nn.decision import DecisionPolicy, QHead
from .sac import SAC

SIGMA_CLIP = (-7.0, 0.0)
"""Bounds of p1: sigma in [~1e-3, 1] (the original's (-20, 2) allows sigma up to 7.4, wider than the range)."""
Q_SCALE = (0.1, 10.0)
"""Bounds of k = std(Q^ego) / std(Q^N), so that a near-constant Q^N (early training, lone agents) is not
amplified into noise."""


class LCF(nn.Module):
    """The LCF distribution N(mu, sigma), mu = tanh(p0), sigma = exp(clip(p1)); phi clipped to [-1, 1]."""

    def __init__(self, mu: float = 0.0, sigma: float = 0.1):
        super().__init__()
        self.p0 = nn.Parameter(torch.tensor(math.atanh(mu)))
        self.p1 = nn.Parameter(torch.tensor(math.log(sigma)))

    @property
    def mu(self) -> torch.Tensor:
        return torch.tanh(self.p0)

    @property
    def sigma(self) -> torch.Tensor:
        return torch.exp(torch.clamp(self.p1, *SIGMA_CLIP))

    def phi(self, eps: torch.Tensor) -> torch.Tensor:
        """The LCF of standard-normal draws `eps`, differentiable in (p0, p1) where not clipped."""
        return torch.clamp(self.mu + self.sigma * eps, -1.0, 1.0)


def coordination_weights(phi: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    angle = 0.5 * math.pi * phi
    return torch.cos(angle), torch.sin(angle)


def lcf_meta_step(params: list[torch.Tensor], actor_loss: torch.Tensor, global_objective: torch.Tensor,
                  lcf_params: list[torch.Tensor]) -> tuple[list[torch.Tensor], torch.Tensor, list[torch.Tensor]]:
    """The first-order meta-gradient of the global objective through one actor step.

    `actor_loss` L_pi(theta; phi) depends on the LCF parameters through phi; `global_objective` J^G(theta)
    does not. Returns (the actor's gradient G = grad_theta L_pi, detached; L_lcf = g . G with g = grad_theta
    J^G; grad of L_lcf in `lcf_params`). Descending L_lcf raises J^G after the actor step theta - eta G."""
    g = torch.autograd.grad(global_objective, params, retain_graph=True, allow_unused=True)
    grads = torch.autograd.grad(actor_loss, params, create_graph=True, allow_unused=True)
    terms = [(gi.detach() * Gi).sum() for gi, Gi in zip(g, grads) if gi is not None and Gi is not None]
    lcf_loss = torch.stack(terms).sum() if terms else actor_loss.new_zeros(())
    lcf_grads = torch.autograd.grad(lcf_loss, lcf_params, allow_unused=True) if lcf_loss.requires_grad else [None] * len(lcf_params)
    lcf_grads = [torch.zeros_like(p) if gr is None else gr for p, gr in zip(lcf_params, lcf_grads)]
    actor_grads = [torch.zeros_like(p) if Gi is None else Gi.detach() for p, Gi in zip(params, grads)]
    return actor_grads, lcf_loss.detach(), lcf_grads


class CoPO(SAC):
    """The learner of `--method copo` (rl/learner.py's protocol)."""

    loss_names = ("alpha", "critic_loss", "actor_loss", "lcf_mu", "lcf_sigma", "lcf_loss")
    transition_fields = {"lcf_eps": np.float32}

    def __init__(self, cfg: TrainConfig, static_table: dict[str, np.ndarray], device: torch.device):
        rew = cfg.env.reward
        if rew.no_neighbour != "zero" or rew.include_self:
            raise ConfigError(f"copo learns the neighbour reward as the original defines it, the mean reward of the other "
                              f"agents within d and 0 with none: it needs env.reward.no_neighbour=zero (got "
                              f"{rew.no_neighbour!r}) and env.reward.include_self=false (got {rew.include_self}); "
                              "`sumo-svo train --method copo` sets both (methods.training_env_settings)")
        super().__init__(cfg, static_table, device)
        d, hidden = self.policy.critic.encoder.d_model, cfg.model.head_hidden
        self.heads = nn.ModuleDict({"qn": QHead(d, hidden), "qg": QHead(d, hidden)}).to(device)
        self.target_heads = nn.ModuleDict({"qn": QHead(d, hidden), "qg": QHead(d, hidden)}).to(device)
        self.target_heads.load_state_dict(self.heads.state_dict())
        for p in self.target_heads.parameters():
            p.requires_grad_(False)
        self.critic_params = list(self.policy.critic.parameters()) + list(self.heads.parameters())
        self.critic_opt = torch.optim.Adam(self.critic_params, lr=cfg.sac.lr)
        self.lcf = LCF(cfg.copo.lcf_init_mu, cfg.copo.lcf_init_sigma).to(device)
        self.lcf_opt = torch.optim.Adam(self.lcf.parameters(), lr=cfg.copo.lcf_lr)
        self._lcf_grads = [torch.zeros_like(p) for p in self.lcf.parameters()]  # summed since the last LCF step
        self._lcf_count = 0

    # -------------------------------------------------------------- the LCF at acting time
    def episode_extras(self, env, rng: np.random.Generator) -> dict[str, np.ndarray]:
        return {"lcf_eps": rng.standard_normal(env.n).astype(np.float32)}

    def ego_values(self, extras: dict[str, np.ndarray]) -> np.ndarray:
        with torch.no_grad():
            return self.lcf.phi(torch.as_tensor(extras["lcf_eps"], device=self.device)).cpu().numpy()

    def ego_spec(self) -> str:
        return f"lcf:{float(self.lcf.mu.detach()):.6g},{float(self.lcf.sigma.detach()):.6g}"

    # -------------------------------------------------------------- the update
    @staticmethod
    def _with_lcf(obs: dict[str, torch.Tensor], phi: torch.Tensor) -> dict[str, torch.Tensor]:
        svo_in = obs["svo_in"].clone()
        svo_in[:, 0, 0] = phi
        svo_in[:, 0, 1] = 1.0
        return {**obs, "svo_in": svo_in}

    def update(self, batch: dict) -> dict[str, float]:
        sac, pol = self.cfg.sac, self.policy
        terms, terminal, action = batch["reward_terms"], batch["terminal"], batch["action"]
        phi = self.lcf.phi(batch["extras"]["lcf_eps"])  # carries the LCF graph
        obs = self._with_lcf(batch["obs"], phi.detach())
        next_obs = self._with_lcf(batch["next_obs"], phi.detach())  # the same agent, the same episode
        alpha = self.log_alpha.exp().detach()
        not_done = sac.gamma * (1.0 - terminal)

        with torch.no_grad():
            target_feats, next_action, soft_value = self._next_state(next_obs, alpha)
            y_ego = terms["own"] + not_done * soft_value
            y_n = terms["neighbour_mean"] + not_done * self.target_heads["qn"](target_feats[0], next_action)
            y_g = terms["global_mean"] + not_done * self.target_heads["qg"](target_feats[0], next_action)

        feats = pol.critic.features(obs)
        q1, q2 = pol.critic(action=action, feats=feats)
        qn, qg = self.heads["qn"](feats[0], action), self.heads["qg"](feats[0], action)
        critic_loss = F.mse_loss(q1, y_ego) + F.mse_loss(q2, y_ego) + F.mse_loss(qn, y_n) + F.mse_loss(qg, y_g)
        self._step(self.critic_opt, critic_loss, self.critic_params)

        # Actor (local coordination) and LCF (global coordination) from one forward.
        detached = (feats[0].detach(), feats[1].detach())
        pi_action, log_prob = pol.actor(pol.actor_features(obs, critic_feat=feats[0]))
        pq1, pq2 = pol.critic(action=pi_action, feats=detached)
        q_ego = torch.min(pq1, pq2)
        q_n = self.heads["qn"](detached[0], pi_action)
        scale = (q_ego.detach().std(unbiased=False) / (q_n.detach().std(unbiased=False) + 1e-6)).clamp(*Q_SCALE)
        w_ego, w_n = coordination_weights(phi)
        actor_loss = (alpha * log_prob - (w_ego * q_ego + w_n * scale * q_n)).mean()
        global_objective = self.heads["qg"](detached[0], pi_action).mean()
        params = pol.actor_parameters()
        actor_grads, lcf_loss, lcf_grads = lcf_meta_step(params, actor_loss, global_objective, list(self.lcf.parameters()))
        self.actor_opt.zero_grad(set_to_none=True)
        for p, gr in zip(params, actor_grads):
            p.grad = gr
        if sac.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(params, sac.grad_clip)
        self.actor_opt.step()
        for acc, gr in zip(self._lcf_grads, lcf_grads):
            acc.add_(gr)
        self._lcf_count += 1
        if self._lcf_count >= self.cfg.copo.lcf_update_every:
            self.lcf_opt.zero_grad(set_to_none=True)
            for p, acc in zip(self.lcf.parameters(), self._lcf_grads):
                p.grad = acc / self._lcf_count
            self.lcf_opt.step()
            for acc in self._lcf_grads:
                acc.zero_()
            self._lcf_count = 0

        self._update_temperature(log_prob)
        self._follow_targets([(pol.critic, pol.critic_target), (self.heads, self.target_heads)])
        self.updates += 1
        return {
            "critic_loss": float(critic_loss.detach()),
            "actor_loss": float(actor_loss.detach()),
            "alpha": float(alpha),
            "lcf_mu": float(self.lcf.mu.detach()),
            "lcf_sigma": float(self.lcf.sigma.detach()),
            "lcf_loss": float(lcf_loss),
            "q": float(q1.detach().mean()),
            "entropy": float(-log_prob.detach().mean()),
        }

    # -------------------------------------------------------------- state
    def state_dict(self) -> dict:
        return super().state_dict() | {"heads": self.heads.state_dict(), "target_heads": self.target_heads.state_dict(),
                                       "lcf": self.lcf.state_dict(), "lcf_opt": self.lcf_opt.state_dict(),
                                       "lcf_grads": [g.clone() for g in self._lcf_grads], "lcf_count": self._lcf_count}

    def load_state_dict(self, state: dict, policy_only: bool = False) -> None:
        missing = [k for k in ("heads", "target_heads", "lcf", *(() if policy_only else ("lcf_opt", "lcf_grads", "lcf_count")))
                   if k not in state]
        if missing:
            raise IncompatibleCheckpointError(f"this CoPO checkpoint lacks {', '.join(missing)} (saved by an earlier version "
                                              "of the learner): train the run anew (without --resume; --force replaces the folder)")
        super().load_state_dict(state, policy_only)
        self.heads.load_state_dict(state["heads"])
        self.target_heads.load_state_dict(state["target_heads"])
        self.lcf.load_state_dict(state["lcf"])
        if not policy_only:
            self.lcf_opt.load_state_dict(state["lcf_opt"])
            with torch.no_grad():
                for acc, saved in zip(self._lcf_grads, state["lcf_grads"]):
                    acc.copy_(saved)
            self._lcf_count = int(state["lcf_count"])
