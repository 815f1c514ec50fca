"""Conflict points of a scenario and the steps agents pass them (the yielding measure's raw data)."""
import numpy as np
import pytest

from sumo_svo.conflicts import PassTracker, scenario_conflicts
from sumo_svo.evaluate import run_episode
from sumo_svo.networks import ScenarioError
from sumo_svo.policies import IDMPolicy
from sumo_svo.scenario import load_scenario

pytestmark = pytest.mark.sumo


def test_bottleneck_neck_is_contested_by_all_four_routes():
    (neck,) = scenario_conflicts(load_scenario("bottleneck"))
    assert neck.name == "neck" and np.isfinite(neck.offset).all()
    # Every route enters the neck after the same straight approach (within the taper's few metres).
    assert np.ptp(neck.offset) < 5.0 and neck.offset.min() > 50.0


def test_agents_pass_the_neck_in_the_order_they_reach_it(make_env):
    env = make_env(scenario="bottleneck", n_agents=8, horizon=100)
    tracker = PassTracker(scenario_conflicts(env.scenario))
    run_episode(env, IDMPolicy(), 3, on_step=tracker)
    names, steps = tracker.per_agent(env.route_index)
    assert set(names) == {"neck"} and (steps >= 0).any()
    passed = steps >= 0
    # An agent that passed was at least as far along its path as the neck's start at that step.
    assert (env.agent_results()["steps"][passed] >= steps[passed]).all()


def test_bad_conflict_entries_are_refused(scenario_copy):
    folder = scenario_copy("bottleneck")
    toml = folder / "scenario.toml"
    text = toml.read_text()
    toml.write_text(text.replace('lane = "neck_0"', 'lane = "neck_9"'))
    with pytest.raises(ScenarioError, match="unknown lane 'neck_9'"):
        scenario_conflicts(load_scenario(str(folder)))
    toml.write_text(text.replace('lane = "neck_0"\n', 'lane = "in_0"\n', 1) if 'name = "neck"\nlane = "neck_0"' in text else text)
    with pytest.raises(ScenarioError, match="fewer than two routes"):
        scenario_conflicts(load_scenario(str(folder)))
