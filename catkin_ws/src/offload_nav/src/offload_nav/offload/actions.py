"""What an offloading action means: the range of the scan processed this step, and where.

The thesis' two actions are two ranges: 0 = the 1.2 m scan on the robot, 1 = the 12 m scan in the cloud.
An :class:`ActionSet` generalises them to any increasing list of ranges (``ranges: [1.2, 4.0, 12.0]``):
a range within the robot's own range is mapped on board at that range; a longer one is a cloud query
at that range (the robot keeps mapping its own short scan meanwhile, for safety, as in the thesis).
A privileged baseline may ask for any range with :class:`ScanRange` (the thesis' oracle scans "a bit
beyond" the obstacle ahead); the env and the offload agent node both accept it.

:meth:`ActionSet.plan` turns an action into a :class:`ScanPlan`, which the in-process graph, the
accounting and the ROS nodes all follow, so scan computation (range x beams) and the bytes offloaded
(the clipped scan, :mod:`offload_nav.core.scan_codec`) follow the range chosen.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence, Union

import numpy as np

from offload_nav.core.params import ConfigError
from offload_nav.offload.mdp import CLOUD, ROBOT   # the thesis' two actions: the default set's indices


@dataclass(frozen=True)
class ScanRange:
    """An action asking for a scan of ``metres`` (privileged baselines: any range, not only a listed one)."""
    metres: float

    def __post_init__(self):
        if not (isinstance(self.metres, (int, float)) and math.isfinite(self.metres) and self.metres > 0.0):
            raise ValueError(f"ScanRange: metres must be a positive finite range, got {self.metres!r}")


Action = Union[int, ScanRange]


@dataclass(frozen=True)
class ScanPlan:
    """What one step processes: the robot SLAM's scan range, and the offloaded scans' range (None: none)."""
    robot_range: float
    cloud_range: Optional[float] = None

    @property
    def offloading(self) -> bool:
        return self.cloud_range is not None

    @property
    def scan_range(self) -> float:
        """The range of the scan this step is about: the offloaded one if any, else the robot's."""
        return self.cloud_range if self.cloud_range is not None else self.robot_range

    @property
    def kind(self) -> int:
        """ROBOT or CLOUD: where the step's scan is processed (the colour of trajectories)."""
        return CLOUD if self.offloading else ROBOT


class ActionSet:
    """The discrete actions of the MDP: ``ranges`` (m, increasing); see the module docstring.
    ``ranges`` empty: the thesis' two, ``(robot_range, cloud_range)``."""

    def __init__(self, ranges: Sequence[float] = (), robot_range: float = 1.2, cloud_range: float = 12.0,
                 source: str = "ranges"):
        self.robot_range, self.cloud_range = float(robot_range), float(cloud_range)
        rs = [float(r) for r in ranges] if ranges else [self.robot_range, self.cloud_range]
        for r in rs:
            if not (math.isfinite(r) and 0.0 < r <= self.cloud_range + 1e-9):
                raise ConfigError(f"{source}: range {r!r} m: every range must be in (0, {self.cloud_range:g}] "
                                  "(the sensor's range)")
        if len(rs) < 2 or any(b <= a for a, b in zip(rs, rs[1:])):
            raise ConfigError(f"{source}: {rs}: give two or more ranges, strictly increasing")
        self.ranges = tuple(rs)

    @property
    def n(self) -> int:
        return len(self.ranges)

    @property
    def is_default(self) -> bool:
        """The thesis' two actions: robot_range on board, cloud_range in the cloud."""
        return self.ranges == (self.robot_range, self.cloud_range)

    def check(self, action) -> Action:
        """``action`` as an int index (from an int, a numpy integer or a 0-d array) or the ScanRange it
        is; ValueError naming the valid actions otherwise."""
        if isinstance(action, ScanRange):
            return action
        value = action.item() if isinstance(action, np.ndarray) and action.ndim == 0 else action
        if isinstance(value, (int, np.integer)) and not isinstance(value, bool) and 0 <= value < self.n:
            return int(value)
        raise ValueError(f"action must be an int in 0..{self.n - 1} (ranges {list(self.ranges)}) or a "
                         f"ScanRange, got {action!r}")

    def range_of(self, action: Action) -> float:
        action = self.check(action)
        if isinstance(action, ScanRange):
            return min(float(action.metres), self.cloud_range)
        return self.ranges[action]

    def on_board(self) -> Action:
        """The robot's own scan mapped on board (robot_range): the action an episode starts with and the
        offload agent falls back to; its index when listed, else a ScanRange."""
        i = self.index_of(self.robot_range)
        return ScanRange(self.robot_range) if i is None else i

    def plan(self, action: Action) -> ScanPlan:
        r = self.range_of(action)
        if r <= self.robot_range + 1e-9:
            return ScanPlan(robot_range=r)
        return ScanPlan(robot_range=self.robot_range, cloud_range=r)

    def name(self, action: Action) -> str:
        """"robot" / "cloud" for the thesis' two actions, else "robot 0.8 m", "cloud 4 m"."""
        p = self.plan(action)
        where = "cloud" if p.offloading else "robot"
        return where if self.is_default and not isinstance(action, ScanRange) else f"{where} {p.scan_range:.3g} m"

    def names(self) -> list[str]:
        return [self.name(a) for a in range(self.n)]

    def index_of(self, plan_range: float) -> Optional[int]:
        """The action whose range is ``plan_range`` (None: no listed action has it)."""
        for i, r in enumerate(self.ranges):
            if abs(r - plan_range) <= 1e-6:
                return i
        return None

    def __repr__(self):
        return f"ActionSet({list(self.ranges)}, robot_range={self.robot_range:g})"
