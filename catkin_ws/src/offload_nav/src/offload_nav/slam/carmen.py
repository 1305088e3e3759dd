"""CARMEN robot logs (``.clf``, ``.log``, plain or ``.bz2`` / ``.gz``): laser scans with their odometry.

Reads the messages a 2D grid SLAM needs from the old-style and new-style CARMEN formats:

    FLASER n r_1 .. r_n  x y theta  odom_x odom_y odom_theta  ipc_timestamp ipc_hostname logger_timestamp
    RLASER  (same layout as FLASER: the rear laser)
    ROBOTLASER1 laser_type start_angle fov angular_res max_range accuracy remission_mode
                n r_1 .. r_n  m rem_1 .. rem_m  laser_x laser_y laser_theta  robot_x robot_y robot_theta
                tv rv forward_safety side_safety turn_axis  ipc_timestamp ipc_hostname logger_timestamp
    ODOM x y theta tv rv accel ipc_timestamp ipc_hostname logger_timestamp
    PARAM name value ...

Angles follow CARMEN: the first beam points to the robot's right and beams go counter-clockwise. FLASER
carries no angles: ``n`` beams span ``flaser_fov`` (180 degrees) from ``-fov / 2``, ``fov / (n - 1)``
apart when ``n`` is odd (181, 361: both ends included) and ``fov / n`` apart when it is even (180, 360).

A FLASER's ``x y theta`` is the *laser's* pose and ``odom_*`` the robot's, both in the odometry frame,
so their difference is the laser's mounting pose on the base (``Scan.laser_in_base``).

Range maximum: ROBOTLASER1 states it. FLASER does not: the log's ``robot_front_laser_max`` PARAM is used
when present, else the largest reading in the log (a laser reports its maximum for "no return"). Readings
at or beyond it, and 0, are "no return" and become ``+inf`` (REP 117), NaN stays NaN.

A malformed or truncated line is skipped and reported with its line number (``CarmenLog.warnings``);
a log with no laser line is refused (:class:`CarmenLogError`).
"""
from __future__ import annotations

import bz2
import gzip
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Optional

import numpy as np

from offload_nav.core.geometry import compose, inverse

LASER_MESSAGES = ("FLASER", "RLASER", "ROBOTLASER1", "ROBOTLASER2")


class CarmenLogError(ValueError):
    """A CARMEN log that cannot be used (unreadable, or without laser scans)."""


@dataclass
class Scan:
    """One laser scan of a log with the robot's odometry pose at its time."""
    stamp: float
    """ipc timestamp, s (what the benchmark's relations name)."""
    ranges: np.ndarray
    """float32 ranges, m; +inf = no return within range_max (REP 117), NaN = invalid."""
    angle_min: float
    """Angle of the first beam in the laser frame, rad (counter-clockwise)."""
    angle_increment: float
    """Angle between consecutive beams, rad."""
    range_max: float
    """The laser's maximum range, m."""
    odom: tuple[float, float, float]
    """Robot (base) pose in the odometry frame, (x, y, yaw)."""
    laser_in_base: tuple[float, float, float]
    """The laser's pose on the robot base, (x, y, yaw)."""
    line: int
    """Line number in the log (1-based)."""
    range_min: float = 0.0
    """Shortest valid range, m."""

    @property
    def angle_max(self) -> float:
        return self.angle_min + (len(self.ranges) - 1) * self.angle_increment


@dataclass
class Odometry:
    stamp: float
    pose: tuple[float, float, float]
    line: int


@dataclass
class CarmenLog:
    """A parsed log: scans and odometry in log order, PARAMs, and what was skipped."""
    path: str
    scans: list[Scan]
    odometry: list[Odometry]
    params: dict[str, str]
    warnings: list[str] = field(default_factory=list)

    @property
    def laser_in_base(self) -> tuple[float, float, float]:
        """The laser's mounting pose (the median over the scans: FLASER gives it per scan)."""
        a = np.array([s.laser_in_base for s in self.scans])
        return tuple(float(v) for v in np.median(a, axis=0))


def open_text(path: str | Path):
    """Text stream of a plain, .bz2 or .gz file."""
    p = str(path)
    if p.endswith(".bz2"):
        return bz2.open(p, "rt", errors="replace")
    if p.endswith(".gz"):
        return gzip.open(p, "rt", errors="replace")
    return open(p, "rt", errors="replace")


def flaser_angles(n: int, fov: float = math.pi) -> tuple[float, float]:
    """(angle_min, angle_increment) of an n-beam FLASER over ``fov`` (see the module docstring)."""
    inc = fov / (n - 1) if n % 2 == 1 else fov / n
    return -0.5 * fov, inc


def _pose(tok: list[str], i: int) -> tuple[float, float, float]:
    return (float(tok[i]), float(tok[i + 1]), float(tok[i + 2]))


def _finite(values, what: str) -> None:
    for v in values:
        if not math.isfinite(v):
            raise ValueError(f"{what} is not finite")


def _parse_flaser(tok: list[str], fov: float):
    n = int(tok[1])
    if n < 2:
        raise ValueError(f"{n} beams")
    if len(tok) < 2 + n + 6 + 1:
        raise ValueError(f"truncated: {n} beams announced, {len(tok)} fields")
    ranges = np.array(tok[2:2 + n], dtype=np.float64)
    laser = _pose(tok, 2 + n)
    odom = _pose(tok, 5 + n)
    _finite(laser + odom, "pose")
    stamp = float(tok[8 + n])
    _finite([stamp], "timestamp")
    a0, inc = flaser_angles(n, fov)
    return dict(stamp=stamp, ranges=ranges, angle_min=a0, angle_increment=inc, range_max=None,
                odom=odom, laser_in_base=compose(inverse(odom), laser))


def _parse_robotlaser(tok: list[str]):
    start, fov, res, rmax = (float(v) for v in tok[2:6])
    n = int(tok[8])
    i = 9 + n
    if len(tok) < i + 1:
        raise ValueError(f"truncated: {n} beams announced, {len(tok)} fields")
    m = int(tok[i])
    i += 1 + m
    if len(tok) < i + 6 + 5 + 1:
        raise ValueError("truncated after the remissions")
    ranges = np.array(tok[9:9 + n], dtype=np.float64)
    laser, robot = _pose(tok, i), _pose(tok, i + 3)
    _finite(laser + robot + (start, fov, rmax), "pose or geometry")
    stamp = float(tok[i + 11])
    _finite([stamp], "timestamp")
    if n < 2:
        raise ValueError(f"{n} beams")
    inc = res if res > 0 else fov / max(n - 1, 1)
    return dict(stamp=stamp, ranges=ranges, angle_min=start, angle_increment=inc,
                range_max=rmax if rmax > 0 else None, odom=robot,
                laser_in_base=compose(inverse(robot), laser))


def _parse_odom(tok: list[str]):
    if len(tok) < 8:
        raise ValueError(f"truncated: {len(tok)} fields")
    pose = _pose(tok, 1)
    stamp = float(tok[7])
    _finite(pose + (stamp,), "pose or timestamp")
    return pose, stamp


def read_log(path: str | Path, *, laser: str = "front", range_max: Optional[float] = None,
             flaser_fov_deg: float = 180.0, max_scans: Optional[int] = None) -> CarmenLog:
    """Parses a CARMEN log.

    ``laser``: "front" (FLASER / ROBOTLASER1) or "rear" (RLASER / ROBOTLASER2). ``range_max`` overrides
    the laser's maximum range (see the module docstring for the default). ``max_scans`` stops early.
    """
    if laser not in ("front", "rear"):
        raise ValueError(f"laser must be 'front' or 'rear', got {laser!r}")
    wanted = {"front": ("FLASER", "ROBOTLASER1"), "rear": ("RLASER", "ROBOTLASER2")}[laser]
    fov = math.radians(flaser_fov_deg)
    raw: list[tuple[int, dict]] = []
    odometry: list[Odometry] = []
    params: dict[str, str] = {}
    warnings: list[str] = []
    try:
        stream = open_text(path)
    except OSError as exc:
        raise CarmenLogError(f"{path}: cannot open the log: {exc}") from exc
    try:
        with stream:
            for lineno, line in enumerate(stream, 1):
                tok = line.split()
                if not tok or tok[0].startswith("#"):
                    continue
                kind = tok[0]
                try:
                    if kind in ("FLASER", "RLASER") and kind in wanted:
                        raw.append((lineno, _parse_flaser(tok, fov)))
                    elif kind in ("ROBOTLASER1", "ROBOTLASER2") and kind in wanted:
                        raw.append((lineno, _parse_robotlaser(tok)))
                    elif kind == "ODOM":
                        pose, stamp = _parse_odom(tok)
                        odometry.append(Odometry(stamp=stamp, pose=pose, line=lineno))
                    elif kind == "PARAM" and len(tok) >= 3:
                        params[tok[1]] = tok[2]
                except (ValueError, IndexError) as exc:
                    warnings.append(f"{path}:{lineno}: skipped malformed {kind} line ({exc})")
                if max_scans is not None and len(raw) >= max_scans:
                    break
    except (OSError, EOFError, UnicodeError) as exc:  # a truncated .bz2 / .gz ends the log early
        warnings.append(f"{path}: log ends early ({exc}); {len(raw)} scans read")
    if not raw:
        raise CarmenLogError(f"{path}: no laser scans ({' or '.join(wanted)} lines) in the log")
    rmax = range_max if range_max is not None else _flaser_range_max(params, raw, laser)
    scans = []
    for lineno, s in raw:
        s_rmax = s.pop("range_max") or rmax
        r = s.pop("ranges")
        no_return = (r >= s_rmax) | (r == 0.0)
        r = np.where(no_return, np.inf, r).astype(np.float32)
        scans.append(Scan(ranges=r, range_max=float(s_rmax), line=lineno, **s))
    return CarmenLog(path=str(path), scans=scans, odometry=odometry, params=params, warnings=warnings)


def _flaser_range_max(params: dict[str, str], raw, laser: str) -> float:
    key = f"robot_{laser}_laser_max"
    try:
        v = float(params[key])
        if v > 0 and math.isfinite(v):
            return v
    except (KeyError, ValueError):
        pass
    top = max(float(np.nanmax(np.where(np.isfinite(s["ranges"]), s["ranges"], np.nan), initial=0.0))
              for _, s in raw)
    return top if top > 0 else 80.0


def iter_scans(path: str | Path, **kwargs) -> Iterator[Scan]:
    yield from read_log(path, **kwargs).scans
