"""A whole recorded log through the SLAM core, offline: every scan, in order, as fast as the core goes.

A *source* is a recording read as the scans :meth:`GridSlam.process` takes (:class:`ScanRecord`: ranges,
angles, range limits, the odometry pose at the scan's stamp, the stamp) plus the laser's mount on the
base:

- :class:`LogSource`: a CARMEN log (``.clf`` / ``.log``, plain, ``.bz2`` or ``.gz``;
  :mod:`offload_nav.slam.carmen`), its scans in log order, the mount the median of the scans' own.
- :class:`BagSource`: a rosbag with a ``sensor_msgs/LaserScan`` topic and tf ``odom -> base_link`` (what
  ``log2bag`` writes, or a robot's recording). The odometry at a scan's stamp is interpolated between
  the two nearest transforms, as tf2 does; a scan outside the odometry's time span is skipped and
  counted, as ``grid_slam`` drops it. The mount is the static transform chain from the base frame to
  the scan's frame (``/tf_static``, or ``/tf`` transforms that never change). It reads a bag the
  caller opened (``rosbag.Bag``: ROS stays in ``cli/``), its messages by their fields alone.

:func:`run_slam` feeds a source to one :class:`GridSlam` and returns the trajectory and the grid;
``bench/slam_accuracy.py`` and the ``slam_log`` command both run logs through it. :func:`map_image`
draws the map with the trajectory for a PNG (:mod:`offload_nav.core.png`).
"""
from __future__ import annotations

import bisect
import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator, Optional

import numpy as np

from offload_nav.core.geometry import compose, quat_to_yaw, wrap_angle
from offload_nav.core.grid import Grid
from offload_nav.core.scan import ScanError, check_scan
from offload_nav.slam.carmen import CarmenLog, CarmenLogError, read_log
from offload_nav.slam.grid_slam import GridSlam, OccupancyGridData, SlamConfig
from offload_nav.slam.metric import Relation, RelationScore, score

BAG_MAGIC = b"#ROSBAG V2.0"
DEFAULT_ODOM_FRAME, DEFAULT_BASE_FRAME = "odom", "base_link"
TF_TOPICS = ("/tf", "/tf_static")
SKIP_NOTES = 5
"""Skipped scans described one by one (the rest are counted)."""
STATIC_TOLERANCE = 1e-6
"""m and rad: a /tf transform whose samples never move more than this counts as static (a mount)."""


class SourceError(ValueError):
    """A recording that cannot be mapped: missing, unreadable, no scans, no such topic or frames. The
    message names the file (and the topic or frame)."""


@dataclass(frozen=True)
class ScanRecord:
    """One scan as :meth:`GridSlam.process` takes it."""
    ranges: np.ndarray
    """float32, m; +inf = no return (REP 117), NaN = invalid."""
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    odom: tuple[float, float, float]
    """Base pose in the odometry frame at the scan's stamp, (x, y, yaw)."""
    stamp: float
    angle_max: Optional[float] = None
    """A bag's LaserScan states it (the core checks it against the beam count); a CARMEN log does not."""


def is_bag(path: str | Path) -> bool:
    """Does the file start as a rosbag (format 2.0) does? (Read, not guessed from the name.)"""
    with open(path, "rb") as fh:
        return fh.read(len(BAG_MAGIC)) == BAG_MAGIC


# --- CARMEN logs ---------------------------------------------------------------------------------------
class LogSource:
    """The scans of a CARMEN log, in log order (see :func:`offload_nav.slam.carmen.read_log`)."""

    def __init__(self, log: CarmenLog):
        self.log = log
        self.path = log.path
        self.laser_in_base = log.laser_in_base
        self.warnings = list(log.warnings)
        self.skipped, self.skip_notes = 0, []      # every parsed scan is given (the reader skipped the bad lines)

    @classmethod
    def read(cls, path: str | Path, *, laser: str = "front", range_max: Optional[float] = None,
             max_scans: Optional[int] = None) -> "LogSource":
        try:
            return cls(read_log(path, laser=laser, range_max=range_max, max_scans=max_scans))
        except CarmenLogError as exc:
            raise SourceError(str(exc)) from None

    def __len__(self) -> int:
        return len(self.log.scans)

    def __iter__(self) -> Iterator[ScanRecord]:
        for s in self.log.scans:
            yield ScanRecord(s.ranges, s.angle_min, s.angle_increment, s.range_min, s.range_max, s.odom, s.stamp)


# --- rosbags -------------------------------------------------------------------------------------------
def _pose_of(transform) -> tuple[float, float, float]:
    t, q = transform.translation, transform.rotation
    return (float(t.x), float(t.y), quat_to_yaw(q.x, q.y, q.z, q.w))


def _strip(frame: str) -> str:
    return frame[1:] if frame.startswith("/") else frame


class OdometryTrack:
    """Samples of the base pose in the odometry frame; :meth:`at` interpolates between the nearest two."""

    def __init__(self, samples: dict[float, tuple[float, float, float]]):
        self.stamps = sorted(samples)
        self.poses = [samples[t] for t in self.stamps]

    def at(self, stamp: float) -> Optional[tuple[float, float, float]]:
        """The pose at ``stamp``, or None outside the samples' span (tf2 would not extrapolate)."""
        i = bisect.bisect_left(self.stamps, stamp)
        if i < len(self.stamps) and self.stamps[i] == stamp:
            return self.poses[i]
        if i == 0 or i == len(self.stamps):
            return None
        t0, t1 = self.stamps[i - 1], self.stamps[i]
        a, b = self.poses[i - 1], self.poses[i]
        f = (stamp - t0) / (t1 - t0)
        return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), wrap_angle(a[2] + f * wrap_angle(b[2] - a[2])))


class BagSource:
    """The LaserScans of an open rosbag (``rosbag.Bag``, read mode) with their odometry from tf (see the
    module docstring); ``path`` names it in errors."""

    def __init__(self, bag, path: str | Path, *, scan_topic: Optional[str] = None,
                 odom_frame: str = DEFAULT_ODOM_FRAME, base_frame: str = DEFAULT_BASE_FRAME,
                 max_scans: Optional[int] = None):
        self._bag, self.path = bag, str(path)
        self.odom_frame, self.base_frame = _strip(odom_frame), _strip(base_frame)
        self.warnings: list[str] = []
        self.skipped, self.skip_notes = 0, []
        self.max_scans = max_scans
        self.scan_topic = self._pick_topic(scan_topic)
        self.n_messages = self._bag.get_message_count(self.scan_topic)
        first = next(self._bag.read_messages(topics=[self.scan_topic]), None)
        if first is None:
            raise SourceError(f"{self.path}: topic {self.scan_topic} has no messages")
        self.laser_frame = _strip(first.message.header.frame_id)
        self.odometry, statics = self._read_tf()
        self.laser_in_base = self._mount(statics)

    def _pick_topic(self, wanted: Optional[str]) -> str:
        topics = self._bag.get_type_and_topic_info().topics
        scans = sorted(t for t, info in topics.items() if info.msg_type == "sensor_msgs/LaserScan")
        if wanted is None:
            if len(scans) != 1:
                found = ", ".join(scans) if scans else "none"
                raise SourceError(f"{self.path}: {len(scans)} sensor_msgs/LaserScan topics ({found}): name the "
                                  f"one to map with --scan-topic")
            return scans[0]
        name = wanted if wanted.startswith("/") else "/" + wanted
        if name not in topics:
            raise SourceError(f"{self.path}: no topic {name} in the bag; its LaserScan topics: "
                              f"{', '.join(scans) or 'none'}")
        if topics[name].msg_type != "sensor_msgs/LaserScan":
            raise SourceError(f"{self.path}: topic {name} is {topics[name].msg_type}, not sensor_msgs/LaserScan")
        return name

    def _read_tf(self):
        """The odometry track and the candidate mount transforms (child -> (parent, pose)) of the bag."""
        odom: dict[float, tuple[float, float, float]] = {}
        static: dict[str, tuple[str, tuple[float, float, float]]] = {}
        moving: set[str] = set()
        for topic, msg, _ in self._bag.read_messages(topics=list(TF_TOPICS)):
            for tr in getattr(msg, "transforms", ()):
                parent, child = _strip(tr.header.frame_id), _strip(tr.child_frame_id)
                pose = _pose_of(tr.transform)
                if parent == self.odom_frame and child == self.base_frame:
                    odom.setdefault(tr.header.stamp.to_sec(), pose)
                    continue
                if child in moving:
                    continue
                if topic == "/tf" and child in static:
                    old_parent, old = static[child]
                    if old_parent != parent or max(abs(wrap_angle(a - b)) if i == 2 else abs(a - b)
                                                   for i, (a, b) in enumerate(zip(old, pose))) > STATIC_TOLERANCE:
                        moving.add(child)
                        del static[child]
                    continue
                static[child] = (parent, pose)
        if len(odom) < 1:
            raise SourceError(f"{self.path}: no tf {self.odom_frame} -> {self.base_frame} (odometry) on "
                              f"{' or '.join(TF_TOPICS)}; name the frames with --odom-frame / --base-frame")
        return OdometryTrack(odom), static

    def _mount(self, static) -> tuple[float, float, float]:
        """The laser frame's pose in the base frame, composed along the static transforms."""
        if self.laser_frame == self.base_frame:
            return (0.0, 0.0, 0.0)
        chain, frame = [], self.laser_frame
        while frame != self.base_frame:
            if frame not in static or len(chain) > len(static):
                raise SourceError(f"{self.path}: no static tf from {self.base_frame} to the scans' frame "
                                  f"{self.laser_frame or '(empty frame_id)'} on {self.scan_topic} (needed: the "
                                  f"laser's mount on the base)")
            parent, pose = static[frame]
            chain.append(pose)
            frame = parent
        mount = (0.0, 0.0, 0.0)
        for pose in reversed(chain):
            mount = compose(mount, pose)
        return mount

    def __len__(self) -> int:
        return self.n_messages if self.max_scans is None else min(self.n_messages, self.max_scans)

    def __iter__(self) -> Iterator[ScanRecord]:
        self.skipped, self.skip_notes = 0, []
        given = 0
        for _, msg, _ in self._bag.read_messages(topics=[self.scan_topic]):
            if self.max_scans is not None and given >= self.max_scans:
                break
            stamp = msg.header.stamp.to_sec()
            try:
                check_scan(len(msg.ranges), len(msg.intensities), msg.angle_min, msg.angle_max,
                           msg.angle_increment, msg.range_min, msg.range_max)
            except ScanError as exc:
                self._skip(f"scan seq {msg.header.seq} at {stamp:.6f}: {exc}")
                continue
            odom = self.odometry.at(stamp)
            if odom is None:
                self._skip(f"scan seq {msg.header.seq} at {stamp:.6f}: no {self.odom_frame} -> "
                           f"{self.base_frame} tf around its stamp")
                continue
            given += 1
            yield ScanRecord(np.asarray(msg.ranges, dtype=np.float32), msg.angle_min, msg.angle_increment,
                             msg.range_min, msg.range_max, odom, stamp, msg.angle_max)

    def _skip(self, why: str) -> None:
        self.skipped += 1
        if self.skipped <= SKIP_NOTES:
            self.skip_notes.append(f"{self.path}: skipped {why}")

    def close(self) -> None:
        self._bag.close()


# --- the run -------------------------------------------------------------------------------------------
@dataclass
class OfflineRun:
    """What :func:`run_slam` returns."""
    slam: GridSlam
    trajectory: np.ndarray
    """(N, 4) rows (stamp, x, y, yaw): :meth:`GridSlam.trajectory` after the last scan."""
    scans: int
    process_s: float
    """Wall time inside :meth:`GridSlam.process`, s."""
    wall_s: float
    skipped: int = 0
    """Scans the source could not give (malformed, no odometry at the stamp)."""
    skip_notes: list[str] = field(default_factory=list)
    """Why, for the first few."""

    @property
    def ms_per_scan(self) -> float:
        return self.process_s * 1e3 / self.scans

    def grid(self) -> OccupancyGridData:
        return self.slam.grid()

    def occupancy(self) -> Grid:
        """The map as occupancy percentages (-1 unknown), as ``grid_slam`` publishes and saves it."""
        data, res, x0, y0 = self.slam.occupancy_percent()
        return Grid.trusted(np.asarray(data, dtype=np.int8), float(res), float(x0), float(y0))

    def poses(self) -> dict[float, tuple[float, float, float]]:
        """The trajectory as stamp -> pose (what :func:`offload_nav.slam.metric.score` takes)."""
        return trajectory_mapping(self.trajectory)


def trajectory_mapping(traj: np.ndarray) -> dict[float, tuple[float, float, float]]:
    return {float(r[0]): (float(r[1]), float(r[2]), float(r[3])) for r in traj}


Progress = Callable[[int, int, float], None]
"""Called as ``progress(scans done, scans expected, seconds since the start)``."""


def run_slam(source, config: SlamConfig, progress: Optional[Progress] = None) -> OfflineRun:
    """Every scan of ``source`` through one :class:`GridSlam` of ``config`` with the source's laser mount.

    ``progress`` is called after each scan. SourceError if the source yields no scan."""
    lx, ly, lyaw = source.laser_in_base
    slam = GridSlam(dataclasses.replace(config, laser_x=lx, laser_y=ly, laser_yaw=lyaw))
    expected = len(source)
    done, process_s = 0, 0.0
    t_start = time.perf_counter()
    for s in source:
        t0 = time.perf_counter()
        slam.process(s.ranges, s.angle_min, s.angle_increment, s.range_min, s.range_max, s.odom, s.stamp,
                     angle_max=s.angle_max)
        process_s += time.perf_counter() - t0
        done += 1
        if progress is not None:
            progress(done, max(expected, done), time.perf_counter() - t_start)
    if done == 0:
        raise SourceError(f"{source.path}: no usable scan ({source.skipped} skipped"
                          + (f"; {source.skip_notes[0]}" if source.skip_notes else "") + ")")
    return OfflineRun(slam=slam, trajectory=slam.trajectory(), scans=done, process_s=process_s,
                      wall_s=time.perf_counter() - t_start, skipped=source.skipped, skip_notes=list(source.skip_notes))


def score_run(run: OfflineRun, relations: list[Relation]) -> RelationScore:
    """The relations metric of the run's trajectory (relations whose stamps it lacks are not scored)."""
    return score(run.poses(), relations)


# --- the picture ---------------------------------------------------------------------------------------
FREE, OCCUPIED, UNKNOWN, TRAJECTORY = (255, 255, 255), (0, 0, 0), (128, 128, 128), (255, 0, 0)


def map_image(grid: OccupancyGridData, traj: np.ndarray, margin: int = 10) -> np.ndarray:
    """RGB uint8 picture of ``grid``: known cells grey by occupancy (free white, occupied black), unknown
    grey, the trajectory red; y up; cropped to the known area and the trajectory, ``margin`` cells more."""
    p, known = np.asarray(grid.probability, dtype=np.float32), np.asarray(grid.known, dtype=bool)
    grey = np.full(p.shape, UNKNOWN[0], dtype=np.uint8)
    grey[known] = np.clip(np.rint(255.0 * (1.0 - p[known])), 0, 255).astype(np.uint8)
    img = np.repeat(grey[:, :, None], 3, axis=2)
    cols = (traj[:, 1] - grid.origin_x) / grid.resolution if len(traj) else np.zeros(0)
    rows = (traj[:, 2] - grid.origin_y) / grid.resolution if len(traj) else np.zeros(0)
    kr, kc = np.nonzero(known)
    r_all = np.concatenate([kr, np.floor(rows).astype(int)])
    c_all = np.concatenate([kc, np.floor(cols).astype(int)])
    if len(r_all) == 0:
        return img[::-1].copy()
    r0, r1 = max(int(r_all.min()) - margin, 0), min(int(r_all.max()) + margin + 1, p.shape[0])
    c0, c1 = max(int(c_all.min()) - margin, 0), min(int(c_all.max()) + margin + 1, p.shape[1])
    img = img[r0:r1, c0:c1].copy()
    _polyline(img, rows - r0, cols - c0, TRAJECTORY)
    return img[::-1].copy()     # row 0 = lowest y: flipped so y points up


def _polyline(img: np.ndarray, rows: np.ndarray, cols: np.ndarray, color) -> None:
    """Draws the segments between consecutive (row, col) points, a cell wide."""
    if len(rows) == 0:
        return
    r_pts, c_pts = [rows[:1]], [cols[:1]]
    for (ra, ca), (rb, cb) in zip(zip(rows[:-1], cols[:-1]), zip(rows[1:], cols[1:])):
        n = int(math.ceil(max(abs(rb - ra), abs(cb - ca)))) + 1
        f = np.linspace(0.0, 1.0, n + 1)
        r_pts.append(ra + f * (rb - ra))
        c_pts.append(ca + f * (cb - ca))
    r = np.floor(np.concatenate(r_pts)).astype(int)
    c = np.floor(np.concatenate(c_pts)).astype(int)
    inside = (r >= 0) & (r < img.shape[0]) & (c >= 0) & (c < img.shape[1])
    img[r[inside], c[inside]] = color
