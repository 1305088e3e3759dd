"""Grid SLAM over MRPT: the Python face of the C++ core :mod:`offload_nav._slam_core`.

One :class:`GridSlam` serves the ROS SLAM node and the in-process RL environment: it takes a laser scan
plus the wheel-odometry pose at the scan's time and keeps an occupancy grid and a pose estimate.

Frames: with ``origin_at_odom`` (the default) the *map* frame starts equal to the odometry frame: the
first scan after construction or :meth:`GridSlam.reset` is placed at its odometry pose, so a cloud SLAM
that receives its first scan minutes after the robot's (offloading starts late) still shares the robot
SLAM's map frame and the two grids fuse cell by cell. After that only odometry increments are used, as
the motion prior of ICP / the particle filter. With ``origin_at_odom = False`` the first pose is the
origin. :attr:`GridSlam.pose` is the robot base pose in the map frame.

Ranges follow ROS (REP 117): a finite value in ``[range_min, range_max)`` is a hit; ``+inf`` or a value
``>= range_max`` means "nothing within range_max" and clears free space up to ``range_max``; NaN,
``-inf`` and values below ``range_min`` are ignored.

Importing this module needs neither ROS nor the built extension; constructing :class:`GridSlam` needs
the extension (``make setup`` builds it into the catkin devel space).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from offload_nav.core.params import ConfigError, param, validate
from offload_nav.core.paths import package_dir

try:  # built by catkin into devel/lib/python3/dist-packages/offload_nav/
    from offload_nav import _slam_core as _core
    _CORE_ERROR: Optional[ImportError] = None
except ImportError as _exc:  # pragma: no cover - depends on the build
    _core = None
    _CORE_ERROR = _exc

METHODS = ("icp", "rbpf", "graph")


@dataclass
class SlamConfig:
    method: str = param("icp", "SLAM back-end: icp (scan-to-map ICP, fast), rbpf (gmapping-like particle filter, "
                               "closes loops) or graph (pose graph with loop closures, MRPT's optimiser)",
                        choices=METHODS)
    ini: str = param("", "Options .ini file (MRPT's format); empty = config/slam_<method>.ini; relative paths "
                         "are from the package directory")
    section: str = param("MappingApplication", "ini section of the options")
    resolution: float = param(0.05, "Grid cell size, m; 0 keeps the ini value", lo=0.0, hi=1.0)
    map_size: float = param(0.0, "Initial square grid extent, m (the grid grows anyway); 0 = 20 m",
                            lo=0.0, hi=10000.0)
    particles: int = param(0, "rbpf: number of particles; 0 keeps the ini's", lo=0, hi=10000)
    keyframe_distance: float = param(-1.0, "Travel between two scans inserted into the map (keyframes), m, in "
                                           "place of the ini's keyframe_distance (0 = derived from the scan's "
                                           "ranges); < 0 keeps the ini's", lo=-1.0, hi=100.0)
    keyframe_angle_deg: float = param(-1.0, "Rotation between two keyframes, deg, in place of the ini's "
                                            "keyframe_angle_deg; < 0 keeps the ini's", lo=-1.0, hi=360.0)
    laser_x: float = param(0.0, "Laser position in the base frame, x, m", lo=-10.0, hi=10.0)
    laser_y: float = param(0.0, "Laser position in the base frame, y, m", lo=-10.0, hi=10.0)
    laser_z: float = param(0.0, "Laser height in the base frame, m (not used by 2D mapping)", lo=-10.0, hi=10.0)
    laser_yaw: float = param(0.0, "Laser yaw in the base frame, rad", lo=-math.pi, hi=math.pi)
    seed: int = param(0, "Seed of the rbpf's proposal noise, reapplied on every reset", lo=0)
    origin_at_odom: bool = param(True, "The map frame starts equal to the odom frame (robot and cloud SLAM "
                                       "share it); false: the first scan's pose is the map origin")

    def ini_path(self) -> Path:
        """The MRPT .ini file this configuration uses."""
        if not self.ini:
            return package_dir() / "config" / f"slam_{self.method}.ini"
        p = Path(os.path.expanduser(self.ini))
        return p if p.is_absolute() else package_dir() / p


@dataclass
class OccupancyGridData:
    """A snapshot of the SLAM grid.

    ``probability[row, col]`` is the occupancy probability of the cell whose lower-left corner is at
    ``(origin_x + col * resolution, origin_y + row * resolution)`` in the map frame (rows along y, as
    nav_msgs/OccupancyGrid). Unknown cells have ``known == False`` and probability exactly 0.5.
    """
    probability: np.ndarray
    known: np.ndarray
    resolution: float
    origin_x: float
    origin_y: float

    @property
    def width(self) -> int:
        return int(self.probability.shape[1])

    @property
    def height(self) -> int:
        return int(self.probability.shape[0])

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of the cell containing map-frame point (x, y); may lie outside the grid."""
        return (int(math.floor((y - self.origin_y) / self.resolution)),
                int(math.floor((x - self.origin_x) / self.resolution)))


def to_ros_occupancy(grid: OccupancyGridData, mode: str = "probabilistic",
                     occupied_thresh: float = 0.65, free_thresh: float = 0.196) -> np.ndarray:
    """nav_msgs/OccupancyGrid ``data`` for ``grid``: int8, row-major from the origin, width = x.

    ``probabilistic``: -1 unknown, else round(100 * p). ``trinary`` (map_server style): 100 if
    p >= occupied_thresh, 0 if p <= free_thresh, -1 otherwise (unknown or undecided).
    """
    p = np.asarray(grid.probability, dtype=np.float32)
    if mode == "probabilistic":
        out = np.rint(p * 100.0).astype(np.int8)
        out[~grid.known] = -1
    elif mode == "trinary":
        if not 0.0 <= free_thresh < occupied_thresh <= 1.0:
            raise ValueError(f"need 0 <= free_thresh < occupied_thresh <= 1, got {free_thresh}, {occupied_thresh}")
        out = np.full(p.shape, -1, dtype=np.int8)
        out[grid.known & (p >= occupied_thresh)] = 100
        out[grid.known & (p <= free_thresh)] = 0
    else:
        raise ValueError(f"mode must be 'probabilistic' or 'trinary', got {mode!r}")
    return out.reshape(-1)


def threshold_occupancy(grid: OccupancyGridData, occ_thresh: float = 0.25) -> np.ndarray:
    """nav_msgs/OccupancyGrid ``data`` as gmapping makes it: -1 unknown, 100 for a known cell whose
    occupancy probability is above ``occ_thresh``, else 0. int8, row-major from the origin."""
    if not 0.0 <= occ_thresh <= 1.0:
        raise ValueError(f"occ_thresh must be in [0, 1], got {occ_thresh}")
    p = np.asarray(grid.probability, dtype=np.float32)
    out = np.where(p > np.float32(occ_thresh), np.int8(100), np.int8(0)).astype(np.int8)
    out[~grid.known] = -1
    return out.reshape(-1)


class GridSlam:
    """MRPT grid SLAM (see the module docstring for frames and range conventions)."""

    def __init__(self, config: Optional[SlamConfig] = None, **overrides):
        if _core is None:
            raise ImportError("offload_nav._slam_core is not built: run `make setup` "
                              f"(import failed: {_CORE_ERROR})") from _CORE_ERROR
        config = config or SlamConfig()
        if overrides:
            config = SlamConfig(**{**config.__dict__, **overrides})
        validate(config, "SlamConfig")
        ini = config.ini_path()
        if not ini.is_file():
            raise ConfigError(f"SlamConfig: parameter 'ini': ini file {ini} does not exist")
        self.config = config
        self._slam = _core.GridSlam(
            config.method, str(ini), section=config.section, resolution=config.resolution, map_size=config.map_size,
            particles=config.particles, laser_x=config.laser_x, laser_y=config.laser_y,
            laser_z=config.laser_z, laser_yaw=config.laser_yaw, seed=config.seed,
            origin_at_odom=config.origin_at_odom, keyframe_distance=config.keyframe_distance,
            keyframe_angle_deg=config.keyframe_angle_deg)

    def process(self, ranges: Sequence[float] | np.ndarray, angle_min: float, angle_increment: float,
                range_min: float, range_max: float, odom_pose: Sequence[float], stamp: float,
                angle_max: Optional[float] = None) -> bool:
        """Feeds one scan and the odometry pose (x, y, yaw) at its time; True if it became a keyframe.

        Beam i points at ``angle_min + i * angle_increment`` in the laser frame. ``angle_max``, if
        given, must agree with ``len(ranges)``. Raises ValueError on malformed input.
        """
        if len(odom_pose) != 3:
            raise ValueError(f"odom_pose must be (x, y, yaw), got {odom_pose!r}")
        x, y, yaw = (float(v) for v in odom_pose)
        return self._slam.process(
            np.asarray(ranges, dtype=np.float32), float(angle_min), float(angle_increment), float(range_min),
            float(range_max), x, y, yaw, float(stamp),
            math.nan if angle_max is None else float(angle_max))

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x, y, yaw) of the robot base in the map frame."""
        x, y, yaw = self._slam.pose
        return (x, y, yaw)

    def grid(self) -> OccupancyGridData:
        g = self._slam.grid()
        return OccupancyGridData(probability=g["probability"], known=g["known"], resolution=g["resolution"],
                                 origin_x=g["x_min"], origin_y=g["y_min"])

    def occupancy_percent(self) -> tuple[np.ndarray, float, float, float]:
        """(data, resolution, origin_x, origin_y): the grid as OccupancyGrid data, int8 (H, W), equal to
        ``to_ros_occupancy(self.grid(), "probabilistic")`` but made in one C++ pass (the env asks for
        both SLAMs' grids at every map update)."""
        g = self._slam.occupancy_percent()
        return g["data"], g["resolution"], g["x_min"], g["y_min"]

    @property
    def entropy(self) -> float:
        """Grid entropy in bits (an unknown cell counts 1 bit; see :meth:`entropy_info`)."""
        return float(self._slam.entropy()["H"])

    def entropy_info(self) -> dict:
        """H, I (= cells - H), mean_H, mean_I, mapped_cells, mapped_area (m^2), cells."""
        return dict(self._slam.entropy())

    def reset(self) -> None:
        """Forgets map, keyframes, particles and pose; the next scan starts a new map (see Frames)."""
        self._slam.reset()

    @property
    def last_update_ms(self) -> float:
        """Wall time of the C++ core's work in the last :meth:`process` call, ms."""
        return float(self._slam.last_update_ms)

    def trajectory(self) -> np.ndarray:
        """(N, 4) float64 rows (stamp, x, y, yaw) of the base for every scan since the last reset: for the
        graph method at its latest optimised keyframe poses (what a loop closure corrected), for icp and
        rbpf as estimated when each scan came."""
        return np.asarray(self._slam.trajectory())

    @property
    def n_loop_edges(self) -> int:
        """Loop-closure edges in the pose graph (graph method; 0 for the others)."""
        return int(self._slam.n_loop_edges)

    @property
    def n_updates(self) -> int:
        return int(self._slam.n_updates)

    @property
    def n_keyframes(self) -> int:
        return int(self._slam.n_keyframes)

    @property
    def last_inserted(self) -> bool:
        return bool(self._slam.last_inserted)

    @property
    def method(self) -> str:
        return self.config.method


class MapSchedule:
    """When a SLAM publishes its map (the ``grid_slam`` node and the training env alike): with the first
    scan, then with the first scan stamped ``interval`` s or more after the last published map."""

    def __init__(self, interval: float):
        if not interval >= 0.0:
            raise ValueError(f"MapSchedule: interval must be >= 0 s, got {interval!r}")
        self.interval = float(interval)
        self.last_stamp: Optional[float] = None

    def due(self, stamp: float) -> bool:
        """Is a map due with the scan stamped ``stamp``? (If so it counts as published.)"""
        if self.last_stamp is not None and stamp - self.last_stamp < self.interval - 1e-9:
            return False
        self.last_stamp = float(stamp)
        return True

    def reset(self) -> None:
        self.last_stamp = None
