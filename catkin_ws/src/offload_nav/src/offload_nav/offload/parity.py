"""Do the fast env and the ROS graph agree? The figures a parity check compares, and the comparison.

The same policy, world and seed run through :class:`offload_nav.offload.env.OffloadNavEnv` and through the
running graph (:class:`offload_nav.ros.ros_env.NavigationEnvROS`); their episode summaries are
compared here (``bench/parity.py``, ``test/graph/parity.test``).
"""
from __future__ import annotations

import math

import numpy as np

METRICS = ("cloud_queries", "bytes_offloaded", "scan_computation", "path_length", "time_to_goal")
"""Compared as ratios ROS / fast env of their means over episodes."""
TOLERANCE = 0.15
"""Each ratio must lie within 1 +- this (15 %: room for the graph's timing jitter, which the fast env has not)."""
COUNTED = ("cloud_queries",)
"""Whole decisions: they also agree when the means differ by at most one decision over the episodes
compared (with 4-5 queries an episode, one query flipped by timing is 20-25 %)."""
MAP_QUANTUM = ("bytes_offloaded",)
"""Bytes follow the cloud maps delivered (about 1 Hz while offloading), and whether a map lands just before
or after a query ends is timing: they also agree when, with one cloud map per episode taken off the
difference, they are within the tolerance (a 240 kB map is 14 % of a 7-map episode's bytes)."""


def mean_of(episodes: list[dict], metric: str) -> float:
    v = [float(e[metric]) for e in episodes if e.get(metric) is not None and not math.isnan(float(e[metric]))]
    return float(np.mean(v)) if v else math.nan


def compare(env_episodes: list[dict], ros_episodes: list[dict]) -> dict:
    """``success_equal`` (every pair of episodes, in order, succeeded or failed alike) and, per metric,
    the ratio ROS / fast env of the means (``nan`` when the env's mean is 0 or missing)."""
    if len(env_episodes) != len(ros_episodes) or not env_episodes:
        raise ValueError(f"compare: need as many env episodes as ROS episodes (>= 1), got "
                         f"{len(env_episodes)} and {len(ros_episodes)}")
    out = {"success_equal": all(bool(a["success"]) == bool(b["success"])
                                for a, b in zip(env_episodes, ros_episodes)), "episodes": len(env_episodes)}
    for m in METRICS:
        e, r = mean_of(env_episodes, m), mean_of(ros_episodes, m)
        out[m] = r / e if e and math.isfinite(e) and math.isfinite(r) else (1.0 if e == r == 0 else math.nan)
        out[m + "_diff"] = r - e
    sizes = [float(e["bytes_down"]) / float(e["cloud_maps_received"]) for e in env_episodes
             if e.get("bytes_down") is not None and float(e.get("cloud_maps_received") or 0) > 0]
    out["cloud_map_bytes"] = float(np.mean(sizes)) if sizes else 0.0
    for m in METRICS:
        out[m + "_env"] = mean_of(env_episodes, m)
    return out


def failures(ratios: dict, tolerance: float = TOLERANCE) -> list[str]:
    """What disagrees, in words (empty: parity)."""
    bad = [] if ratios["success_equal"] else ["success differs"]
    for m in METRICS:
        if abs(ratios[m] - 1.0) <= tolerance:
            continue
        if m in COUNTED and abs(ratios.get(m + "_diff", math.inf)) <= 1.0 / ratios.get("episodes", 1) + 1e-9:
            continue
        if m in MAP_QUANTUM and ratios.get("cloud_map_bytes", 0.0) > 0 and (
                abs(ratios.get(m + "_diff", math.inf)) - ratios["cloud_map_bytes"] / ratios.get("episodes", 1)
                <= tolerance * ratios.get(m + "_env", 0.0)):
            continue
        bad.append(f"{m} ratio {ratios[m]:.3f} outside 1 +- {tolerance:g}")
    return bad
