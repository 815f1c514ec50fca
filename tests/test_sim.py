import math

import numpy as np
import pytest

from sumo_svo.sim import INVALID_DOUBLE, SumoError, _run_capturing_stderr, centre_to_sumo, is_missing, sumo_to_centre


def test_pose_conversion_round_trip_and_conventions():
    poses = np.array([[10.0, 5.0, 0.0], [0.0, 0.0, math.pi / 2], [3.0, -2.0, -2.5]])
    x, y, angle = centre_to_sumo(poses, 4.2)
    # Heading east (0 rad) is SUMO angle 90 (clockwise from north), north is 0; the front bumper leads by L/2.
    assert angle[:2] == pytest.approx([90.0, 0.0])
    assert (x[0], y[0]) == pytest.approx((12.1, 5.0))
    assert (x[1], y[1]) == pytest.approx((0.0, 2.1))
    back = sumo_to_centre(np.c_[x, y], angle, 4.2)
    assert back == pytest.approx(poses)


def test_invalid_position_sentinel_is_missing():  # R5
    assert is_missing((INVALID_DOUBLE, INVALID_DOUBLE))
    assert is_missing((float("nan"), 0.0))
    assert not is_missing((-1000.0, 20.0))


@pytest.mark.sumo
def test_startup_errors_carry_sumos_own_message(straight_scenario):
    import libsumo

    net = str(straight_scenario / "straight.net.xml")
    error, text = _run_capturing_stderr(lambda: libsumo.start(["sumo", "-n", net, "--step-length", "-1"]))
    assert error is not None and "Process Error" in str(error)  # all libsumo itself says
    assert "step-length" in text  # the real reason, recovered from stderr
    error, text = _run_capturing_stderr(lambda: libsumo.start(["sumo", "-n", str(straight_scenario / "missing.net.xml")]))
    assert error is not None and "missing.net.xml" in text
    libsumo.close()


@pytest.mark.sumo
def test_non_finite_poses_never_reach_sumo(make_env):
    env = make_env(scenario="bottleneck", n_agents=2)
    env.reset(seed=0)
    with pytest.raises(SumoError, match="non-finite"):
        env.bridge.move_agents(env.agent_ids, np.array([[np.nan, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]]))
