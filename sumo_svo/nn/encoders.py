"""Element encoders and the observation encoder shared by the decision policy's actor and critics.

DeepSet (Zaheer et al. 2017, the paper's eq. for f(e)): f(e) = rho(sum over points xi of phi(xi)),
with a point mask so that padding never changes the output and the order of points (and of
elements) does not matter.

`ObservationEncoder` turns one agent's observation into tokens (vehicles: DeepSet 128-d + SVO
projection 32-d = 160-d; static polylines: 160-d), adds a learned type embedding to the keys and
lets the ego token attend over all tokens with multi-head attention (one query), as in the paper's
decision policy. Static polylines are encoded either
- "per_sample" (the paper): every agent's polylines in its own frame, P points each, or
- "per_network": each polyline once per network in its own frame, then placed relative to the ego
  by a pose embedding (as HiVT/QCNet do). Same inputs, far less work: the DeepSet runs over the E
  polylines of the map instead of B x S of them.
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from ..config import ModelConfig
from ..features import COORD_CLIP, LANE_WIDTH_SCALE, SVO_COLUMN

N_TYPES = 6  # ego, agent, background vehicle, centreline, sideline, route
VEHICLE_POINT_FEATURES = 6  # x, y, heading, speed, element_index, step_index (the svo goes in separately)
STATIC_POINT_FEATURES = 6  # x, y, heading, lane_width, element_index, point_index


def mlp(sizes: list[int], last_activation: bool = False) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2 or last_activation:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def register_static_table(module: nn.Module, static_table: dict[str, torch.Tensor]) -> None:
    """The map's polylines in their own frames as non-persistent buffers of `module` (fixed data, not
    parameters): table_points (E, P, 4), table_valid (E, P), table_kind (E,), point_index (P,)."""
    pts = static_table["points"]
    P = pts.shape[1]
    module.register_buffer("table_points", pts.float(), persistent=False)
    module.register_buffer("table_valid", static_table["valid"].bool(), persistent=False)
    module.register_buffer("table_kind", static_table["kind"].long(), persistent=False)
    module.register_buffer("point_index", torch.arange(P, dtype=torch.float32) / (P - 1), persistent=False)


def local_point_features(table_points: torch.Tensor, point_index: torch.Tensor, perception_range: float) -> torch.Tensor:
    """(E, P, 6) per-network features of the map's polylines: points in each polyline's own frame,
    normalised as the observation's (x, y by the range, heading by pi, lane width by LANE_WIDTH_SCALE)."""
    t = table_points
    E, P = t.shape[:2]
    return torch.stack(
        [t[..., 0] / perception_range, t[..., 1] / perception_range, t[..., 2] / math.pi, t[..., 3] / LANE_WIDTH_SCALE,
         torch.zeros(E, P, device=t.device), point_index.expand(E, P)], dim=-1)


class DeepSet(nn.Module):
    """Masked DeepSet over the points of each element: (..., P, F) with mask (..., P) -> (..., out)."""

    def __init__(self, in_features: int, hidden: int, out_features: int):
        super().__init__()
        self.phi = mlp([in_features, hidden, hidden], last_activation=True)
        self.rho = mlp([hidden, out_features, out_features])

    def forward(self, points: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        # Only the valid points go through phi (about half of them in a batch): they are gathered,
        # encoded and summed back into their elements with index_add, which equals the masked sum.
        *lead, P, n_features = points.shape
        flat = mask.reshape(-1).nonzero().squeeze(1)  # mask: bool, shape points.shape[:-1]
        h = self.phi(points.reshape(-1, n_features).index_select(0, flat))
        pooled = h.new_zeros(math.prod(lead), h.shape[-1])
        pooled.index_add_(0, flat // P, h)
        return self.rho(pooled.view(*lead, h.shape[-1]))


class FewQueryAttention(nn.Module):
    """Multi-head attention for a few queries over many tokens, the same function and parameters as
    `nn.MultiheadAttention(d, heads, batch_first=True)` (a test checks both agree), computed cheaply:

        score_h(t) = (Wq_h q + bq_h) . (Wk_h k_t + bk_h) / sqrt(d_h) = k_t . (Wk_h^T q_h) / sqrt(d_h) + const_h
        out_h      = sum_t a_h(t) (Wv_h v_t + bv_h)                  = Wv_h (sum_t a_h(t) v_t) + bv_h

    (const_h does not depend on t and cancels in the softmax; the weights a_h sum to one). The keys
    and values are never projected: with one query over T = 63 tokens this does h/d of the work.
    Equal up to float rounding; unlike torch, a query whose keys are all masked gets NaN (the ego
    token is always valid, so the encoder never asks for that).
    """

    def __init__(self, d: int, heads: int):
        super().__init__()
        self.d, self.heads = d, heads
        self.in_proj_weight = nn.Parameter(torch.empty(3 * d, d))
        self.in_proj_bias = nn.Parameter(torch.zeros(3 * d))
        self.out_proj = nn.Linear(d, d)
        nn.init.xavier_uniform_(self.in_proj_weight)  # as nn.MultiheadAttention
        nn.init.zeros_(self.out_proj.bias)

    def forward(self, query: torch.Tensor, keys: torch.Tensor, values: torch.Tensor, key_padding_mask: torch.Tensor) -> torch.Tensor:
        """query (B, Q, d), keys and values (B, T, d), key_padding_mask (B, T) True = ignore -> (B, Q, d)."""
        d, h = self.d, self.heads
        dh = d // h
        wq, wk, wv = self.in_proj_weight.split(d)
        bq, _, bv = self.in_proj_bias.split(d)
        B, Q = query.shape[:2]
        q = F.linear(query, wq, bq).view(B, Q, h, dh) / math.sqrt(dh)
        u = torch.einsum("bqhe,hed->bqhd", q, wk.view(h, dh, d))  # Wk_h^T q_h
        scores = torch.einsum("bqhd,btd->bqht", u, keys)
        scores = scores.masked_fill(key_padding_mask[:, None, None, :], float("-inf"))
        ctx = torch.einsum("bqht,btd->bqhd", scores.softmax(-1), values)
        out = torch.einsum("bqhd,hed->bqhe", ctx, wv.view(h, dh, d)) + bv.view(h, dh)
        return self.out_proj(out.reshape(B, Q, d))


class ObservationEncoder(nn.Module):
    """Observation batch -> (B, d_model) feature of the ego after attention (d_model = d_vehicle + d_svo).

    Inputs (torch, batch-first), as produced by `sumo_svo.tensors.policy_inputs`:
      vehicles (B, V, H, 7), vehicles_mask (B, V, H), vehicle_type (B, V), svo_in (B, V, 2) = [svo, known],
      static_id (B, S), static_pose (B, S, 4).
    """

    def __init__(self, cfg: ModelConfig, static_table: dict[str, torch.Tensor], perception_range: float):
        super().__init__()
        self.cfg = cfg
        d = cfg.d_vehicle + cfg.d_svo
        self.d_model = d
        self.vehicle_set = DeepSet(VEHICLE_POINT_FEATURES, cfg.point_hidden, cfg.d_vehicle)
        self.svo_proj = nn.Linear(2, cfg.d_svo)
        self.static_set = DeepSet(STATIC_POINT_FEATURES, cfg.point_hidden, d)
        if cfg.static_encoding == "per_network":
            self.pose_embed = mlp([4, cfg.point_hidden, d])
        self.type_embed = nn.Embedding(N_TYPES, d)
        if cfg.attention:
            self.attn = FewQueryAttention(d, cfg.heads)
        self.norm = nn.LayerNorm(d)
        self.range = float(perception_range)
        register_static_table(self, static_table)

    # -------------------------------------------------------------- static polylines
    def _local_point_features(self) -> torch.Tensor:
        return local_point_features(self.table_points, self.point_index, self.range)

    def ego_frame_static(self, static_id: torch.Tensor, static_pose: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Rebuild the observation's (B, S, P, 6) static point features and mask from ids and poses."""
        ids = static_id.clamp(min=0).long()
        pts = self.table_points[ids]  # (B, S, P, 4)
        valid = self.table_valid[ids] & (static_id >= 0).unsqueeze(-1)
        c, s = static_pose[..., 2:3], static_pose[..., 3:4]
        lx, ly = pts[..., 0] / self.range, pts[..., 1] / self.range
        x = (static_pose[..., 0:1] + c * lx - s * ly).clamp(-COORD_CLIP, COORD_CLIP)
        y = (static_pose[..., 1:2] + s * lx + c * ly).clamp(-COORD_CLIP, COORD_CLIP)
        heading = torch.remainder(pts[..., 2] + torch.atan2(s, c) + math.pi, 2 * math.pi) - math.pi
        S = static_id.shape[1]
        element_index = (torch.arange(S, device=pts.device, dtype=pts.dtype) / max(S - 1, 1)).view(1, S, 1)
        feats = torch.stack([x, y, heading / math.pi, pts[..., 3] / LANE_WIDTH_SCALE, element_index.expand_as(x),
                             self.point_index.expand_as(x)], dim=-1)
        return feats * valid.unsqueeze(-1), valid

    def static_tokens(self, static_id: torch.Tensor, static_pose: torch.Tensor) -> torch.Tensor:
        if self.cfg.static_encoding == "per_network":
            table = self.static_set(self._local_point_features(), self.table_valid)  # (E, d), once per forward
            return table[static_id.clamp(min=0).long()] + self.pose_embed(static_pose)
        feats, valid = self.ego_frame_static(static_id, static_pose)
        return self.static_set(feats, valid)

    # -------------------------------------------------------------- forward
    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        veh = obs["vehicles"]
        vmask = obs["vehicles_mask"]
        points = torch.cat([veh[..., :SVO_COLUMN], veh[..., SVO_COLUMN + 1:]], dim=-1)  # drop the svo column
        vehicle_tokens = torch.cat([self.vehicle_set(points, vmask), self.svo_proj(obs["svo_in"])], dim=-1)
        vehicle_valid = vmask.any(-1)
        tokens, valid = [vehicle_tokens], [vehicle_valid]
        types = [obs["vehicle_type"].long()]
        if self.cfg.use_map:
            sid = obs["static_id"]
            tokens.append(self.static_tokens(sid, obs["static_pose"]))
            valid.append(sid >= 0)
            types.append(self.table_kind[sid.clamp(min=0).long()] + 3)
        tokens_t = torch.cat(tokens, dim=1)  # (B, T, d)
        valid_t = torch.cat(valid, dim=1)
        type_t = torch.cat(types, dim=1)
        ego = tokens_t[:, :1]
        if self.cfg.attention:
            keys = tokens_t + self.type_embed(type_t)
            out = self.attn(ego, keys, tokens_t, key_padding_mask=~valid_t)
            feat = out[:, 0] + ego[:, 0]
        else:  # ablation "without attention": masked mean of all tokens
            w = valid_t.unsqueeze(-1).to(tokens_t.dtype)
            feat = (tokens_t * w).sum(1) / w.sum(1).clamp(min=1.0)
        return self.norm(feat)
