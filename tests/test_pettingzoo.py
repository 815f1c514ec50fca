"""The PettingZoo view as standard clients use it: PettingZoo's own tests, pickling, state, render."""
import pickle
import subprocess
import sys

import numpy as np
import pytest

import sumo_svo
from sumo_svo.config import ConfigError
from sumo_svo.env import STATE_FEATURES, EnvFinishedError, parallel_env

pytestmark = pytest.mark.sumo


def test_pettingzoo_seed_max_cycles_and_state_tests():
    from pettingzoo.test import max_cycles_test, parallel_seed_test, state_test

    parallel_seed_test(lambda: parallel_env(scenario="merge", n_agents=8, max_cycles=30), num_cycles=40)
    max_cycles_test(sumo_svo)  # builds parallel_env(max_cycles=4) and env(max_cycles=4) side by side
    aec, par = sumo_svo.env(n_agents=8, max_cycles=20), parallel_env(n_agents=8, max_cycles=20)
    try:
        state_test(aec, par)
    finally:
        aec.close()
        par.close()


def test_state_has_a_fixed_shape_and_is_refused_before_reset():
    env = parallel_env(scenario="bottleneck", n_agents=None, max_cycles=10)  # 8-20 agents per episode
    try:
        with pytest.raises(EnvFinishedError, match="before reset"):
            env.state()
        shapes = set()
        for seed in range(3):
            env.reset(seed=seed)
            s = env.state()
            shapes.add(s.shape)
            n = env.core.n
            assert env.state_space.contains(s)
            assert (s[:n, STATE_FEATURES.index("alive")] == 1).all() and not s[n:].any()
            assert np.allclose(s[:n, STATE_FEATURES.index("svo")], env.core.svo)
        assert shapes == {(20, len(STATE_FEATURES))}
    finally:
        env.close()


def test_masks_match_their_spaces_and_stepping_after_the_end_is_empty():
    env = parallel_env(scenario="bottleneck", n_agents=4, max_cycles=3)
    try:
        with pytest.raises(EnvFinishedError, match="reset"):
            env.step({})
        obs, _ = env.reset(seed=1)
        space = env.observation_space("agent_0")
        assert obs["agent_0"]["vehicles_mask"].dtype == space["vehicles_mask"].dtype == np.int8
        assert all(space.contains(o) for o in obs.values())
        while env.agents:
            out = env.step({a: env.action_space(a).sample() for a in env.agents})
            assert all(space.contains(o) for o in out[0].values())
        assert env.step({}) == ({}, {}, {}, {}, {})  # what SuperSuit's black_death does once more
        res = env.core.step(np.zeros((4, 2)))  # the batched core: a result with nobody active
        assert not res.active.any() and not res.reward.any()
    finally:
        env.close()


def test_an_environment_pickles_before_and_after_reset_and_the_copy_steps_elsewhere(tmp_path):
    env = parallel_env(scenario="merge", n_agents=5, max_cycles=8, render_mode="rgb_array")
    try:
        before = pickle.dumps(env)
        env.reset(seed=2)
        env.step({a: env.action_space(a).sample() for a in env.agents})
        after = pickle.dumps(env)
    finally:
        env.close()
    for blob in (before, after):
        (tmp_path / "env.pkl").write_bytes(blob)
        code = ("import pickle, sys, numpy as np; env = pickle.load(open(sys.argv[1], 'rb')); obs, _ = env.reset(seed=2); "
                "n = 0\nwhile env.agents:\n    env.step({a: np.zeros(2) for a in env.agents}); n += 1\n"
                "print(env.render_mode, env.core.cfg.horizon, n); env.close()")
        proc = subprocess.run([sys.executable, "-c", code, str(tmp_path / "env.pkl")], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        assert proc.stdout.split() == ["rgb_array", "8", "8"]


def test_render_modes():
    with pytest.raises(ConfigError, match="render_mode='video'"):
        parallel_env(render_mode="video")
    env = parallel_env(scenario="bottleneck", n_agents=4, render_mode="rgb_array")
    try:
        env.reset(seed=0)
        frame = env.render()
        assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3 and frame.shape[1] == 960
        assert frame.std() > 10  # a picture, not a blank canvas
    finally:
        env.close()
    quiet = parallel_env(scenario="bottleneck", n_agents=4)
    try:
        quiet.reset(seed=0)
        assert quiet.render_mode is None and quiet.render() is None
    finally:
        quiet.close()


def test_max_cycles_and_horizon_must_agree():
    with pytest.raises(ConfigError, match="disagree"):
        parallel_env(max_cycles=5, horizon=6)
