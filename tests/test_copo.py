"""CoPO off-policy (rl/copo.py): the LCF meta-gradient on a constructed case, the team reward terms on a
hand-computed step, the ego input (the agent's own LCF in its SVO slot), and training through the seam with
an exact resume."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from sumo_svo import checkpoint as ckpt
from sumo_svo.errors import ConfigError
from sumo_svo.methods import get_method, svo_inputs, training_env_settings
from sumo_svo.reward import svo_mix, team_terms
from sumo_svo.rl.copo import LCF, coordination_weights, lcf_meta_step
from sumo_svo.svo_sources import parse_ego


def _toy(global_target: float, mu: float = 0.5, steps: int = 1):
    """One actor parameter theta (the action), an ego objective that wants theta = -1, a neighbour objective
    that wants theta = +1 and a global objective J^G = -(theta - global_target)^2. Returns the LCF's mu
    after `steps` meta-steps and J^G after the same number of actor steps, with and without them."""
    theta = torch.tensor(0.0, requires_grad=True)
    lcf = LCF(mu=mu, sigma=0.05)
    opt = torch.optim.SGD(lcf.parameters(), lr=0.05)
    eps = torch.linspace(-1.0, 1.0, 9)
    for _ in range(steps):
        w_ego, w_n = coordination_weights(lcf.phi(eps))
        actor_loss = (w_ego * (theta + 1) ** 2 + w_n * (theta - 1) ** 2).mean()
        j_global = -(theta - global_target) ** 2
        grads, lcf_loss, lcf_grads = lcf_meta_step([theta], actor_loss, j_global, list(lcf.parameters()))
        opt.zero_grad()
        for p, g in zip(lcf.parameters(), lcf_grads):
            p.grad = g
        opt.step()
    return float(lcf.mu.detach()), grads[0]


@pytest.mark.parametrize("target, direction", [(1.0, +1), (-1.0, -1)])
def test_the_lcf_moves_towards_the_objective_the_global_reward_shares(target, direction):
    # Global reward like the neighbours' (target +1): more coordination (mu up); like the ego's: less.
    mu, _ = _toy(target)
    assert np.sign(mu - 0.5) == direction


def test_the_meta_step_raises_the_global_objective_of_the_updated_policy():
    # J^G after one actor step theta - eta G(phi): higher from the LCF the meta-step chose than from the old.
    def global_after_actor_step(mu: float) -> float:
        eps = torch.linspace(-1.0, 1.0, 9)
        theta = torch.tensor(0.0, requires_grad=True)
        w_ego, w_n = coordination_weights(LCF(mu=mu, sigma=0.05).phi(eps).detach())
        loss = (w_ego * (theta + 1) ** 2 + w_n * (theta - 1) ** 2).mean()
        (g,) = torch.autograd.grad(loss, [theta])
        return -float(((theta.detach() - 0.1 * g) - 1.0) ** 2)

    mu_after, _ = _toy(1.0, mu=0.3, steps=5)
    assert mu_after > 0.3
    assert global_after_actor_step(mu_after) > global_after_actor_step(0.3)


def test_the_actor_gradient_of_the_meta_step_is_the_plain_gradient():
    theta = torch.tensor(0.3, requires_grad=True)
    lcf = LCF(mu=0.4, sigma=0.1)
    w_ego, w_n = coordination_weights(lcf.phi(torch.zeros(1)))
    loss = (w_ego * (theta + 1) ** 2 + w_n * (theta - 1) ** 2).mean()
    grads, _, _ = lcf_meta_step([theta], loss, -(theta - 1) ** 2, list(lcf.parameters()))
    w = 0.5 * math.pi * 0.4
    assert float(grads[0]) == pytest.approx(math.cos(w) * 2 * 1.3 + math.sin(w) * 2 * (0.3 - 1), rel=1e-5)


def test_the_lcf_starts_as_the_original_inside_its_range():
    lcf = LCF()  # mu = tanh(0) = 0 (selfish), sigma = 0.1, phi in [-1, 1] as the original's
    assert float(lcf.mu.detach()) == 0.0 and float(lcf.sigma.detach()) == pytest.approx(0.1)
    phi = lcf.phi(torch.tensor([-3.0, 0.0, 2.0, 50.0, -50.0]))
    assert phi.tolist() == pytest.approx([-0.3, 0.0, 0.2, 1.0, -1.0])
    # At the start every draw carries a gradient (none sits on a clip edge): the dead zone of a [0, 1] range
    # at mu = 0, where half the draws are clipped to 0, does not exist.
    phi[:3].sum().backward()
    assert float(lcf.p0.grad) != 0.0 and float(lcf.p1.grad) != 0.0


def test_team_terms_on_a_hand_computed_three_agent_step():
    r = np.array([1.0, 2.0, 4.0])
    nbr = np.array([[0, 1, 0], [1, 0, 0], [0, 0, 0]], dtype=bool)  # 0 and 1 within d, 2 alone
    terms = team_terms(r, nbr, np.array([True, True, True]))
    assert terms["group_mean"].tolist() == pytest.approx([1.5, 1.5, 4.0])
    assert terms["global_mean"].tolist() == pytest.approx([7 / 3] * 3)
    # With the own penalty paid in full (reward.own_penalty="full"): agent 0 crashed (c = -5 inside r = 1 - 5).
    crashed = np.array([-4.0, 2.0, 4.0])
    c = np.array([-5.0, 0.0, 0.0])
    terms = team_terms(crashed, nbr, np.array([True, True, True]), own_penalty=c)
    assert terms["group_mean"].tolist() == pytest.approx([(2.0 + 1.0) / 2 - 5.0, (-4.0 + 2.0) / 2, 4.0])
    assert terms["global_mean"].tolist() == pytest.approx([2 / 3] * 3)  # the global mean is never altered
    # It is svo_mix at phi = 1 with the agent in its own set.
    mixed, _ = svo_mix(crashed, np.ones(3), nbr, own_penalty=c, include_self=True)
    assert mixed.tolist() == pytest.approx(terms["group_mean"].tolist())
    # CoPO's neighbour reward: the neighbours' mean, 0 with none (no_neighbour="zero").
    _, r_nei = svo_mix(r, np.zeros(3), nbr, no_neighbour="zero")
    assert r_nei.tolist() == pytest.approx([2.0, 1.0, 0.0])
    # An agent that does not act this step gets 0 and is not in the global mean.
    terms = team_terms(r, np.zeros((3, 3), dtype=bool), np.array([True, True, False]))
    assert terms["global_mean"].tolist() == pytest.approx([1.5, 1.5, 0.0])


@pytest.mark.sumo
def test_the_environment_reports_the_global_mean_over_acting_agents(make_env):
    env = make_env(scenario="merge", n_agents=6)
    env.reset(seed=4)
    res = env.step(np.zeros((6, 2)))
    terms = res.info["reward_terms"]
    acting = res.active
    assert terms["global_mean"][acting] == pytest.approx(np.full(acting.sum(), terms["total"][acting].mean()))


def test_the_ego_input_draws_per_episode_and_fills_the_ego_slot():
    ego = parse_ego("lcf:0.3,0.2")
    ego.reset(7)
    a = ego.values(5).copy()
    assert ego.values(5) is ego._values  # one draw per episode
    ego.reset(7)
    assert np.array_equal(ego.values(5), a) and ((a >= -1) & (a <= 1)).all()
    ego.reset(8)
    assert not np.array_equal(ego.values(5), a)
    assert parse_ego(None) is None
    for bad in ("lcf:0.3", "normal:0.3,0.1", "lcf:a,b", "lcf:0.3,-1"):
        with pytest.raises(ConfigError, match="lcf:MU,SIGMA"):
            parse_ego(bad)
    # The ego slot holds [phi, 1] and the neighbour slots stay [0, 0]: CoPO sees nobody's SVO.
    obs = {"vehicle_type": np.array([[0, 1, 2]]), "vehicles_mask": np.ones((1, 3, 10), dtype=bool),
           "vehicles": np.full((1, 3, 10, 8), 0.7, dtype=np.float32)}
    out = svo_inputs(obs, "copo", ego=np.array([0.42]))
    np.testing.assert_allclose(out[0], [[0.42, 1.0], [0.0, 0.0], [0.0, 0.0]], rtol=1e-6)


def test_copo_is_registered_with_the_originals_neighbour_rule():
    m = get_method("copo")
    assert not m.ego_svo and m.training_source == "none" and m.learner == "sumo_svo.rl.copo:CoPO"
    pinned = ["env.reward.no_neighbour=zero", "env.reward.include_self=false"]
    assert training_env_settings(m, "bottleneck") == pinned and training_env_settings(m, "some/new-scenario") == pinned


def test_copo_refuses_a_neighbour_rule_other_than_the_originals():
    """r^N is the mean reward of the *other* agents within d, 0 with none: a config that would feed the
    neighbour critic the ego's own reward (no_neighbour=self, or include_self) is refused, naming the fix."""
    from tests.test_learner import tiny

    from sumo_svo.config import apply_overrides
    from sumo_svo.features import FeatureBuilder
    from sumo_svo.rl.learner import build_learner
    from sumo_svo.scenario import load_scenario

    table = None
    for bad in (["env.reward.no_neighbour=self"], ["env.reward.no_neighbour=zero", "env.reward.include_self=true"]):
        cfg = apply_overrides(tiny("copo", 1), bad).validate()
        table = table or FeatureBuilder(load_scenario("bottleneck"), cfg.env.observation, cfg.env.vehicle).static_table()
        with pytest.raises(ConfigError, match="no_neighbour=zero.*include_self=false.*--method copo"):
            build_learner(get_method("copo"), cfg, table, torch.device("cpu"))


@pytest.mark.sumo
def test_copo_trains_records_its_lcf_and_resumes_exactly(tmp_path):
    from tests.test_learner import tiny

    from sumo_svo.evaluate import checkpoint_policy
    from sumo_svo.env import SVOEnv
    from sumo_svo.rl.trainer import Trainer

    from sumo_svo.config import apply_overrides

    def cfg(steps):
        c = apply_overrides(tiny("copo", steps), training_env_settings(get_method("copo"), "bottleneck"))
        c.copo.lcf_update_every = 5  # several LCF steps within the tiny budget
        return c

    straight = Trainer(cfg(90), tmp_path / "straight", progress=False)
    summary = straight.run()
    assert summary["updates"] > 0
    rows = [r for r in open(tmp_path / "straight" / "train.csv") if not r.startswith("#")]
    header = rows[0].strip().split(",")
    assert {"lcf_mu", "lcf_sigma", "lcf_loss"} <= set(header)
    _, manifest = ckpt.load(tmp_path / "straight" / "final.pt")
    spec = parse_ego(manifest["ego_input"])
    assert spec.sigma > 0 and spec.mu == pytest.approx(float(straight.learner.lcf.mu.detach()), abs=1e-5)

    # Interrupted at 50 decisions (in the middle of an episode of 20), resumed to 90: the same networks and
    # LCF (the resumed episode keeps the coordination factors it started with, though the LCF moved since).
    Trainer(cfg(50), tmp_path / "split", progress=False).run()
    state, _ = ckpt.load(ckpt.latest(tmp_path / "split"))
    assert len(state["episode_actions"]) and len(state["episode_ego"]) == 4  # it stopped mid-episode
    Trainer(cfg(90), tmp_path / "split", resume=True, force=True, progress=False).run()
    a, _ = ckpt.load(tmp_path / "straight" / "final.pt")
    b, _ = ckpt.load(tmp_path / "split" / "final.pt")
    assert a["learner"]["lcf"]["p0"] == b["learner"]["lcf"]["p0"]
    for k, v in a["actor"].items():
        assert torch.equal(v, b["actor"][k]), k

    # Evaluation gives each agent its LCF from the recorded distribution, per episode seed.
    env = SVOEnv(cfg(1).env)
    try:
        policy, _ = checkpoint_policy(env, str(tmp_path / "straight" / "final.pt"))
        assert policy.ego is not None and policy.ego.spec == spec.spec
        env.reset(seed=3)
        policy.reset(3)
        _, inputs = policy.inputs(env)
        phi = policy.ego.values(env.n)[np.flatnonzero(env.active)]
        assert inputs["svo_in"][:, 0, 0].numpy() == pytest.approx(phi)
        assert (inputs["svo_in"][:, 1:, :] == 0).all()
    finally:
        env.close()
    saved = json.loads((tmp_path / "straight" / "config.json").read_text())
    assert saved["method"] == "copo" and saved["copo"]["lcf_lr"] == 1e-4
