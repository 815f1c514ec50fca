"""examples/sb3_ppo.py trains PPO through SuperSuit (needs the optional extra: pip install -e '.[sb3]')."""
import importlib.util

import numpy as np
import pytest

import sumo_svo
from tests.conftest import ROOT

pytestmark = pytest.mark.sumo


def test_pad_finished_keeps_every_possible_agent_until_the_end():
    env = sumo_svo.parallel_env(scenario="bottleneck", n_agents=None, max_cycles=12, pad_finished=True)  # 8-20 agents
    try:
        obs, infos = env.reset(seed=4)
        assert set(obs) == set(env.possible_agents) == set(env.agents) and len(env.possible_agents) == 20
        n = env.core.n
        assert all(infos[f"agent_{i}"].get("padded") for i in range(n, 20))
        steps = 0
        while env.agents:
            obs, rew, term, trunc, infos = env.step({a: np.array([-1.0, 0.0]) for a in env.possible_agents})
            steps += 1
            assert set(obs) == set(env.possible_agents)
            assert all(not obs[f"agent_{i}"]["vehicles_mask"].any() and rew[f"agent_{i}"] == 0.0 for i in range(n, 20))
        assert steps == 12 and all(term[a] or trunc[a] for a in env.possible_agents)
    finally:
        env.close()


def test_sb3_ppo_example_trains():
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("supersuit")
    spec = importlib.util.spec_from_file_location("sb3_ppo", ROOT / "examples" / "sb3_ppo.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    summary = mod.main(["--timesteps", "512", "--agents", "8", "--max-cycles", "20", "--n-steps", "32"])
    assert summary["timesteps"] >= 512 and summary["agent_transitions_per_s"] > 0
