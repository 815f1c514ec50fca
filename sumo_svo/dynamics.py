"""Vehicle motion of the learned agents: action mapping, PID controllers and a kinematic bicycle model.

All state is held in arrays over agents and advanced with numpy; SUMO only receives the resulting
poses (see sim.py). The bicycle model is referenced at the centre of gravity, midway between the
axles (Rajamani, "Vehicle Dynamics and Control", 2.2):

    beta  = atan(l_r / L * tan(delta))          slip angle at the centre of gravity
    x'    = v cos(theta + beta)
    y'    = v sin(theta + beta)
    theta'= v / l_r * sin(beta)
    v'    = a

so a constant steering angle delta drives a circle of radius l_r / sin(beta). Under control "direct"
the motion is the authors' model instead (no slip angle; see kernels.direct_bicycle).
"""
from __future__ import annotations

import numpy as np

from .config import VehicleConfig


def action_to_targets(actions: np.ndarray, cfg: VehicleConfig) -> tuple[np.ndarray, np.ndarray]:
    """Map actions (N, 2) in [-1, 1] to the commands of `AgentDynamics.step`: under control "pid" a target
    speed [0, max_speed] m/s and a target steering angle [-max_steer, max_steer] rad; under "direct" an
    acceleration [-max_accel, max_accel] m/s^2 and the steering angle."""
    a = np.clip(actions, -1.0, 1.0)
    if cfg.control == "direct":
        return a[:, 0] * cfg.max_accel, a[:, 1] * cfg.max_steer
    return (a[:, 0] + 1.0) * 0.5 * cfg.max_speed, a[:, 1] * cfg.max_steer


def targets_to_action(speed: np.ndarray, steer: np.ndarray, cfg: VehicleConfig, current_speed: np.ndarray | None = None,
                      horizon: float | None = None) -> np.ndarray:
    """The action (N, 2), clipped to [-1, 1], that asks for `speed` [m/s] and steering angle `steer` [rad]:
    the inverse of `action_to_targets` under "pid"; under "direct" the acceleration that reaches `speed`
    from `current_speed` in `horizon` seconds (both needed there)."""
    if cfg.control == "direct":
        if current_speed is None or horizon is None:
            raise ValueError("targets_to_action under control='direct' needs current_speed and horizon")
        first = (np.asarray(speed) - np.asarray(current_speed)) / (horizon * cfg.max_accel)
    else:
        first = 2.0 * np.asarray(speed) / cfg.max_speed - 1.0
    return np.clip(np.stack([first, np.asarray(steer) / cfg.max_steer], axis=1), -1.0, 1.0)


class AgentDynamics:
    """Bicycle-model agents under PID control.

    poses: (N, 4) float64 [x, y, heading, speed] of the centre of gravity (heading in rad, CCW from +x).
    steer: (N,) current steering angle [rad].
    """

    def __init__(self, poses: np.ndarray, cfg: VehicleConfig):
        self.cfg = cfg
        self.poses = np.array(poses, dtype=np.float64)
        n = len(self.poses)
        self.steer = np.zeros(n)
        self._speed_integral = np.zeros(n)
        self._speed_prev_error = np.full(n, np.nan)  # NaN = no derivative in the first control step
        self._steer_integral = np.zeros(n)
        self._steer_prev_error = np.full(n, np.nan)

    def step(self, target_speed: np.ndarray, target_steer: np.ndarray, dt: float, substeps: int, active: np.ndarray | None = None) -> None:
        """Advance `substeps` control steps of `dt` seconds towards the targets (under control "direct":
        with `target_speed` the acceleration and `target_steer` the steering angle, applied as they are;
        see `action_to_targets`); inactive rows stay put (and cost nothing: only the active rows are integrated)."""
        from . import kernels  # numba loads on the first step, not at import
        cfg = self.cfg
        lr = cfg.wheelbase / 2
        half_ratio = lr / cfg.wheelbase
        rows = np.arange(len(self.poses)) if active is None else np.flatnonzero(active)
        if not len(rows):
            return
        # Row-gathered copies, advanced in place by the compiled loop, then written back.
        x, y, th, v = (np.ascontiguousarray(self.poses[rows, i]) for i in range(4))
        steer = self.steer[rows]
        if cfg.control == "direct":
            kernels.direct_bicycle(x, y, th, v, steer, np.asarray(target_speed, dtype=np.float64)[rows],
                                   np.asarray(target_steer, dtype=np.float64)[rows], float(dt), int(substeps),
                                   float(cfg.wheelbase), float(cfg.max_speed))
            self.steer[rows] = steer
            self.poses[rows] = np.stack([x, y, th, v], axis=1)
            return
        s_int, s_prev = self._speed_integral[rows], self._speed_prev_error[rows]
        w_int, w_prev = self._steer_integral[rows], self._steer_prev_error[rows]
        kernels.pid_bicycle(x, y, th, v, steer, s_int, s_prev, w_int, w_prev,
                            np.asarray(target_speed, dtype=np.float64)[rows], np.asarray(target_steer, dtype=np.float64)[rows],
                            float(dt), int(substeps), *map(float, (
                                lr, half_ratio, cfg.speed_kp, cfg.speed_ki, cfg.speed_kd, cfg.speed_integral_limit,
                                cfg.max_accel, cfg.steer_kp, cfg.steer_ki, cfg.steer_kd, cfg.max_steer_rate, cfg.max_steer)))
        self.steer[rows] = steer
        self._speed_integral[rows], self._speed_prev_error[rows] = s_int, s_prev
        self._steer_integral[rows], self._steer_prev_error[rows] = w_int, w_prev
        self.poses[rows] = np.stack([x, y, th, v], axis=1)
