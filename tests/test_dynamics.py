import math

import numpy as np
import pytest

from sumo_svo.config import VehicleConfig
from sumo_svo.dynamics import AgentDynamics, action_to_targets, targets_to_action

CFG = VehicleConfig()


def test_action_mapping_ends_and_clipping():
    speed, steer = action_to_targets(np.array([[-1.0, -1.0], [1.0, 1.0], [0.0, 0.0], [3.0, -7.0]]), CFG)
    assert speed == pytest.approx([0.0, 6.0, 3.0, 6.0])
    assert steer == pytest.approx([-math.pi / 4, math.pi / 4, 0.0, -math.pi / 4])
    back = targets_to_action(speed[:3], steer[:3], CFG)
    assert back == pytest.approx(np.array([[-1, -1], [1, 1], [0, 0]], dtype=float))


def test_speed_controller_respects_the_acceleration_limit_and_converges():
    dyn = AgentDynamics(np.zeros((1, 4)), CFG)
    dyn.step(np.array([6.0]), np.array([0.0]), 0.025, 4)  # 0.1 s
    assert dyn.poses[0, 3] <= CFG.max_accel * 0.1 + 1e-9
    for _ in range(40):  # 10 s more
        dyn.step(np.array([6.0]), np.array([0.0]), 0.025, 10)
    assert dyn.poses[0, 3] == pytest.approx(6.0, abs=0.05)
    assert dyn.poses[0, 1] == pytest.approx(0.0) and dyn.poses[0, 2] == pytest.approx(0.0)


def test_braking_stops_without_reversing():
    dyn = AgentDynamics(np.array([[0.0, 0.0, 0.0, 6.0]]), CFG)
    for _ in range(20):
        dyn.step(np.array([0.0]), np.array([0.0]), 0.025, 10)
    assert dyn.poses[0, 3] == 0.0
    x_stop = dyn.poses[0, 0]
    assert x_stop >= 6.0**2 / (2 * CFG.max_accel) - 1e-6  # never brakes harder than the limit


def test_constant_steering_drives_the_bicycle_circle():
    # Centre-of-gravity bicycle: R = l_r / sin(beta), beta = atan(l_r / L * tan(delta)).
    delta = 0.3
    lr = CFG.wheelbase / 2
    radius = lr / math.sin(math.atan(lr / CFG.wheelbase * math.tan(delta)))
    dyn = AgentDynamics(np.array([[0.0, 0.0, 0.0, 3.0]]), CFG)
    dyn.steer[:] = delta
    pts = []
    for _ in range(400):
        dyn.step(np.array([3.0]), np.array([delta]), 0.005, 10)
        pts.append(dyn.poses[0, :2].copy())
    pts = np.array(pts)
    # Fit a circle (algebraic least squares) to the trajectory.
    A = np.c_[2 * pts, np.ones(len(pts))]
    b = (pts**2).sum(1)
    cx, cy, c = np.linalg.lstsq(A, b, rcond=None)[0]
    assert math.sqrt(c + cx**2 + cy**2) == pytest.approx(radius, rel=1e-3)


def test_steering_rate_is_limited():
    dyn = AgentDynamics(np.array([[0.0, 0.0, 0.0, 3.0]]), CFG)
    dyn.step(np.array([3.0]), np.array([CFG.max_steer]), 0.025, 4)  # 0.1 s
    assert dyn.steer[0] == pytest.approx(CFG.max_steer_rate * 0.1)


def test_inactive_agents_do_not_move_and_batches_are_independent():
    start = np.array([[0.0, 0.0, 0.0, 3.0], [10.0, 5.0, 1.0, 2.0], [0.0, 0.0, 0.0, 3.0]])
    dyn = AgentDynamics(start, CFG)
    dyn.step(np.array([3.0, 3.0, 3.0]), np.array([0.1, 0.2, 0.1]), 0.025, 10, active=np.array([True, False, True]))
    assert dyn.poses[1] == pytest.approx(start[1])
    assert dyn.poses[0] == pytest.approx(dyn.poses[2])
    assert dyn.poses[0, 0] > 0.5


DIRECT = VehicleConfig(control="direct")


def test_direct_control_maps_actions_to_acceleration_and_steering_as_the_authors_code():
    accel, steer = action_to_targets(np.array([[-1.0, -1.0], [1.0, 1.0], [0.5, 0.0], [3.0, -7.0]]), DIRECT)
    assert accel == pytest.approx([-5.0, 5.0, 2.5, 5.0])
    assert steer == pytest.approx([-math.pi / 4, math.pi / 4, 0.0, -math.pi / 4])
    # the inverse asks for the acceleration that reaches the speed within the horizon
    back = targets_to_action(np.array([4.0, 0.0]), np.array([0.1, 0.0]), DIRECT, current_speed=np.array([3.0, 3.0]), horizon=0.25)
    assert back == pytest.approx(np.array([[0.8, 0.1 / (math.pi / 4)], [-1.0, 0.0]]))
    with pytest.raises(ValueError, match="current_speed"):
        targets_to_action(np.array([4.0]), np.array([0.0]), DIRECT)


def test_direct_control_integrates_the_commanded_acceleration_and_clips_the_speed():
    dyn = AgentDynamics(np.zeros((2, 4)), DIRECT)
    dyn.step(np.array([5.0, -5.0]), np.array([0.0, 0.0]), 0.025, 10)  # 0.25 s
    assert dyn.poses[:, 3] == pytest.approx([1.25, 0.0])  # v = a t; no reversing
    assert dyn.poses[0, 0] == pytest.approx(0.5 * 5.0 * 0.25**2 - 0.5 * 5.0 * 0.025 * 0.25, rel=1e-6)  # explicit Euler
    for _ in range(8):
        dyn.step(np.array([5.0, 0.0]), np.array([0.0, 0.0]), 0.025, 10)
    assert dyn.poses[0, 3] == pytest.approx(DIRECT.max_speed)  # clipped at the speed limit


def test_direct_control_applies_the_steering_angle_at_once():
    direct, pid = AgentDynamics(np.array([[0.0, 0.0, 0.0, 3.0]]), DIRECT), AgentDynamics(np.array([[0.0, 0.0, 0.0, 3.0]]), CFG)
    direct.step(np.array([0.0]), np.array([0.3]), 0.025, 1)
    pid.step(np.array([3.0]), np.array([0.3]), 0.025, 1)
    assert direct.steer[0] == pytest.approx(0.3)  # no PID, no rate limit
    assert pid.steer[0] == pytest.approx(CFG.max_steer_rate * 0.025)  # the rate limit binds under PID
    # the authors' model: no slip angle, the car moves along its heading and turns at v tan(delta) / L
    assert direct.poses[0, 2] == pytest.approx(3.0 * 0.025 * math.tan(0.3) / DIRECT.wheelbase)
    assert direct.poses[0, 1] == pytest.approx(0.0) and direct.poses[0, 0] == pytest.approx(3.0 * 0.025)


def test_an_unknown_control_mode_is_refused_naming_both():
    from sumo_svo.config import ConfigError, EnvConfig

    with pytest.raises(ConfigError, match="vehicle.control='torque'.*'pid'.*'direct'"):
        EnvConfig(vehicle=VehicleConfig(control="torque")).validate()
    for bad in ({"max_accel": 0.0}, {"max_steer": -0.1}):
        with pytest.raises(ConfigError, match="both must be > 0"):
            EnvConfig(vehicle=VehicleConfig(**bad)).validate()
