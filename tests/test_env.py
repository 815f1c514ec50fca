import hashlib
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import sumo_svo
from sumo_svo.config import ConfigError, EnvConfig
from sumo_svo.env import ActionError, EnvFinishedError, SVOEnv
from sumo_svo.networks import ScenarioError
from sumo_svo.sim import SumoBusyError, sumo_command

pytestmark = pytest.mark.sumo


def episode_hash(env: SVOEnv, seed: int, steps: int = 200, action_seed: int = 7, reset: bool = True) -> str:
    """SHA-256 over observations, rewards, terminations, truncations and events of a whole episode."""
    h = hashlib.sha256()
    obs, info = env.reset(seed=seed) if reset else env.reset()
    rng = np.random.default_rng(action_seed)
    for v in obs.values():
        h.update(np.ascontiguousarray(v).tobytes())
    h.update(info["svo"].tobytes())
    for _ in range(steps):
        if env.done:
            break
        res = env.step(rng.uniform(-0.3, 1.0, (env.n, 2)) * np.array([1.0, 0.2]))
        for v in res.obs.values():
            h.update(np.ascontiguousarray(v).tobytes())
        for arr in (res.reward, res.terminated, res.truncated, *res.info["events"].values()):
            h.update(np.ascontiguousarray(arr).tobytes())
    return h.hexdigest()


def test_pettingzoo_parallel_api():
    from pettingzoo.test import parallel_api_test

    env = sumo_svo.parallel_env(scenario="merge", n_agents=20)
    try:
        parallel_api_test(env, num_cycles=120)
    finally:
        env.close()


def test_parallel_env_agents_leave_when_done_and_ids_are_not_reused():
    env = sumo_svo.parallel_env(scenario="bottleneck", n_agents=20)
    try:
        obs, infos = env.reset(seed=3)
        assert set(obs) == set(env.agents) == set(env.possible_agents)
        assert env.observation_space("agent_0") is env.observation_space("agent_5")
        assert 0.0 <= infos["agent_0"]["svo"] <= 1.0
        seen_done = set()
        while env.agents:
            actions = {a: env.action_space(a).sample() for a in env.agents}
            obs, rew, term, trunc, infos = env.step(actions)
            assert set(obs) == set(actions)
            for a in obs:
                if term[a] or trunc[a]:
                    assert a not in env.agents
                    assert infos[a]["reason"] is not None
                    seen_done.add(a)
            assert not (seen_done & set(env.agents))
        assert env.step({}) == ({}, {}, {}, {}, {})  # after the end: empty, as PettingZoo's own envs
    finally:
        env.close()
        env.close()  # twice is fine


def test_same_seed_same_episode_in_one_process(make_env):  # D1
    env = make_env(scenario="merge", n_agents=20)
    assert episode_hash(env, 123) == episode_hash(env, 123)


def test_different_seeds_differ(make_env):  # D3
    env = make_env(scenario="merge", n_agents=20)
    assert episode_hash(env, 123) != episode_hash(env, 124)


def test_unseeded_reset_continues_the_seeded_stream(make_env):  # D4
    env = make_env(scenario="bottleneck", n_agents=10)
    runs = []
    for _ in range(2):
        episode_hash(env, 5, steps=3)
        runs.append(episode_hash(env, None, steps=3, reset=False))
    assert runs[0] == runs[1]
    assert runs[0] != episode_hash(env, 5, steps=3)


def test_same_seed_same_episode_across_processes():  # D2
    code = textwrap.dedent(
        """
        from sumo_svo.config import EnvConfig
        from sumo_svo.env import SVOEnv
        from tests.test_env import episode_hash
        env = SVOEnv(EnvConfig(scenario="bottleneck", n_agents=20, background_rate=1800.0))
        print(episode_hash(env, 99, steps=100))
        env.close()
        """
    )
    outs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() for _ in range(2)]
    assert outs[0] == outs[1] and len(outs[0]) == 64


def test_sumo_command_is_deterministic_and_safe(make_env):  # D5, c13
    env = make_env(scenario="bottleneck", n_agents=4)
    argv = sumo_command(env.scenario, env.cfg, 17, env.bridge.routes_file)
    joined = " ".join(argv)
    assert "--seed 17" in joined
    for flag in ("--collision.action warn", "--collision.check-junctions true", "--collision.mingap-factor 0", "--time-to-teleport -1", "--step-length 0.250"):
        assert flag in joined
    for banned in ("--random", "--threads", "device.rerouting.threads", "--ignore-route-errors"):
        assert banned not in joined


@pytest.mark.parametrize("action", ["teleport", "remove", "none"])
def test_collision_actions_that_hide_collisions_are_refused(action):  # C6
    with pytest.raises(ConfigError, match="6327"):
        EnvConfig(collision_action=action).validate()


def test_random_agent_counts_and_fixed_svo(make_env):
    env = make_env(scenario="merge", n_agents=None, svo="0.3")
    counts = {env.reset(seed=s)[1]["svo"].size for s in range(12)}
    assert counts <= set(range(8, 21)) and len(counts) > 2
    assert np.all(env.svo == 0.3)


def test_bad_actions(make_env):
    env = make_env(scenario="bottleneck", n_agents=5)
    env.reset(seed=0)
    with pytest.raises(ActionError, match=r"shape \(4, 2\), expected \(5, 2\)"):
        env.step(np.zeros((4, 2)))
    bad = np.zeros((5, 2))
    bad[2, 1] = np.nan
    bad[4, 0] = np.inf
    with pytest.raises(ActionError, match=r"NaN or inf for \['agent_2', 'agent_4'\]"):
        env.step(bad)
    env.step(np.zeros((5, 2)))  # the env is still usable after a refused action


def test_out_of_range_actions_are_clipped(make_env):
    env = make_env(scenario="bottleneck", n_agents=5)
    env.reset(seed=2)
    env.step(np.tile([7.0, -9.0], (5, 1)))
    a = env.dynamics.poses.copy()
    env.reset(seed=2)
    env.step(np.tile([1.0, -1.0], (5, 1)))
    assert np.array_equal(a, env.dynamics.poses)


def test_reset_after_close_starts_again(make_env):
    env = make_env(scenario="bottleneck", n_agents=3)
    env.reset(seed=0)
    env.close()
    env.reset(seed=0)
    assert env.step(np.zeros((3, 2))).active.all()


def test_stepping_before_reset_is_an_error_and_after_the_end_a_no_op(make_env):
    env = make_env(scenario="bottleneck", n_agents=3, horizon=2)
    with pytest.raises(EnvFinishedError, match="reset"):
        env.step(np.zeros((3, 2)))
    env.reset(seed=0)
    env.step(np.zeros((3, 2)))
    res = env.step(np.zeros((3, 2)))
    assert res.truncated.all() and env.done
    t = env.t
    after = env.step(np.zeros((3, 2)))
    assert not after.active.any() and not after.terminated.any() and env.t == t  # nothing moves
    env.close()
    with pytest.raises(EnvFinishedError, match="closed"):
        env.step(np.zeros((3, 2)))


def test_unknown_scenario_and_too_many_agents():
    with pytest.raises(ScenarioError, match="unknown scenario"):
        SVOEnv(EnvConfig(scenario="roundabout"))
    with pytest.raises(ConfigError, match=r"45 agents requested.*'sparse'.*holds 44"):
        SVOEnv(EnvConfig(scenario="bottleneck", n_agents=45, spawn="sparse"))
    with pytest.raises(ConfigError, match=r"21 agents requested.*'paper'.*holds 20"):  # the default layout
        SVOEnv(EnvConfig(scenario="bottleneck", n_agents=21))


def test_a_second_open_environment_fails_loudly_when_libsumo_is_required(make_env):
    first = make_env(scenario="bottleneck", n_agents=4)
    first.reset(seed=0)
    first.step(np.zeros((4, 2)))
    second = make_env(scenario="merge", n_agents=4, sumo_backend="libsumo")
    with pytest.raises(SumoBusyError, match="one simulation per process"):
        second.reset(seed=0)
    res = first.step(np.zeros((4, 2)))  # the first simulation was not reset behind its back
    assert res.active.all() and first.t == 2
    first.close()
    second.reset(seed=0)  # once the first is closed, the second may start


def test_a_second_environment_runs_over_traci_and_matches_libsumo(make_env):
    first = make_env(scenario="bottleneck", n_agents=6, horizon=15)
    second = make_env(scenario="bottleneck", n_agents=6, horizon=15)  # sumo_backend="auto"
    first.reset(seed=5)
    second.reset(seed=5)
    assert first.bridge.backend == "libsumo" and second.bridge.backend == "traci"
    rng = np.random.default_rng(0)
    while not first.done:
        a = rng.uniform(-1, 1, (6, 2)) * [1.0, 0.2]
        r1, r2 = first.step(a), second.step(a)  # interleaved: neither resets the other
        assert np.array_equal(r1.reward, r2.reward) and np.array_equal(r1.terminated, r2.terminated)
        assert all(np.array_equal(r1.obs[k], r2.obs[k]) for k in r1.obs)
    assert second.done and first.episode_summary() == second.episode_summary()


def test_agent_removed_behind_our_back_terminates_with_a_reason(make_env):  # R3
    env = make_env(scenario="bottleneck", n_agents=4)
    env.reset(seed=0)
    env.step(np.zeros((4, 2)))
    env.bridge.api.vehicle.remove("agent_1")
    res = env.step(np.zeros((4, 2)))
    assert res.terminated.tolist() == [False, True, False, False]
    assert res.info["events"]["removed_by_sumo"][1]
    assert env.agent_results()["removed_by_sumo"][1] and not env.agent_results()["success"][1]


def test_agent_sent_off_the_network_is_terminated_and_removed_from_sumo(make_env):  # R2
    env = make_env(scenario="bottleneck", n_agents=3)
    env.reset(seed=0)
    env.step(np.zeros((3, 2)))
    env.dynamics.poses[0, :2] = [50.0, 500.0]  # test hook: an off-road target SUMO accepts with keepRoute 2
    res = env.step(np.zeros((3, 2)))
    assert res.terminated[0] and res.info["events"]["offroad"][0] and res.info["events"]["offroute"][0]
    api = env.bridge.api
    assert "agent_0" not in api.vehicle.getIDList()
    assert "agent_0" not in api.simulation.getPendingVehicles()


def test_agents_following_their_route_arrive(straight_scenario, make_env):  # R4
    from sumo_svo.policies import IDMPolicy

    env = make_env(scenario=str(straight_scenario), n_agents=2)
    env.reset(seed=0)
    policy = IDMPolicy()
    while not env.done:
        res = env.step(policy(env))
    assert env.agent_results()["arrived"].all() and env.agent_results()["success"].all()
    assert env.t < env.cfg.horizon


def test_collision_with_a_sumo_background_vehicle_is_detected(straight_scenario, make_env):  # C4
    env = make_env(scenario=str(straight_scenario), n_agents=1, spawn_speed=(0.0, 0.0))
    env.reset(seed=0)
    env.step(np.array([[-1.0, 0.0]]))
    lane = env.slots.lane[int(np.argmin(np.linalg.norm(env.slots.xy - env.dynamics.poses[0, :2], axis=1)))]
    api = env.bridge.api
    route = next(r for r in env.scenario.routes if r.lanes[0] == lane)
    api.vehicle.add("bg_rammer", "r_" + route.id, typeID="background", depart="now", departPos="0", departSpeed="0", departLane=lane.split("_")[-1])
    api.vehicle.setSpeedMode("bg_rammer", 0)  # ignore safe gaps: drive straight through the agent
    api.vehicle.setSpeed("bg_rammer", 6.0)
    hit = False
    for _ in range(20):
        res = env.step(np.array([[-1.0, 0.0]]))
        if res.info["events"]["collision"][0]:
            hit = True
            break
    assert hit and res.terminated[0]


def test_custom_scenario_folder_runs_through_the_factory(straight_scenario):
    env = sumo_svo.parallel_env(scenario=straight_scenario, n_agents=4)
    try:
        obs, _ = env.reset(seed=0)
        assert len(obs) == 4
        obs, *_ = env.step({a: np.zeros(2, dtype=np.float32) for a in env.agents})
    finally:
        env.close()


def test_episode_summary_counts(make_env):
    env = make_env(scenario="bottleneck", n_agents=20, horizon=30)
    env.reset(seed=0)
    while not env.done:
        env.step(np.tile([1.0, 0.0], (20, 1)))
    s, a = env.episode_summary(), env.agent_results()
    assert s["success"] + s["crash"] + s["removed_by_sumo"] == pytest.approx(1.0)
    assert s["success"] == pytest.approx(a["success"].mean())
    assert 0.0 <= s["speed"] <= 1.0 and s["steps"] == 30


def test_choice_svo_reaches_the_agents_and_their_observations():
    env = SVOEnv(scenario="merge", n_agents=12, svo="choice:0,1")
    try:
        obs, info = env.reset(seed=4)
        assert set(np.unique(info["svo"])) == {0.0, 1.0}
        ego_svo = obs["vehicles"][:, 0, -1, 4]  # the SVO column of each agent's own slot
        assert np.array_equal(ego_svo, info["svo"].astype(np.float32))
    finally:
        env.close()
