import numpy as np
import pytest
import torch

from sumo_svo.config import ModelConfig, SACConfig, TrainConfig
from sumo_svo.rl.buffer import ReplayBuffer, fill_with_random_episodes
from sumo_svo.errors import DeviceError
from sumo_svo.rl.sac import SAC
from sumo_svo.tensors import resolve_device

pytestmark = pytest.mark.sumo
TINY = ModelConfig(d_vehicle=12, d_svo=4, point_hidden=8, heads=2, head_hidden=32)


@pytest.fixture
def filled(make_env):
    env = make_env(scenario="bottleneck", n_agents=10, horizon=30)
    buf = ReplayBuffer(4000, env.cfg.observation, "truesvo")
    fill_with_random_episodes(env, buf, episodes=2)
    return env, buf


def test_buffer_rows_are_compact_and_rebuild_the_observation(make_env):
    from sumo_svo.methods import svo_inputs

    env = make_env(scenario="bottleneck", n_agents=10, horizon=30)
    buf = ReplayBuffer(4000, env.cfg.observation, "truesvo")
    assert buf.bytes_per_row < 3200  # ~3 KB per agent-transition: 10^6 of them fit in ~3 GB
    obs, _ = env.reset(seed=2)
    rows = buf.start_episode(obs)
    history = [(rows.copy(), {k: v.copy() for k, v in obs.items()}, None)]
    rng = np.random.default_rng(0)
    while not env.done:
        res = env.step(rng.uniform(-1, 1, (env.n, 2)) * [1.0, 0.2])
        before = rows.copy()
        buf.add_step(rows, np.zeros((env.n, 2)), res)
        history.append((rows.copy(), {k: v.copy() for k, v in res.obs.items()}, (before, res)))
    assert len(buf) == buf.transitions > 0
    for _, step_obs, made in history[1:]:
        before, res = made
        for i in np.flatnonzero(res.active):
            row, nxt = before[i], buf.next_row[before[i]]
            # The stored next row is this agent's observation after the step, rebuilt exactly (float16 features).
            assert np.array_equal(buf.obs["vehicles"][nxt], step_obs["vehicles"][i].astype(np.float16))
            for k in ("vehicles_mask", "vehicle_type", "static_id"):
                assert np.array_equal(buf.obs[k][nxt], step_obs[k][i].astype(buf.obs[k].dtype))
            assert buf.terminal[row] == res.terminated[i] and buf.reward[row] == np.float32(res.reward[i])
            assert buf.terms["own"][row] == np.float32(res.info["reward_terms"]["total"][i])
    # A sampled batch carries the method's SVO inputs as the environment's observation would give them.
    row0, obs0, _ = history[0]
    got = buf._gather(row0[:3], torch.device("cpu"))
    want = svo_inputs({k: obs0[k][:3] for k in obs0}, "truesvo")
    assert np.allclose(got["svo_in"].numpy(), want, atol=1e-3)
    assert set(buf.sample(64, np.random.default_rng(0), torch.device("cpu"))["terminal"].unique().tolist()) <= {0.0, 1.0}


def test_buffer_ring_drops_overwritten_transitions(make_env):
    env = make_env(scenario="bottleneck", n_agents=10, horizon=30)
    buf = ReplayBuffer(150, env.cfg.observation, "truesvo")
    fill_with_random_episodes(env, buf, episodes=2)
    assert buf.size == 150 and buf.transitions > 150
    live = np.flatnonzero(buf.has_next)
    order = (np.arange(150) - buf.pos) % 150  # age rank: 0 = oldest
    assert (order[buf.next_row[live]] > order[live]).all()  # every live transition points at a newer row


def test_critic_loss_falls_on_a_fixed_batch(filled):
    env, buf = filled
    torch.manual_seed(0)
    # gamma = 0: the target is the reward itself, so the regression has a fixed answer to converge to.
    cfg = TrainConfig(env=env.cfg, model=TINY, sac=SACConfig(lr=3e-3, gamma=0.0))
    sac = SAC(cfg, env.features.static_table(), torch.device("cpu"))
    batch = buf.sample(128, np.random.default_rng(1), torch.device("cpu"))
    first = sac.update(batch)["critic_loss"]
    losses = [sac.update(batch)["critic_loss"] for _ in range(300)]
    # single updates spike (the actor and temperature move too, and thread scheduling changes the float
    # rounding), so compare the mean of the last 20 with the first: it ends ~1000x lower, asserted 10x
    assert np.mean(losses[-20:]) < 0.1 * first
    assert sac.updates == 301


def test_sac_updates_are_deterministic(filled):  # D6
    env, buf = filled
    params = []
    for _ in range(2):
        torch.manual_seed(3)
        sac = SAC(TrainConfig(env=env.cfg, model=TINY), env.features.static_table(), torch.device("cpu"))
        rng = np.random.default_rng(5)
        for _ in range(20):
            sac.update(buf.sample(32, rng, torch.device("cpu")))
        params.append([p.detach().clone() for p in sac.policy.parameters()])
    assert all(torch.equal(a, b) for a, b in zip(*params))


def test_paper_layout_has_separate_encoders(filled):
    env, _ = filled
    paper = SAC(TrainConfig(env=env.cfg, model=ModelConfig(**{**TINY.__dict__, "static_encoding": "per_sample", "shared_encoder": False})),
                env.features.static_table(), torch.device("cpu"))
    shared = SAC(TrainConfig(env=env.cfg, model=TINY), env.features.static_table(), torch.device("cpu"))
    assert paper.policy.actor_encoder is not None and paper.policy.critic.encoder2 is not None
    assert shared.policy.actor_encoder is None and shared.policy.critic.encoder2 is None


@pytest.mark.parametrize("name", ["cuda:7", "tpu", "cuda"])
def test_unavailable_devices_are_refused_clearly(name):  # V1, V2
    if name == "cuda" and torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    with pytest.raises(DeviceError, match=name.split(":")[0]):
        resolve_device(name)
