"""The recognition policy (stage 2): estimates the SVO of every learned agent in an agent's view.

Inputs: one agent's recognition observation (the decision observation without the svo column) and its
own true SVO (which the ego knows). Separate DeepSet encoders for the ego (its 10-step history, plus a
projection of its own SVO), the other vehicles and the static polylines make tokens of width d; a learned
type embedding is added to the keys; one multi-head attention layer with the neighbours' tokens as
queries and all tokens as keys and values; an MLP decoder gives one number per vehicle slot, squashed to
[0, 1] by a sigmoid (the authors' code squashes with tanh to (-1, 1) although SVOs live in [0, 1]).

Variants (`RecognitionModelConfig.variant`):
- "full":         as above;
- "wo-map":       the keys and values are the ego, the other vehicles and the agent's own route
                  polylines only (no lane centrelines, no road boundaries);
- "wo-attention": trajectories only: a per-neighbour MLP on that neighbour's own history (no ego, no
                  map, no interaction).

Vehicle points enter as [x, y, heading, speed, step_index]: the slot index column of the observation is
left out, so the network is invariant to the order of the neighbour slots (permuting them permutes the
outputs the same way). Padding never changes an output (masked DeepSets, masked attention).
"""
from __future__ import annotations

import torch
from torch import nn

from ..config import RecognitionModelConfig
from ..features import AGENT
from ..scenario import ROUTE
from .encoders import (N_TYPES, STATIC_POINT_FEATURES, DeepSet, FewQueryAttention, local_point_features, mlp,
                       register_static_table)

RECOG_POINT_COLUMNS = (0, 1, 2, 3, 5)
"""Columns of the recognition view's vehicle points fed to the network: x, y, heading, speed, step_index."""


class RecognitionNetwork(nn.Module):
    """obs -> (B, V) estimated SVO per vehicle slot in [0, 1] (meaningful where target_mask(obs) is True).

    obs (torch): vehicles (B, V, H, 6) recognition view, vehicles_mask (B, V, H), vehicle_type (B, V),
    static_id (B, S), static_pose (B, S, 4), own_svo (B,).
    """

    def __init__(self, cfg: RecognitionModelConfig, static_table: dict[str, torch.Tensor], perception_range: float,
                 history: int):
        super().__init__()
        self.cfg = cfg.validate()
        d, hid = cfg.d_token, cfg.point_hidden
        n_in = len(RECOG_POINT_COLUMNS)
        self.range = float(perception_range)
        if cfg.variant == "wo-attention":
            self.trajectory = mlp([history * (n_in + 1), cfg.decoder_hidden, cfg.decoder_hidden, 1])
            return
        self.ego_set = DeepSet(n_in, hid, d)
        self.svo_proj = nn.Linear(1, d)
        self.agent_set = DeepSet(n_in, hid, d)
        self.static_set = DeepSet(STATIC_POINT_FEATURES, hid, d)
        self.pose_embed = mlp([4, hid, d])
        self.type_embed = nn.Embedding(N_TYPES, d)
        self.attn = FewQueryAttention(d, cfg.heads)
        self.norm = nn.LayerNorm(d)
        self.decoder = mlp([2 * d, cfg.decoder_hidden, cfg.decoder_hidden, 1])
        register_static_table(self, static_table)

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        veh = obs["vehicles"][..., list(RECOG_POINT_COLUMNS)]
        vmask = obs["vehicles_mask"]
        if self.cfg.variant == "wo-attention":
            x = torch.cat([veh * vmask.unsqueeze(-1), vmask.unsqueeze(-1).to(veh.dtype)], -1)
            return torch.sigmoid(self.trajectory(x.flatten(2)).squeeze(-1))
        vtype = obs["vehicle_type"].long()
        B, V = vtype.shape
        ego = self.ego_set(veh[:, :1], vmask[:, :1])[:, 0] + self.svo_proj(obs["own_svo"].view(B, 1).float())
        others = self.agent_set(veh[:, 1:], vmask[:, 1:])
        tokens = [ego.unsqueeze(1), others]
        valid = [vmask.any(-1)]
        types = [vtype]
        sid = obs["static_id"].long()
        table = self.static_set(local_point_features(self.table_points, self.point_index, self.range), self.table_valid)
        kind = self.table_kind[sid.clamp(min=0)]
        static_valid = sid >= 0
        if self.cfg.variant == "wo-map":
            static_valid = static_valid & (kind == ROUTE)
        tokens.append(table[sid.clamp(min=0)] + self.pose_embed(obs["static_pose"].float()))
        valid.append(static_valid)
        types.append(kind + 3)
        tokens_t = torch.cat(tokens, 1)
        valid_t = torch.cat(valid, 1)
        keys = tokens_t + self.type_embed(torch.cat(types, 1))
        queries = tokens_t[:, :V]  # every vehicle slot asks; only the targets' answers are used
        ctx = self.attn(queries, keys, tokens_t, key_padding_mask=~valid_t)
        h = self.norm(ctx + queries)
        return torch.sigmoid(self.decoder(torch.cat([h, queries], -1)).squeeze(-1))


def target_mask(vehicle_type: torch.Tensor, vehicles_mask: torch.Tensor) -> torch.Tensor:
    """(B, V) bool: the slots whose SVO is estimated (learned agents in view, never the ego or background)."""
    return (vehicle_type == AGENT) & vehicles_mask.any(-1)

