"""Wheel odometry with drift: the robot's own, noisy estimate of how far it moved."""
from __future__ import annotations

import math

import numpy as np

from offload_nav.core.geometry import wrap_angle
from offload_nav.sim.kinematics import integrate_pose


class DriftingOdometry:
    """Integrates the true motion of each step with multiplicative noise.

    Per step, the travelled distance is scaled by (1 + N(0, linear_noise)), the rotation by
    (1 + N(0, angular_noise)), and a yaw error of N(0, yaw_drift) rad per metre travelled is added:
    the errors of a skid-steer base whose wheels slip when turning.
    """

    def __init__(self, linear_noise: float, angular_noise: float, yaw_drift: float, rng: np.random.Generator):
        self.linear_noise = linear_noise
        self.angular_noise = angular_noise
        self.yaw_drift = yaw_drift
        self.rng = rng
        self.reset()

    def reset(self) -> None:
        self.x = self.y = self.yaw = 0.0
        self.v = self.w = 0.0

    def update(self, v: float, w: float, dt: float) -> None:
        """v, w: the base's true body velocities over the step just taken."""
        dist = v * dt
        rot = w * dt
        if self.linear_noise > 0 and dist != 0.0:
            dist *= 1.0 + self.rng.normal(0.0, self.linear_noise)
        if self.angular_noise > 0 and rot != 0.0:
            rot *= 1.0 + self.rng.normal(0.0, self.angular_noise)
        if self.yaw_drift > 0 and dist != 0.0:
            rot += self.rng.normal(0.0, self.yaw_drift * math.sqrt(abs(dist)))
        self.v, self.w = dist / dt, rot / dt
        self.x, self.y, self.yaw = integrate_pose(self.x, self.y, self.yaw, self.v, self.w, dt)
        self.yaw = wrap_angle(self.yaw)
