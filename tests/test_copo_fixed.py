"""copo-fixed, the paper's CoPO row as the authors' code runs it: SVOs from a fixed normal redrawn every
decision, the group-mean reward, the method's own environment settings."""
import numpy as np
import pytest

from sumo_svo.config import ConfigError, EnvConfig, RewardConfig
from sumo_svo.methods import get_method, training_env_settings
from sumo_svo.reward import neighbour_mask


def test_the_normal_svo_form_draws_clipped_values_and_checks_its_numbers():
    cfg = EnvConfig(svo="normal:0.8,0.05").validate()
    phi = cfg.draw_svo(np.random.default_rng(0), 4000)
    assert phi.min() >= 0.0 and phi.max() <= 1.0 and abs(phi.mean() - 0.8) < 0.005 and abs(phi.std() - 0.05) < 0.005
    assert np.all(EnvConfig(svo="normal:1,0.3").validate().draw_svo(np.random.default_rng(1), 100) <= 1.0)
    for bad in ("normal:1.5,0.1", "normal:0.5,-1", "normal:0.5"):
        with pytest.raises(ConfigError, match="svo="):
            EnvConfig(svo=bad).validate()


@pytest.mark.sumo
def test_an_episode_is_the_seeds_whatever_the_svo_distribution(make_env):
    """svo=normal draws as many numbers as svo=random (inverse CDF of uniforms), so copo-fixed, evaluated under
    its own normal, gets the same spawns, jitter, speeds and SUMO seed as every other method: still paired."""
    starts = {}
    for svo in ("random", "normal:0.8,0.05"):
        env = make_env(scenario="bottleneck", n_agents=12, svo=svo)
        env.reset(seed=100_017)
        starts[svo] = (env.dynamics.poses.copy(), env.sumo_seed, env.svo.copy())  # poses: x, y, heading, speed
        env.close()
    (pose_r, sumo_r, svo_r), (pose_n, sumo_n, svo_n) = starts["random"], starts["normal:0.8,0.05"]
    assert np.array_equal(pose_r, pose_n) and sumo_r == sumo_n
    assert not np.allclose(svo_r, svo_n) and abs(svo_n.mean() - 0.8) < 0.05


@pytest.mark.sumo
def test_svos_are_redrawn_every_decision_deterministically(make_env):
    def run(seed):
        env = make_env(scenario="merge", n_agents=6, svo="normal:0.5,0.05", svo_redraw=True)
        env.reset(seed=seed)
        seen = [env.svo.copy()]
        for _ in range(3):
            res = env.step(np.zeros((6, 2)))
            seen.append(env.svo.copy())
            live = np.flatnonzero(res.active & ~res.terminated)
            # the observation carries the SVO of the next decision: the ego's slot holds its new value
            from sumo_svo.features import SVO_COLUMN

            assert np.allclose(res.obs["vehicles"][live, 0, -1, SVO_COLUMN], env.svo[live], atol=1e-3)
        return np.array(seen)

    a, b = run(3), run(3)
    assert np.array_equal(a, b)  # same seed, same draws
    assert not np.allclose(a[0], a[1])  # redrawn


@pytest.mark.sumo
def test_the_group_mean_is_the_mean_reward_of_the_agent_and_its_neighbours(make_env):
    env = make_env(scenario="bottleneck", n_agents=8)
    env.reset(seed=2)
    res = env.step(np.zeros((8, 2)))
    terms = res.info["reward_terms"]
    nbr = neighbour_mask(env.dynamics.poses[:, :2], res.active, env.cfg.reward.neighbour_distance)
    assert not (terms["collision"] + terms["departure"]).any()  # nobody crashed: the plain mean under either own_penalty
    for i in np.flatnonzero(res.active):
        group = [i, *np.flatnonzero(nbr[i])]
        assert terms["group_mean"][i] == pytest.approx(np.mean(terms["total"][group]))


@pytest.mark.sumo
@pytest.mark.parametrize("own_penalty", ["full", "mixed"])
def test_the_group_mean_keeps_the_agents_own_crash_penalty_out_of_the_mean_unless_mixed(make_env, own_penalty):
    """reward.own_penalty="full" (the default): an agent pays its own collision and departure penalties in full,
    only the rest of its r is shared with its neighbours; "mixed" (the authors' form): all of r is shared."""
    env = make_env(scenario="bottleneck", n_agents=8, reward=RewardConfig(own_penalty=own_penalty))
    env.reset(seed=2)
    for _ in range(10):  # full throttle, full lock: agents leave the road within a few steps
        res = env.step(np.ones((8, 2)))
        terms = res.info["reward_terms"]
        own = terms["collision"] + terms["departure"]
        nbr = neighbour_mask(env.dynamics.poses[:, :2], res.active, env.cfg.reward.neighbour_distance)
        if (res.active & (own != 0) & nbr.any(axis=1)).any():
            break
    else:  # (a crashed agent alone would score the same under both rules)
        pytest.fail("no agent crashed beside a neighbour: the check below would not test the own penalty")
    for i in np.flatnonzero(res.active):
        group = [i, *np.flatnonzero(nbr[i])]
        if own_penalty == "full":
            shared = terms["total"][group] - np.where(np.array(group) == i, own[i], 0.0)
            expected = np.mean(shared) + own[i]
        else:
            expected = np.mean(terms["total"][group])
        assert terms["group_mean"][i] == pytest.approx(expected)


def test_copo_fixed_trains_under_its_scenario_settings_unless_told():
    from sumo_svo.cli import build_parser, train_config

    m = get_method("copo-fixed")
    assert m.ego_svo and m.training_source == "none"
    assert m.reward({"group_mean": np.array([0.3]), "own": np.array([1.0])})[0] == 0.3
    assert training_env_settings(m, "merge") == ["env.svo=normal:0.5,0.05", "env.svo_redraw=true"]
    assert training_env_settings(get_method("macad"), "merge") == []
    cfg = train_config(build_parser().parse_args(["train", "--method", "copo-fixed", "--scenario", "bottleneck"]))
    assert cfg.env.svo == "normal:0.8,0.05" and cfg.env.svo_redraw
    cfg = train_config(build_parser().parse_args(["train", "--method", "copo-fixed", "--scenario", "merge",
                                                  "--set", "env.svo=normal:0.4,0.1"]))
    assert cfg.env.svo == "normal:0.4,0.1" and cfg.env.svo_redraw  # the user's --set wins


@pytest.mark.sumo
def test_copo_fixed_trains_past_its_first_updates(tmp_path):
    from tests.test_learner import tiny

    from sumo_svo.methods import training_env_settings
    from sumo_svo.config import apply_overrides
    from sumo_svo.rl.trainer import Trainer

    cfg = apply_overrides(tiny("copo-fixed", 60), training_env_settings(get_method("copo-fixed"), "bottleneck"))
    summary = Trainer(cfg, tmp_path / "r", progress=False).run()
    assert summary["updates"] > 0
    import json

    saved = json.loads((tmp_path / "r" / "config.json").read_text())
    assert saved["method"] == "copo-fixed" and saved["env"]["svo"] == "normal:0.8,0.05" and saved["env"]["svo_redraw"]

    # Evaluation runs it under the SVO distribution it was trained with (its one SVO input), unless told.
    from sumo_svo.cli import main
    from sumo_svo.metrics import read_metadata

    base = ["eval", "--checkpoint", str(tmp_path / "r" / "final.pt"), "--episodes", "1", "--agents", "4", "--set", "horizon=5"]
    assert main([*base, "--csv", str(tmp_path / "own.csv")]) == 0
    meta = read_metadata(tmp_path / "own.csv")
    assert meta["config"]["svo"] == "normal:0.8,0.05" and meta["config"]["svo_redraw"] is True
    assert meta["trained_svo"] == {"svo": "normal:0.8,0.05", "svo_redraw": True}
    assert main([*base, "--svo", "random", "--csv", str(tmp_path / "random.csv")]) == 0
    meta = read_metadata(tmp_path / "random.csv")
    assert meta["config"]["svo"] == "random" and meta["config"]["svo_redraw"] is False and "trained_svo" not in meta
