"""Spawn layouts (scenario data, chosen per run) and given SVOs at reset."""
from __future__ import annotations

import json

import numpy as np
import pytest

from sumo_svo.config import ConfigError, EnvConfig, TrainConfig
from sumo_svo.networks import ScenarioError, spawn_layouts, scenario_dir
from sumo_svo.scenario import load_scenario
from tests.conftest import write_straight_scenario

pytestmark = pytest.mark.sumo


@pytest.mark.parametrize("scenario, counts", [("bottleneck", {"sparse": 44, "packed": 20, "paper": 20}),
                                              ("merge", {"sparse": 35, "packed": 25, "paper": 20})])
def test_builtin_layouts_and_their_slot_counts(scenario, counts):
    sc = load_scenario(scenario)
    assert {k: sc.spawn_slots(k).capacity for k in sc.layouts} == counts
    assert sc.default_layout in sc.layouts
    # The paper layout: 8.2 m between the slots of a lane (4 poses per path, their 2.05 m point spacing).
    paper = sc.spawn_slots("paper")
    for lane in set(paper.lane):
        pos = np.sort(paper.position[[i for i, l in enumerate(paper.lane) if l == lane]])
        assert np.diff(pos) == pytest.approx(8.2)


def test_density_knobs_change_the_slots():
    sc = load_scenario("bottleneck")
    assert sc.spawn_slots("sparse", length=32.0).capacity == 20  # 5-37 m every 8 m on 4 lanes
    assert sc.spawn_slots("sparse", length=32.0, spacing=16.0).capacity == 12
    assert sc.spawn_slots("sparse").capacity == 44  # the cached default is not changed by the knobs


def test_no_overlapping_spawns_at_the_densest_setting(make_env):
    # 6.2 m is the least gap of two 4.2 m bodies jittered by +-1 m towards each other.
    env = make_env(scenario="bottleneck", spawn="sparse", spawn_spacing=6.2, spawn_length=80.0, n_agents=20)
    assert env.slots.capacity == 4 * 13
    for seed in range(5):
        env.reset(seed=seed)
        p = env.dynamics.poses
        for lane in set(env.slots.lane):
            ids = [i for i in range(env.n) if abs(p[i, 1] - env.slots.xy[env.slots.lane.index(lane), 1]) < 0.1]
            x = np.sort(p[ids, 0])
            assert (np.diff(x) >= 4.2 - 1e-9).all()  # no two bodies of a lane overlap
    with pytest.raises(ConfigError, match="5.00 m apart.*need 6.20 m"):
        make_env(scenario="bottleneck", spawn="sparse", spawn_spacing=5.0)
    with pytest.raises(ConfigError, match="'paper' lists fixed `positions`.*env.spawn_spacing"):  # not a silent no-op
        make_env(scenario="bottleneck", spawn="paper", spawn_spacing=7.0)


def test_a_layout_too_small_for_the_agents_is_refused_with_the_fixes(make_env):
    with pytest.raises(ConfigError, match=r"21 agents requested but spawn layout 'paper'.*holds 20.*env.spawn_length"):
        make_env(scenario="bottleneck", spawn="paper", n_agents=21)
    with pytest.raises(ConfigError, match=r"spawn='ring'.*\['packed', 'paper', 'sparse'\]"):
        EnvConfig(scenario="bottleneck", spawn="ring").validate()
    with pytest.raises(ConfigError, match="spawn_length=-3"):
        EnvConfig(scenario="bottleneck", spawn_length=-3).validate()


def test_same_seed_same_spawns_and_the_layout_is_recorded(make_env):
    a = make_env(scenario="merge", spawn="paper", n_agents=12)
    first = a.reset(seed=7)[1]["route_index"], a.dynamics.poses.copy()
    again = a.reset(seed=7)[1]["route_index"], a.dynamics.poses.copy()
    assert np.array_equal(first[0], again[0]) and np.array_equal(first[1], again[1])
    other = a.reset(seed=8)[1]["route_index"], a.dynamics.poses.copy()
    assert not np.array_equal(first[1], other[1])
    assert a.cfg.spawn == "paper" and a.cfg.to_dict()["spawn"] == "paper"
    assert EnvConfig(scenario="merge").validate().spawn == load_scenario("merge").default_layout


def test_configs_saved_before_layouts_mean_the_sparse_layout():
    saved = TrainConfig(env=EnvConfig(scenario="merge")).to_dict()
    del saved["env"]["spawn"]
    assert TrainConfig.from_saved(saved).env.spawn == "sparse"
    committed = json.loads(open(scenario_dir("bottleneck").parents[1] / "checkpoints" / "bottleneck-macad-sparse-s0" / "config.json").read())
    assert TrainConfig.from_saved(committed).validate().env.spawn == "sparse"


def test_old_and_named_layout_forms_of_scenario_toml(tmp_path):
    legacy = write_straight_scenario(tmp_path / "legacy")
    default, layouts = spawn_layouts(legacy)
    assert default == "default" and len(layouts["default"]) == 2  # top-level [[spawn]] zones: one layout
    named = write_straight_scenario(tmp_path / "named")
    text = (named / "scenario.toml").read_text().replace("[[spawn]]", "[[spawn.wide]]")
    (named / "scenario.toml").write_text(text + '\n[spawn]\ndefault = "tight"\n')
    with pytest.raises(ScenarioError, match=r"default = 'tight' is not a layout.*\['wide'\]"):
        spawn_layouts(named)


def test_reset_takes_given_svos_and_keeps_the_seeds_episode(make_env):
    env = make_env(scenario="bottleneck", n_agents=6)
    _, drawn = env.reset(seed=4)
    poses = env.dynamics.poses.copy()
    given = np.array([0.0, 0.2, 0.4, 0.6, 0.8, 1.0])
    obs, info = env.reset(seed=4, options={"svo": given})
    assert np.array_equal(info["svo"], given) and np.array_equal(env.svo, given)
    assert np.array_equal(env.dynamics.poses, poses)  # the same spawns and routes
    assert np.array_equal(info["route_index"], drawn["route_index"]) and info["sumo_seed"] == drawn["sumo_seed"]
    assert not np.array_equal(drawn["svo"], given)
    with pytest.raises(ConfigError, match="one per agent"):
        env.reset(seed=4, n_agents=5, options={"svo": given})
    with pytest.raises(ConfigError, match=r"SVO in \[0, 1\]"):
        env.reset(seed=4, options={"svo": [0.5, 1.5]})
    with pytest.raises(ConfigError, match="unknown key"):
        env.reset(seed=4, options={"lcf": [0.5]})


def test_the_pettingzoo_view_passes_options():
    from sumo_svo.env import SVOParallelEnv

    env = SVOParallelEnv(EnvConfig(scenario="bottleneck", n_agents=3))
    try:
        _, infos = env.reset(seed=1, options={"svo": [0.1, 0.5, 0.9]})
        assert [infos[a]["svo"] for a in env.agents] == pytest.approx([0.1, 0.5, 0.9])
    finally:
        env.close()


def test_a_checkpoint_is_evaluated_at_its_training_density(tmp_path):
    """eval / voi / collect carry the layout and both density knobs of the training config, unless given."""
    import argparse

    from sumo_svo.cli import _default_spawn

    ckpt = tmp_path / "best.pt"
    ckpt.write_bytes(b"")
    config = TrainConfig(env=EnvConfig(scenario="bottleneck", spawn="sparse", spawn_length=32.0)).validate().to_dict()
    (tmp_path / "best.json").write_text(json.dumps({"config": config}))
    args = argparse.Namespace(checkpoint=str(ckpt), scenario=None, set=["horizon=50"])
    meta = _default_spawn(args, "bottleneck")
    assert args.set == ["horizon=50", "spawn=sparse", "spawn_length=32.0"]
    assert meta == {"trained_spawn": {"spawn": "sparse", "spawn_length": 32.0, "spawn_spacing": None}}
    told = argparse.Namespace(checkpoint=str(ckpt), scenario=None, set=["env.spawn_spacing=9"])
    assert _default_spawn(told, "bottleneck") == {} and told.set == ["env.spawn_spacing=9"]  # the user's choice stands


def test_a_checkpoint_drives_the_vehicle_it_was_trained_on(tmp_path):
    """eval / voi / collect carry vehicle.control of the training config (old configs: pid), unless given."""
    import argparse

    from sumo_svo.cli import _default_control
    from sumo_svo.config import VehicleConfig

    ckpt = tmp_path / "best.pt"
    ckpt.write_bytes(b"")
    config = TrainConfig(env=EnvConfig(vehicle=VehicleConfig(control="direct"))).validate().to_dict()
    (tmp_path / "best.json").write_text(json.dumps({"config": config}))
    args = argparse.Namespace(checkpoint=str(ckpt), set=["horizon=50"])
    assert _default_control(args) == {"trained_control": "direct"} and args.set == ["horizon=50", "vehicle.control=direct"]
    told = argparse.Namespace(checkpoint=str(ckpt), set=["env.vehicle.control=pid"])
    assert _default_control(told) == {} and told.set == ["env.vehicle.control=pid"]  # the user's choice stands
    del config["env"]["vehicle"]["control"]  # saved before the option
    (tmp_path / "best.json").write_text(json.dumps({"config": config}))
    old = argparse.Namespace(checkpoint=str(ckpt), set=[])
    assert _default_control(old) == {} and old.set == []


def test_the_layout_picture_draws_one_panel_per_layout_and_refuses_an_unknown_one(tmp_path, capsys):
    import matplotlib.image as mpimg

    from sumo_svo.cli import main

    assert main(["plot", "layouts", "--scenario", "merge", "--out", str(tmp_path / "all.png")]) == 0
    assert main(["plot", "layouts", "--scenario", "merge", "--layouts", "paper", "--out", str(tmp_path / "one.png")]) == 0
    every, one = mpimg.imread(tmp_path / "all.png"), mpimg.imread(tmp_path / "one.png")
    assert every.shape[0] == one.shape[0] and every.shape[1] == pytest.approx(3 * one.shape[1], rel=0.02)  # side by side
    assert main(["plot", "layouts", "--scenario", "merge", "--layouts", "paper", "--out", str(tmp_path / "noext")]) == 0
    assert (tmp_path / "noext").stat().st_size > 0  # matplotlib's default format, not one named after ".partial"
    assert not list(tmp_path.glob("*.partial*"))
    assert main(["plot", "layouts", "--scenario", "merge", "--layouts", "nosuch", "--out", str(tmp_path / "x.png")]) != 0
    assert "nosuch" in capsys.readouterr().err and not (tmp_path / "x.png").exists()


def test_trained_layout_of_the_committed_runs_before_and_after_the_default_changed():
    from sumo_svo.learned import trained_layout

    root = scenario_dir("bottleneck").parents[1] / "checkpoints"
    assert trained_layout(root / "bottleneck-truesvo-sparse-s0" / "best.pt")["spawn"] == "sparse"  # saved before layouts
    assert trained_layout(root / "bottleneck-macad-s0" / "best.pt") == {"spawn": "paper", "spawn_length": None, "spawn_spacing": None}
    assert load_scenario("bottleneck").default_layout == "paper" and load_scenario("merge").default_layout == "sparse"
