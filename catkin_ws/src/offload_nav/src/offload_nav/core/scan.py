"""Laser-scan semantics shared by every node: validation of incoming scans and range clipping.

Readings follow REP 117: +inf means no return within range_max (free space up to it), -inf a return
closer than range_min, NaN an erroneous reading. Clipping a scan to a shorter range turns every
reading at or beyond the limit into +inf and lowers range_max, so SLAM clears free space up to the
limit and no further.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from offload_nav.core.params import param, validate

MAX_BEAMS = 100_000
"""More beams than any 2D lidar has: a scan this long is garbage, not data."""


class ScanError(ValueError):
    """A LaserScan whose fields contradict each other; it must be dropped, not used."""


def check_scan(n_ranges: int, n_intensities: int, angle_min: float, angle_max: float,
               angle_increment: float, range_min: float, range_max: float) -> None:
    """Raises ScanError naming the first inconsistent field of a LaserScan."""
    if n_ranges == 0:
        raise ScanError("ranges is empty")
    if n_ranges > MAX_BEAMS:
        raise ScanError(f"ranges has {n_ranges} beams (more than {MAX_BEAMS})")
    for name, value in (("angle_min", angle_min), ("angle_max", angle_max),
                        ("angle_increment", angle_increment), ("range_min", range_min),
                        ("range_max", range_max)):
        if not math.isfinite(value):
            raise ScanError(f"{name} is {value}")
    if angle_increment == 0.0:
        raise ScanError("angle_increment is 0")
    if range_min < 0.0 or range_max <= range_min:
        raise ScanError(f"range_min {range_min} / range_max {range_max}: need 0 <= range_min < range_max")
    expected = (angle_max - angle_min) / angle_increment + 1.0
    if abs(expected - n_ranges) > 1.0 + 1e-6 * n_ranges:
        raise ScanError(f"ranges has {n_ranges} beams but angle_min/angle_max/angle_increment "
                        f"describe {expected:.1f}")
    if n_intensities not in (0, n_ranges):
        raise ScanError(f"intensities has {n_intensities} values for {n_ranges} ranges")


def sanitize_ranges(ranges) -> tuple[np.ndarray, int]:
    """float32 copy with negative readings made NaN (erroneous); returns it and how many changed."""
    out = np.array(ranges, dtype=np.float32)
    with np.errstate(invalid="ignore"):
        negative = (out < 0.0) & np.isfinite(out)
    out[negative] = np.nan
    return out, int(negative.sum())


def clip_ranges(ranges: np.ndarray, max_range: float) -> np.ndarray:
    """Readings at or beyond ``max_range`` become +inf; NaN and -inf stay as they are."""
    out = np.array(ranges, dtype=np.float32)
    with np.errstate(invalid="ignore"):
        out[out >= max_range] = np.inf
    return out


@dataclass
class ClipperConfig:
    """Parameters of the ``scan_clipper`` node; see config/scan_clipper.yaml."""
    max_range: float = param(1.2, "Readings at or beyond this range, m, become +inf; range_max is set to it",
                             lo=0.0, lo_open=True, hi=100.0)
    follow_scan_range: bool = param(False, "Also clip to the robot range of the offload agent's latest "
                                    "scan_plan (offload_nav/ScanPlan), when it is shorter than max_range: "
                                    "the robot's clipper follows the range each step chooses")
    warn_period: float = param(5.0, "Seconds between repeated warnings about malformed scans", lo=0.1, hi=3600.0)

    def __post_init__(self):
        validate(self, "ClipperConfig")


def front_clearance(ranges: np.ndarray, angles: np.ndarray, half_angle: float = math.radians(30)) -> float:
    """Nearest finite return within +-half_angle of straight ahead (inf when there is none): the
    thesis' "front 60-degree scan range"."""
    r = np.asarray(ranges)[_front_beams(np.asarray(angles), float(half_angle))]
    r = r[np.isfinite(r)]
    return float(r.min()) if r.size else math.inf


_FRONT_BEAMS: dict = {}


def _front_beams(angles: np.ndarray, half_angle: float) -> np.ndarray:
    """Indices of the beams within +-half_angle of ahead (a scan's angles rarely change: cached)."""
    key = (angles.tobytes(), angles.dtype.str, half_angle)
    beams = _FRONT_BEAMS.get(key)
    if beams is None:
        if len(_FRONT_BEAMS) >= 16:
            _FRONT_BEAMS.clear()
        beams = _FRONT_BEAMS[key] = np.flatnonzero(np.abs(np.angle(np.exp(1j * angles))) <= half_angle)
    return beams
