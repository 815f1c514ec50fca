import numpy as np
import pytest

from sumo_svo.networks import ScenarioError
from sumo_svo.scenario import CENTERLINE, ROUTE, SIDELINE, load_scenario
from tests.conftest import write_straight_scenario

pytestmark = pytest.mark.sumo


@pytest.mark.parametrize("name, routes", [("bottleneck", 4), ("merge", 5)])
def test_builtin_scenarios_hold_twenty_agents(name, routes):
    sc = load_scenario(name)
    assert len(sc.routes) == routes
    for layout in sc.layouts:
        slots = sc.spawn_slots(layout)
        assert slots.capacity >= 20, layout
        # Spawn slots on the same lane are at least a body length plus a gap apart.
        for lane in set(slots.lane):
            xy = slots.xy[[i for i, l in enumerate(slots.lane) if l == lane]]
            assert np.linalg.norm(np.diff(xy, axis=0), axis=1).min() >= 4.2 + 2 * 1.0 - 1e-9, (layout, lane)


def test_merge_has_ramp_and_main_paths_meeting():
    sc = load_scenario("merge")
    assert {r.id for r in sc.routes} == {"main0", "main1", "main2", "ramp0", "ramp1"}
    ramp1, main0 = (next(r for r in sc.routes if r.id == i) for i in ("ramp1", "main0"))
    assert ramp1.points[-1][1] > main0.points[-1][1]  # ramp1 ends left of main lane 0: it must cross it


def test_drivable_and_junction_rasters():
    sc = load_scenario("bottleneck")
    pts = np.array([[50.0, -5.25], [50.0, 6.9], [50.0, 7.3], [150.0, 0.0], [150.0, 2.0], [115.0, 0.0], [115.0, 6.5]])
    assert sc.drivable.lookup(pts).tolist() == [True, True, False, True, False, True, False]
    assert sc.junction.lookup(np.array([[115.0, 0.0], [50.0, 0.0], [185.0, 0.0]])).tolist() == [True, False, True]
    assert not sc.drivable.lookup(np.array([[-50.0, 0.0]]))[0]  # outside the grid


def test_static_elements_cover_each_kind_with_at_most_p_points():
    sc = load_scenario("merge")
    st = sc.static
    assert set(np.unique(st.kind)) == {CENTERLINE, SIDELINE, ROUTE}
    assert st.points.shape[1] == 10 and st.valid.sum(1).min() >= 2
    assert (st.owner[st.kind == ROUTE] >= 0).all() and (st.owner[st.kind != ROUTE] == -1).all()
    steps = np.linalg.norm(np.diff(st.points[..., :2], axis=1), axis=-1)[st.valid[:, 1:]]
    assert steps.max() <= 2.0 + 1e-4


def test_sidelines_bound_the_bottleneck_without_closing_its_ends():
    lines = load_scenario("bottleneck").sidelines()
    assert len(lines) == 2
    for line in lines:
        assert np.abs(line[:, 1]).max() == pytest.approx(7.0, abs=0.15)
        assert line[:, 0].min() < 1.0 and line[:, 0].max() > 299.0


def test_disconnected_route_is_refused(tmp_path):
    folder = write_straight_scenario(tmp_path / "s", extra_toml='\n[[route]]\nid = "bad"\nlanes = ["road_0", "road_1"]\n')
    with pytest.raises(ScenarioError, match="route 'bad'.*'road_0' is not connected to lane 'road_1'"):
        load_scenario(folder)


def test_unknown_lane_in_route_is_refused(tmp_path):
    folder = write_straight_scenario(tmp_path / "s", extra_toml='\n[[route]]\nid = "bad"\nlanes = ["road_7"]\n')
    with pytest.raises(ScenarioError, match="lane 'road_7' is not in"):
        load_scenario(folder)


def test_spawn_zone_needs_a_route(tmp_path):
    folder = write_straight_scenario(tmp_path / "s", lanes=1)
    toml = folder / "scenario.toml"
    toml.write_text(toml.read_text().replace('[[route]]\nid = "r0"\nlanes = ["road_0"]\n', ""))
    with pytest.raises(ScenarioError, match="declares no"):
        load_scenario(folder)


def test_malformed_toml(tmp_path):
    folder = write_straight_scenario(tmp_path / "s")
    (folder / "scenario.toml").write_text("name = [unclosed")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(folder)
