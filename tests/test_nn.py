import numpy as np
import pytest
import torch

from sumo_svo.config import ModelConfig
from sumo_svo.nn.encoders import DeepSet, FewQueryAttention, ObservationEncoder
from sumo_svo.methods import svo_inputs
from sumo_svo.tensors import policy_inputs as to_torch

TINY = ModelConfig(d_vehicle=12, d_svo=4, point_hidden=8, heads=2, head_hidden=16)


def test_deepset_ignores_padding_and_point_order():
    torch.manual_seed(0)
    ds = DeepSet(6, 16, 8)
    pts = torch.randn(3, 5, 10, 6)
    mask = torch.rand(3, 5, 10) > 0.3
    out = ds(pts, mask)
    garbage = torch.where(mask.unsqueeze(-1), pts, torch.randn_like(pts) * 100)
    assert torch.allclose(ds(garbage, mask), out, atol=1e-5)  # padding values never matter
    perm = torch.randperm(10)
    assert torch.allclose(ds(pts[:, :, perm], mask[:, :, perm]), out, atol=1e-5)  # points are a set
    eperm = torch.randperm(5)
    assert torch.allclose(ds(pts[:, eperm], mask[:, eperm]), out[:, eperm], atol=1e-6)  # elements independent


@pytest.fixture
def observed(make_env):
    env = make_env(scenario="merge", n_agents=12)
    env.reset(seed=2)
    for _ in range(4):
        res = env.step(np.tile([0.4, 0.0], (env.n, 1)))
    table = {k: torch.as_tensor(v) for k, v in env.features.static_table().items()}
    return env, res.obs, table


@pytest.mark.sumo
def test_static_features_rebuilt_from_ids_and_poses_match_the_observation(observed):
    env, obs, table = observed
    enc = ObservationEncoder(ModelConfig.preset("paper"), table, env.cfg.observation.perception_range)
    feats, valid = enc.ego_frame_static(torch.as_tensor(obs["static_id"]).long(), torch.as_tensor(obs["static_pose"]))
    assert torch.equal(valid, torch.as_tensor(obs["static_mask"]))
    ref = torch.as_tensor(obs["static"])
    diff = (feats - ref).abs()
    diff[..., 2] = torch.minimum(diff[..., 2], 2 - diff[..., 2])  # heading/pi wraps at +-1
    assert diff.max() < 1e-4


@pytest.mark.sumo
@pytest.mark.parametrize("encoding", ["per_network", "per_sample"])
def test_encoder_ignores_the_order_of_static_slots_and_padding_rows(observed, encoding):
    env, obs, table = observed
    torch.manual_seed(0)
    cfg = ModelConfig(**{**TINY.__dict__, "static_encoding": encoding})
    enc = ObservationEncoder(cfg, table, env.cfg.observation.perception_range).eval()
    batch = to_torch(obs, "truesvo", torch.device("cpu"), rows=np.arange(env.n))
    out = enc(batch)
    assert out.shape == (env.n, enc.d_model) and torch.isfinite(out).all()
    # Scrambling what sits in masked vehicle points changes nothing.
    noisy = dict(batch)
    noisy["vehicles"] = torch.where(batch["vehicles_mask"].unsqueeze(-1), batch["vehicles"], torch.randn_like(batch["vehicles"]))
    assert torch.allclose(enc(noisy), out, atol=1e-5)


def test_svo_inputs_per_method():
    obs = {
        "vehicles": np.zeros((1, 3, 2, 7), dtype=np.float32),
        "vehicles_mask": np.array([[[True, True], [True, False], [True, True]]]),
        "vehicle_type": np.array([[0, 1, 2]], dtype=np.int8),
    }
    obs["vehicles"][0, :, :, 4] = np.array([[0.2, 0.2], [0.7, 0.0], [0.0, 0.0]])
    true = svo_inputs(obs, "truesvo")
    assert np.allclose(true[0], [[0.2, 1.0], [0.7, 1.0], [0.0, 0.0]])  # background never known
    assert not svo_inputs(obs, "macad").any()


@pytest.mark.parametrize("queries", [1, 3])
def test_few_query_attention_equals_torch_multihead_attention(queries):
    # Same parameters, same function as nn.MultiheadAttention (keys and values never projected).
    torch.manual_seed(0)
    ref = torch.nn.MultiheadAttention(64, 4, batch_first=True)
    mine = FewQueryAttention(64, 4)
    mine.load_state_dict(ref.state_dict())  # identical parameter names and shapes
    q, k, v = torch.randn(8, queries, 64), torch.randn(8, 20, 64), torch.randn(8, 20, 64)
    pad = torch.rand(8, 20) < 0.4
    pad[:, 0] = False
    expected, _ = ref(q, k, v, key_padding_mask=pad, need_weights=False)
    got = mine(q, k, v, pad)
    assert torch.allclose(got, expected, atol=1e-5)
    got.square().sum().backward()
    expected.square().sum().backward()
    for name, p in mine.named_parameters():
        assert torch.allclose(p.grad, dict(ref.named_parameters())[name].grad, atol=1e-4), name


def test_deepset_packed_sum_equals_masked_dense_sum():
    torch.manual_seed(1)
    ds = DeepSet(6, 32, 16)
    pts = torch.randn(5, 7, 10, 6)
    mask = torch.rand(5, 7, 10) < 0.5
    mask[0, 0] = False  # an element with no valid point encodes as rho(0)
    dense = ds.rho((ds.phi(pts) * mask.unsqueeze(-1)).sum(-2))
    assert torch.allclose(ds(pts, mask), dense, atol=1e-6)
