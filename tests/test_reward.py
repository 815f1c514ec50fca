import math

import numpy as np
import pytest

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
