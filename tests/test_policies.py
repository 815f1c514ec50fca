import numpy as np
import pytest

from sumo_svo.evaluate import run_episode
from sumo_svo.policies import IDMPolicy, RandomPolicy, make_policy

pytestmark = pytest.mark.sumo


@pytest.mark.parametrize("scenario", ["bottleneck", "merge"])
def test_idm_is_far_safer_than_random(make_env, scenario):
    env = make_env(scenario=scenario, n_agents=20, horizon=60)
    idm = np.mean([run_episode(env, IDMPolicy(), s).summary["success"] for s in range(2)])
    rnd = np.mean([run_episode(env, RandomPolicy(), s).summary["success"] for s in range(2)])
    assert idm >= 0.6 and idm > rnd + 0.4


def test_random_policy_is_reproducible_per_episode(make_env):
    env = make_env(scenario="bottleneck", n_agents=5, horizon=10)
    a = run_episode(env, RandomPolicy(1), 3).agents["speed"]
    b = run_episode(env, RandomPolicy(2), 3).agents["speed"]  # reset(seed) re-seeds the policy
    assert np.array_equal(a, b)


def test_unknown_policy_name():
    with pytest.raises(ValueError, match="unknown policy 'ppo'"):
        make_policy("ppo")


def test_idm_drives_under_the_authors_direct_control(make_env):
    from sumo_svo.config import VehicleConfig

    direct = make_env(scenario="merge", n_agents=4, vehicle=VehicleConfig(control="direct"))
    pid = make_env(scenario="merge", n_agents=4)
    res, ref = run_episode(direct, IDMPolicy(), 1), run_episode(pid, IDMPolicy(), 1)
    assert res.summary["arrived"] > 0 and res.summary["offroad"] == 0  # it asks for accelerations and still arrives
    assert res.summary["speed"] == pytest.approx(ref.summary["speed"], abs=0.15)  # much as under the PID targets
    assert not np.array_equal(res.agents["speed"], ref.agents["speed"])  # another mapping, other motion
