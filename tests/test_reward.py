import math

import numpy as np
import pytest

from tests.conftest import write_straight_scenario

from sumo_svo.config import RewardConfig, VehicleConfig
from sumo_svo.events import Outcome
from sumo_svo.reward import individual_reward, neighbour_mask, svo_mix


def make_outcome(n, **flags):
    z = np.zeros(n, dtype=bool)
    fields = {k: flags.get(k, z.copy()) for k in ("collision", "offroad", "offroute", "wrong_lane", "arrived")}
    return Outcome(**fields, progress=np.zeros(n), lateral=np.zeros(n))


def test_individual_reward_terms_by_hand():
    o = make_outcome(4, collision=np.array([True, False, False, False]), offroad=np.array([False, True, False, False]),
                     offroute=np.array([False, True, False, False]))
    parts = individual_reward(o, np.array([3.0, 6.0, 4.5, 9.0]), RewardConfig(), VehicleConfig())
    assert parts["speed"] == pytest.approx([0.0, 0.07, 0.035, 0.07])  # clip((v - 3) / 3, -1, 1) * 0.07
    assert parts["collision"] == pytest.approx([-5, 0, 0, 0])
    assert parts["departure"] == pytest.approx([0, -5, 0, 0])  # off-road and off-route together: one -5
    assert parts["total"] == pytest.approx([-5.0, -4.93, 0.035, 0.07])
    assert parts["alive"] == pytest.approx([0, 0, 0, 0])  # off by default: the authors' reward
    alive = individual_reward(o, np.array([3.0, 6.0, 4.5, 9.0]), RewardConfig(alive=0.07), VehicleConfig())
    assert alive["total"] == pytest.approx(parts["total"] + 0.07)


def test_svo_mixing_by_hand():
    # Agents 0, 1, 2 in a row 30 m apart; d = 50: 0~1, 1~2, not 0~2. Agent 3 is inactive.
    xy = np.array([[0.0, 0.0], [30.0, 0.0], [60.0, 0.0], [10.0, 0.0]])
    nbr = neighbour_mask(xy, np.array([True, True, True, False]), 50.0)
    assert nbr.tolist() == [[False, True, False, False], [True, False, True, False], [False, True, False, False], [False] * 4]
    r = np.array([1.0, -2.0, 4.0, 100.0])
    svo = np.array([0.0, 1.0, 0.5, 0.5])
    R, r_s = svo_mix(r, svo, nbr)
    assert r_s[:3] == pytest.approx([-2.0, 2.5, -2.0])
    c = math.cos(math.pi / 4)
    assert R[:3] == pytest.approx([1.0, 2.5, c * 4.0 + c * -2.0])


@pytest.mark.parametrize("policy, expected", [("self", 2.0 * (math.cos(math.pi / 4) + math.sin(math.pi / 4))), ("zero", 2.0 * math.cos(math.pi / 4))])
def test_lonely_agent(policy, expected):
    R, _ = svo_mix(np.array([2.0]), np.array([0.5]), np.zeros((1, 1), dtype=bool), policy)
    assert R[0] == pytest.approx(expected)


def test_selfish_agents_get_their_own_reward():
    r = np.array([1.0, -3.0])
    R, _ = svo_mix(r, np.zeros(2), np.ones((2, 2), dtype=bool) & ~np.eye(2, dtype=bool))
    assert R == pytest.approx(r)


def test_own_penalty_paid_in_full_whatever_the_svo():
    # Two neighbours; agent 0 crashes (penalty -5 inside r_0 = -5 + 0.07), agent 1 drives on.
    nbr = np.ones((2, 2), dtype=bool) & ~np.eye(2, dtype=bool)
    r = np.array([-5.0 + 0.07, 0.07])
    penalty = np.array([-5.0, 0.0])
    for phi in (0.0, 0.3, 1.0):
        svo = np.full(2, phi)
        mixed, _ = svo_mix(r, svo, nbr)
        full, _ = svo_mix(r, svo, nbr, own_penalty=penalty)
        c, s = math.cos(math.pi / 2 * phi), math.sin(math.pi / 2 * phi)
        assert mixed[0] == pytest.approx(c * r[0] + s * r[1])
        # "full": the crash costs -5 at any SVO; only the speed term and the neighbour's reward are mixed.
        assert full[0] == pytest.approx(c * 0.07 + s * r[1] - 5.0)
        assert full[1] == pytest.approx(mixed[1])  # no own penalty: unchanged


def test_env_applies_own_penalty_option():
    from sumo_svo.config import ConfigError, EnvConfig

    with pytest.raises(ConfigError, match="own_penalty"):
        cfg = EnvConfig()
        cfg.reward.own_penalty = "half"
        cfg.validate()


def test_configs_saved_before_the_option_meant_mixed():
    from sumo_svo.config import TrainConfig

    old = TrainConfig().to_dict()
    del old["env"]["reward"]["own_penalty"]
    assert TrainConfig.from_saved(old).env.reward.own_penalty == "mixed"
    assert TrainConfig.from_saved(TrainConfig().to_dict()).env.reward.own_penalty == "full"
    assert TrainConfig.from_dict({"env": {"reward": {"speed": 0.1}}}).env.reward.own_penalty == "full"  # partial dicts: defaults


def test_lone_agent_pays_its_own_crash_once_under_full():
    r, c = np.array([-5.0 + 0.07]), np.array([-5.0])
    alone = np.zeros((1, 1), dtype=bool)
    for phi in (0.0, 0.5, 1.0):
        k = math.cos(math.pi / 2 * phi) + math.sin(math.pi / 2 * phi)
        R, _ = svo_mix(r, np.array([phi]), alone, "self", own_penalty=c)
        assert R[0] == pytest.approx(k * 0.07 - 5.0)


def test_include_self_averages_over_the_agent_and_its_neighbours():
    nbr = np.ones((2, 2), dtype=bool) & ~np.eye(2, dtype=bool)
    r, c = np.array([-5.0 + 0.07, 0.03]), np.array([-5.0, 0.0])
    phi = np.array([1.0, 1.0])
    R, r_s = svo_mix(r, phi, nbr, include_self=True)  # paper-literal, own crash mixed
    assert r_s == pytest.approx([(r[0] + r[1]) / 2] * 2)
    R, r_s = svo_mix(r, phi, nbr, own_penalty=c, include_self=True)  # own crash out of the mean, paid once
    assert r_s[0] == pytest.approx((0.07 + 0.03) / 2) and R[0] == pytest.approx((0.07 + 0.03) / 2 - 5.0)
    assert r_s[1] == pytest.approx((r[0] + 0.03) / 2)  # the neighbour's crash still counts for agent 1
    lone, _ = svo_mix(np.array([0.05]), np.array([1.0]), np.zeros((1, 1), dtype=bool), "zero", include_self=True)
    assert lone[0] == pytest.approx(0.05)  # never empty: the fallback is not used


@pytest.mark.sumo  # runs netconvert on a scenario folder
def test_neighbour_distance_comes_from_the_scenario_unless_set(scenario_copy, tmp_path):
    from sumo_svo.cli import build_parser, train_config
    from sumo_svo.config import DEFAULT_NEIGHBOUR_DISTANCE, ConfigError, EnvConfig, TrainConfig, apply_overrides

    assert EnvConfig(scenario="bottleneck").validate().reward.neighbour_distance == 15.0  # networks/bottleneck/scenario.toml
    assert EnvConfig(scenario="merge").validate().reward.neighbour_distance == 15.0  # networks/merge/scenario.toml
    assert EnvConfig(scenario=str(write_straight_scenario(tmp_path / "plain"))).validate().reward.neighbour_distance == DEFAULT_NEIGHBOUR_DISTANCE
    # an explicit value wins over the scenario's, and is stored as a float (the config hash must not see 15 vs 15.0)
    cfg = apply_overrides(TrainConfig(), ["env.reward.neighbour_distance=50"]).validate()
    assert cfg.env.reward.neighbour_distance == 50.0 and isinstance(cfg.env.reward.neighbour_distance, float)
    args = build_parser().parse_args(["train", "--scenario", "bottleneck", "--set", "env.reward.neighbour_distance=15"])
    assert train_config(args).to_dict() == train_config(build_parser().parse_args(["train", "--scenario", "bottleneck"])).to_dict()
    # the saved config holds the number, so a checkpoint keeps its d if scenario.toml changes later
    assert TrainConfig().validate().to_dict()["env"]["reward"]["neighbour_distance"] == 15.0

    folder = scenario_copy("bottleneck")
    toml = (folder / "scenario.toml").read_text()
    (folder / "scenario.toml").write_text(toml.replace("neighbour_distance = 15.0", "neighbour_distance = 30"))
    assert EnvConfig(scenario=str(folder)).validate().reward.neighbour_distance == 30.0
    (folder / "scenario.toml").write_text(toml.replace("neighbour_distance = 15.0", "neighbour_distance = -1.0"))
    with pytest.raises(ConfigError, match="neighbour_distance = -1.0: need a number > 0"):
        EnvConfig(scenario=str(folder)).validate()
    (folder / "scenario.toml").write_text(toml.replace("neighbour_distance = 15.0", "speed = 0.1"))
    with pytest.raises(ConfigError, match=r"\[reward\] may set only neighbour_distance, not speed"):
        EnvConfig(scenario=str(folder)).validate()
    with pytest.raises(ConfigError, match="neighbour_distance=0.0: need a distance > 0"):
        apply_overrides(EnvConfig(), ["reward.neighbour_distance=0.0"]).validate()
