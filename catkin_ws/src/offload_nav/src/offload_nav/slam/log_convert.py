"""What ``log2bag`` writes for a CARMEN log, decided without ROS: the scans, odometry and clock, in time order.

A bag played with ``rosbag play --clock`` must look like a live robot to grid_slam: every message's bag
time equals its header stamp (the log's ipc timestamp), so sim time reaches a scan's stamp exactly when
the scan arrives; odometry (tf ``odom -> base_link``) exists at every scan's stamp, so the node's tf
lookup at that stamp never extrapolates; and no two odometry transforms share a stamp, which tf2 would
refuse as TF_REPEATED_DATA. CARMEN logs do repeat stamps (ACES has an ODOM line at a FLASER's stamp 53
times, and two ODOM lines at one stamp once): one sample per stamp is kept, the scan's own odometry
first. The bag writer (:mod:`offload_nav.cli.log2bag`) only turns :meth:`BagPlan.events` into
messages.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Optional

import numpy as np

from offload_nav.slam.carmen import CarmenLog, CarmenLogError, Scan, read_log

MOUNT_TOLERANCE = (0.01, 0.01)
"""Metres and radians: a scan whose laser mount is farther than this from the median gets a note (the bag
has one static mount)."""

# order of the events that share a stamp: the clock first (time reaches the stamp), then the odometry
# the scan needs, then the scan
CLOCK, ODOM, SCAN = 0, 1, 2


@dataclass(frozen=True)
class Event:
    """One message of the bag: ``kind`` is "tf_static" (payload: the laser mount), "clock" (None),
    "odom" (the base pose in the odom frame) or "scan" (a :class:`~offload_nav.slam.carmen.Scan`)."""
    stamp: float
    kind: str
    payload: object = None
    seq: int = 0
    """Scans only: 0, 1, ... in bag order (grid_slam counts gaps in header.seq as skipped scans)."""


@dataclass
class BagPlan:
    """A slice of a log, ready to write: scans in time order, one odometry sample per stamp."""
    path: str
    laser: str
    scans: list[Scan]
    odometry: list[tuple[float, tuple[float, float, float]]]
    """(stamp, base pose in the odom frame): the scans' odometry and the log's ODOM lines inside the
    slice's time window, sorted, one per stamp."""
    laser_in_base: tuple[float, float, float]
    first_scan: int
    """Index of the slice's first scan in the log."""
    warnings: list[str] = field(default_factory=list)
    """The reader's: malformed lines skipped, with file:line."""
    notes: list[str] = field(default_factory=list)
    """What the conversion changed: repeated stamps merged, scans reordered, a mount that varies."""

    @property
    def start(self) -> float:
        return self.scans[0].stamp

    @property
    def end(self) -> float:
        return self.scans[-1].stamp

    @property
    def duration(self) -> float:
        return self.end - self.start

    def clock(self) -> list[float]:
        """The distinct stamps of the bag, sorted: one /clock message each."""
        return sorted({s.stamp for s in self.scans} | {t for t, _ in self.odometry})

    def events(self) -> Iterator[Event]:
        """Every message of the bag in bag-time order: the static mount at the first stamp (written once:
        /tf_static is latched), then per stamp the clock, the odometry and the scan."""
        yield Event(self.start, "tf_static", self.laser_in_base)
        items = [(t, CLOCK, None) for t in self.clock()]
        items += [(t, ODOM, pose) for t, pose in self.odometry]
        items += [(s.stamp, SCAN, s) for s in self.scans]
        items.sort(key=lambda e: (e[0], e[1]))
        seq = 0
        for stamp, order, payload in items:
            if order == SCAN:
                yield Event(stamp, "scan", payload, seq)
                seq += 1
            else:
                yield Event(stamp, "clock" if order == CLOCK else "odom", payload)

    def summary(self) -> str:
        x, y, yaw = self.laser_in_base
        first, last = self.scans[0].line, self.scans[-1].line
        beams = len(self.scans[0].ranges)
        return (f"{len(self.scans)} scans ({self.laser} laser, {beams} beams, range_max "
                f"{self.scans[0].range_max:g} m, log lines {first}..{last}), {len(self.odometry)} odometry tf, "
                f"{self.duration:.1f} s of log time ({self.start:.3f} .. {self.end:.3f}), laser mount "
                f"x {x:.3f} y {y:.3f} yaw {yaw:.3f} in base_link")


def plan_log(path: str | Path, *, start_scan: int = 0, max_scans: Optional[int] = None, laser: str = "front",
             range_max: Optional[float] = None) -> BagPlan:
    """Reads ``path`` (only as far as the slice needs) and plans its bag; see :func:`build_plan`."""
    if start_scan < 0:
        raise ValueError(f"start scan must be >= 0, got {start_scan}")
    if max_scans is not None and max_scans < 1:
        raise ValueError(f"max scans must be >= 1, got {max_scans}")
    if range_max is not None and not (math.isfinite(range_max) and range_max > 0):
        raise ValueError(f"range max must be a positive number of metres, got {range_max}")
    log = read_log(path, laser=laser, range_max=range_max,
                   max_scans=None if max_scans is None else start_scan + max_scans)
    return build_plan(log, start_scan=start_scan, max_scans=max_scans, laser=laser)


def build_plan(log: CarmenLog, *, start_scan: int = 0, max_scans: Optional[int] = None,
               laser: str = "front") -> BagPlan:
    """Scans ``start_scan`` .. ``start_scan + max_scans - 1`` of ``log`` with the odometry of their time
    window. Raises CarmenLogError when the slice is empty."""
    if start_scan >= len(log.scans):
        raise CarmenLogError(f"{log.path}: the log has {len(log.scans)} scans; start scan {start_scan} is past "
                             f"the last one")
    end = len(log.scans) if max_scans is None else start_scan + max_scans
    scans, notes = _time_ordered(log.scans[start_scan:end], log.path)
    t0, t1 = scans[0].stamp, scans[-1].stamp
    odometry, repeated, differing = {}, 0, []
    for s in scans:
        odometry[s.stamp] = s.odom
    for o in log.odometry:
        if not t0 <= o.stamp <= t1:
            continue
        if o.stamp in odometry:
            repeated += 1
            if max(abs(a - b) for a, b in zip(o.pose, odometry[o.stamp])) > 1e-6:
                differing.append(o.line)
            continue
        odometry[o.stamp] = o.pose
    if repeated:
        text = (f"{log.path}: {repeated} ODOM line(s) at a stamp already taken (by a scan or an earlier "
                f"ODOM): one odometry tf per stamp kept, the scan's")
        if differing:
            text += f"; the pose differed at lines {_lines(differing)}"
        notes.append(text)
    mount = tuple(float(v) for v in np.median(np.array([s.laser_in_base for s in scans]), axis=0))
    off = [s.line for s in scans if math.hypot(s.laser_in_base[0] - mount[0], s.laser_in_base[1] - mount[1])
           > MOUNT_TOLERANCE[0] or abs(math.remainder(s.laser_in_base[2] - mount[2], math.tau))
           > MOUNT_TOLERANCE[1]]
    if off:
        notes.append(f"{log.path}: the laser mount of {len(off)} scan(s) differs from the median "
                     f"(x {mount[0]:.3f} y {mount[1]:.3f} yaw {mount[2]:.3f}) by more than "
                     f"{MOUNT_TOLERANCE[0]} m / {MOUNT_TOLERANCE[1]} rad (lines {_lines(off)}); "
                     f"the bag's static tf uses the median")
    return BagPlan(path=log.path, laser=laser, scans=scans, odometry=sorted(odometry.items()),
                   laser_in_base=mount, first_scan=start_scan, warnings=list(log.warnings), notes=notes)


def _time_ordered(scans: list[Scan], path: str) -> tuple[list[Scan], list[str]]:
    """Scans sorted by stamp, a repeated stamp dropped: bag time must be monotone and tf2 refuses two
    transforms at one stamp."""
    notes = []
    if any(b.stamp < a.stamp for a, b in zip(scans, scans[1:])):
        notes.append(f"{path}: scan stamps go back in the log; the scans are written in stamp order")
        scans = sorted(scans, key=lambda s: s.stamp)
    out, dropped = [], []
    for s in scans:
        if out and s.stamp == out[-1].stamp:
            dropped.append(s.line)
        else:
            out.append(s)
    if dropped:
        notes.append(f"{path}: {len(dropped)} scan(s) at the stamp of the previous scan left out "
                     f"(lines {_lines(dropped)})")
    return out, notes


def _lines(lines: list[int], shown: int = 5) -> str:
    text = ", ".join(str(n) for n in lines[:shown])
    return text + (f" and {len(lines) - shown} more" if len(lines) > shown else "")
