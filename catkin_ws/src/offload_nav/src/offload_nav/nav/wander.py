"""A scripted reactive drive for demos and benchmarks: forward until blocked ahead, then turn."""
from __future__ import annotations


def wander_command(front_clearance: float, speed: float = 0.8, turn_rate: float = 1.5,
                   stop_distance: float = 0.9) -> tuple[float, float]:
    """(v, w): drive at ``speed`` while the front 60 degrees are clear beyond ``stop_distance``,
    otherwise turn left in place."""
    if front_clearance > stop_distance:
        return speed, 0.0
    return 0.0, turn_rate
