"""Stuck detection and recovery behaviours (move_base's rotate and back-off recoveries), ROS-free.

The navigator is *stuck* when the local planner has found no valid trajectory for
``controller_patience`` seconds, or when the robot has not moved ``oscillation_distance`` within
``oscillation_timeout`` (move_base's oscillation check). It then runs the next behaviour of
``recovery_behaviors`` (cyclically): ``backoff`` reverses straight by ``backoff_distance``, ``rotate``
turns in place by ``rotate_angle``; each stops early where its next pose would collide. After
``max_recoveries`` recoveries without progress, or ``progress_timeout`` seconds in which the distance to
the goal along the plan has not fallen by ``progress_distance``, the goal fails.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from offload_nav.core.geometry import wrap_angle
from offload_nav.core.params import ConfigError, param, validate
from offload_nav.nav.costmap import Costmap

BEHAVIORS = ("backoff", "rotate")


@dataclass
class RecoveryConfig:
    """Stuck detection and recovery (navigator ``~params``; see config/recovery.yaml)."""
    controller_patience: float = param(3.0, "Seconds without a valid local trajectory before a recovery "
                                            "(move_base's name)", lo=0.0, hi=3600.0)
    planner_patience: float = param(5.0, "Seconds of failed planning before the goal ends with NO_PATH "
                                         "(move_base's name); 0 ends it at the first failure", lo=0.0, hi=3600.0)
    oscillation_timeout: float = param(10.0, "Seconds within which the robot must move oscillation_distance, "
                                             "else a recovery; 0 disables (move_base's name)", lo=0.0, hi=3600.0)
    oscillation_distance: float = param(0.3, "Metres the robot must move within oscillation_timeout",
                                        lo=0.0, hi=100.0)
    progress_timeout: float = param(60.0, "Seconds without progress toward the goal before the goal fails",
                                    lo=0.0, lo_open=True, hi=1.0e6)
    progress_distance: float = param(0.3, "Decrease of the distance to the goal along the plan, m, that "
                                          "counts as progress", lo=0.0, lo_open=True, hi=100.0)
    max_recoveries: int = param(6, "Recoveries without progress before the goal fails", lo=0, hi=1000)
    recovery_behaviors: list = param(["backoff", "rotate"], "Behaviours run in turn when stuck: backoff, "
                                                            "rotate")
    backoff_speed: float = param(0.2, "Reverse speed of the back-off, m/s", lo=0.0, lo_open=True, hi=5.0)
    backoff_distance: float = param(0.3, "Distance of the back-off, m", lo=0.0, lo_open=True, hi=10.0)
    rotate_speed: float = param(1.0, "Turn rate of the rotate recovery, rad/s", lo=0.0, lo_open=True, hi=20.0)
    rotate_angle: float = param(2.0 * math.pi, "Angle of the rotate recovery, rad (a full turn shows the "
                                               "surroundings to SLAM)", lo=0.0, lo_open=True, hi=20.0)

    def __post_init__(self):
        validate(self, "RecoveryConfig")
        bad = [b for b in self.recovery_behaviors if b not in BEHAVIORS]
        if bad:
            raise ConfigError(f"RecoveryConfig: parameter 'recovery_behaviors' has unknown behaviour(s) {bad}; "
                              f"known: {list(BEHAVIORS)}")


class RecoveryBehavior:
    """One running recovery: call :meth:`command` each cycle until it returns ``None`` (done)."""

    def __init__(self, kind: str, config: RecoveryConfig, pose: tuple[float, float, float], t: float,
                 direction: float = 1.0):
        self.kind = kind
        self.config = config
        self.start_pose = pose
        self.t0 = t
        self.direction = 1.0 if direction >= 0 else -1.0
        self.turned = 0.0
        self.last_yaw = pose[2]
        c = config
        duration = (c.backoff_distance / c.backoff_speed) if kind == "backoff" else (c.rotate_angle / c.rotate_speed)
        self.deadline = t + 2.0 * duration + 2.0     # a blocked behaviour ends anyway

    def command(self, pose: tuple[float, float, float], t: float, costmap: Optional[Costmap],
                dt: float) -> Optional[tuple[float, float]]:
        c = self.config
        x, y, yaw = pose
        if t > self.deadline:
            return None
        if self.kind == "backoff":
            if math.hypot(x - self.start_pose[0], y - self.start_pose[1]) >= c.backoff_distance:
                return None
            if costmap is not None and not bool(costmap.footprint_collides(x, y, yaw)):
                look = max(0.1, 3.0 * c.backoff_speed * dt)
                if bool(costmap.footprint_collides(x - look * math.cos(yaw), y - look * math.sin(yaw), yaw)):
                    return None
            return -c.backoff_speed, 0.0
        self.turned += abs(wrap_angle(yaw - self.last_yaw))
        self.last_yaw = yaw
        if self.turned >= c.rotate_angle - 0.05:
            return None
        if costmap is not None and not bool(costmap.footprint_collides(x, y, yaw)):
            nxt = yaw + self.direction * max(0.1, 3.0 * c.rotate_speed * dt)
            if bool(costmap.footprint_collides(x, y, nxt)):
                return None
        return 0.0, self.direction * c.rotate_speed


class ProgressMonitor:
    """Watches for oscillation (no motion) and for lack of progress toward the goal."""

    def __init__(self, config: RecoveryConfig):
        self.config = config
        self.reset(None, 0.0)

    def reset(self, pose: Optional[tuple[float, float, float]], t: float) -> None:
        self.anchor = pose
        self.anchor_t = t
        self.best = math.inf
        self.progress_t = t

    def rebase(self, distance_to_goal: float) -> None:
        """A new plan: measure progress against its distance from now on (the timer keeps running)."""
        self.best = distance_to_goal

    def moved(self, pose: tuple[float, float, float], t: float) -> None:
        """Records motion; resets the oscillation clock once the robot moved oscillation_distance."""
        if self.anchor is None or math.hypot(pose[0] - self.anchor[0], pose[1] - self.anchor[1]) >= \
                self.config.oscillation_distance:
            self.anchor, self.anchor_t = pose, t

    def oscillating(self, t: float) -> bool:
        c = self.config
        return c.oscillation_timeout > 0.0 and t - self.anchor_t > c.oscillation_timeout

    def update_progress(self, distance_to_goal: float, t: float) -> bool:
        """Returns True when this is progress (the distance fell by progress_distance below the best)."""
        if not math.isfinite(distance_to_goal):
            return False
        if not math.isfinite(self.best):
            self.best = distance_to_goal
            return False
        if distance_to_goal <= self.best - self.config.progress_distance:
            self.best = distance_to_goal
            self.progress_t = t
            return True
        return False

    def no_progress_for(self, t: float) -> float:
        return t - self.progress_t
