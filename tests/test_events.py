import math

import numpy as np
import pytest

from sumo_svo.config import EventConfig, VehicleConfig
from sumo_svo.events import classify, collisions
from sumo_svo.scenario import load_scenario

pytestmark = pytest.mark.sumo
VEH, EV = VehicleConfig(), EventConfig()


def outcome(poses, routes, background=np.zeros((0, 4)), scenario="bottleneck", active=None):
    poses = np.asarray(poses, dtype=float)
    act = np.ones(len(poses), dtype=bool) if active is None else np.asarray(active)
    return classify(load_scenario(scenario), poses, np.asarray(routes), act, background, VEH, EV)


def test_two_agents_overlapping_on_one_lane_collide():  # C1
    o = outcome([[50.0, -5.25, 0.0, 3.0], [53.0, -5.25, 0.0, 3.0], [80.0, -5.25, 0.0, 3.0]], [0, 0, 0])
    assert o.collision.tolist() == [True, True, False]
    assert not o.departure.any()


def test_side_by_side_overlap_on_adjacent_lanes_collides():  # C2: SUMO misses this one
    o = outcome([[50.0, -3.4, 0.0, 3.0], [50.0, -1.75, 0.0, 3.0]], [0, 1])
    assert o.collision.all()


def test_two_metre_gap_is_not_a_collision():  # C5
    o = outcome([[50.0, -5.25, 0.0, 3.0], [50.0 + 4.2 + 2.0, -5.25, 0.0, 3.0]], [0, 0])
    assert not o.collision.any()


def test_inactive_agents_neither_collide_nor_count():
    o = outcome([[50.0, -5.25, 0.0, 3.0], [52.0, -5.25, 0.0, 3.0]], [0, 0], active=[True, False])
    assert not o.collision.any()


def test_collision_with_a_background_vehicle():
    hit = collisions(np.array([[50.0, 0.0, 0.0, 3.0]]), np.array([True]), np.array([[51.0, 0.5, 0.3, 5.0]]), VEH)
    assert hit.tolist() == [True]


def test_offroad_uses_the_box_scaled_by_0_6():
    # Road edge at y = -7. Scaled half width 0.6 m: centre at -6.3 is inside, at -6.5 pokes out.
    o = outcome([[50.0, -6.3, 0.0, 3.0], [50.0, -6.5, 0.0, 3.0]], [0, 0])
    assert o.offroad.tolist() == [False, True]
    # In the neck (|y| <= 1.75) an agent following the lane-3 path at y = 5.25 is off the road.
    assert outcome([[150.0, 5.25, 0.0, 3.0]], [3]).offroad.all()


def test_offroute_beyond_six_metres():
    o = outcome([[50.0, -5.25 + 5.9, 0.0, 3.0], [50.0, -5.25 + 6.1, 0.0, 3.0]], [0, 0])
    assert o.offroute.tolist() == [False, True]
    assert o.lateral == pytest.approx([5.9, 6.1])


def test_wrong_lane_heading_against_traffic_outside_junctions_only():
    o = outcome([[50.0, -5.25, math.pi, 3.0], [50.0, -5.25, 1.5, 3.0], [115.0, 0.0, math.pi, 3.0]], [0, 0, 1])
    assert o.wrong_lane.tolist() == [True, False, False]


def test_arrival_near_the_destination_and_not_with_a_crash():
    from sumo_svo.geometry import interpolate_polylines

    sc = load_scenario("bottleneck")
    pts, cum, _, goal = sc.route_arrays
    s = np.array([goal[0] - 1.0, goal[0] - EV.arrive_distance - 6.0])  # 8 m apart: no collision
    xy = interpolate_polylines(pts[[0, 0]], cum[[0, 0]], s)
    o = outcome(np.c_[xy, np.zeros(2), np.full(2, 3.0)], [0, 0])
    assert o.arrived.tolist() == [True, False]
    assert o.progress == pytest.approx(s, abs=1e-6)
    crashed = outcome(np.c_[xy[:1], [[math.pi, 3.0]]], [0])  # at the goal, but facing the wrong way
    assert crashed.wrong_lane.all() and not crashed.arrived.any()
