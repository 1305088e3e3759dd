"""Skid-steer base kinematics: velocity and acceleration limits, exact arc integration."""
from __future__ import annotations

import math
from dataclasses import dataclass

from offload_nav.core.geometry import wrap_angle


def clamp(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


def approach(current: float, target: float, max_step: float) -> float:
    """Moves ``current`` toward ``target`` by at most ``max_step``."""
    return current + clamp(target - current, max_step)


def integrate_pose(x: float, y: float, yaw: float, v: float, w: float, dt: float) -> tuple[float, float, float]:
    """Pose after driving at (v, w) for dt on a circular arc (a straight line when w ~ 0)."""
    if abs(w) < 1e-9:
        return x + v * dt * math.cos(yaw), y + v * dt * math.sin(yaw), yaw
    yaw2 = yaw + w * dt
    r = v / w
    return x + r * (math.sin(yaw2) - math.sin(yaw)), y - r * (math.cos(yaw2) - math.cos(yaw)), wrap_angle(yaw2)


@dataclass
class BaseLimits:
    max_vel_x: float
    max_vel_theta: float
    acc_lim_x: float
    acc_lim_theta: float


class SkidSteerBase:
    """Body velocities that follow a commanded (v, w) within the base's limits.

    A skid-steer base turns by slipping its wheels; at the body level it follows the unicycle model,
    which is what its controller (and move_base) command.
    """

    def __init__(self, limits: BaseLimits):
        self.limits = limits
        self.v = 0.0
        self.w = 0.0

    def reset(self) -> None:
        self.v = self.w = 0.0

    def update(self, target_v: float, target_w: float, dt: float) -> tuple[float, float]:
        lim = self.limits
        target_v = clamp(target_v, lim.max_vel_x)
        target_w = clamp(target_w, lim.max_vel_theta)
        self.v = approach(self.v, target_v, lim.acc_lim_x * dt)
        self.w = approach(self.w, target_w, lim.acc_lim_theta * dt)
        return self.v, self.w

    def stop(self) -> None:
        """The base was blocked: it does not move this step."""
        self.v = self.w = 0.0
