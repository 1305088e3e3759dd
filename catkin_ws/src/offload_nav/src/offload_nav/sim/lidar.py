"""A planar 360-degree lidar modelled on the RPLidar A2, and the two ray casters it can use.

The beams are horizontal, so they can only hit the world's cross-section at the lidar's height. The
default caster (:class:`SliceCaster`) slices pybullet's own world mesh at that height into segments
once and casts against them in C++ (``offload_nav._sim_core``), about 20 times faster than pybullet's
3D ``rayTestBatch`` (:class:`BulletCaster`), which stays available; a test checks the two agree
within 1 cm on every world.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

try:
    from offload_nav._sim_core import SegmentCaster, lidar_readings
    _CORE_ERROR: Optional[ImportError] = None
except ImportError as _exc:  # pragma: no cover - depends on the build
    SegmentCaster = lidar_readings = None
    _CORE_ERROR = _exc

CASTERS = ("planar", "bullet")
"""Ray casters a lidar can use (``SimConfig.lidar_caster``)."""


def slice_mesh(vertices: np.ndarray, indices, z: float) -> np.ndarray:
    """Segments (M, 4) x0, y0, x1, y1 where the triangle mesh crosses the plane at height ``z``.

    A vertex exactly on the plane counts as above it, so a triangle touching the plane at an edge or
    a vertex contributes nothing and one lying in the plane (a cap at the lidar's height) neither:
    the side faces around it give the outline."""
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(indices, dtype=np.int64).reshape(-1, 3)]
    if tri.size == 0:
        return np.zeros((0, 4))
    d = tri[:, :, 2] - z
    above = d >= 0.0
    crossing = above.any(axis=1) & ~above.all(axis=1)
    tri, d, above = tri[crossing], d[crossing], above[crossing]
    points = []
    for i, j in ((0, 1), (1, 2), (2, 0)):      # the two edges whose ends lie on opposite sides
        cut = above[:, i] != above[:, j]
        f = np.where(cut, d[:, i] / np.where(cut, d[:, i] - d[:, j], 1.0), 0.0)
        p = tri[:, i, :2] + f[:, None] * (tri[:, j, :2] - tri[:, i, :2])
        points.append((cut, p))
    seg = np.zeros((len(tri), 4))
    filled = np.zeros(len(tri), dtype=int)
    for cut, p in points:
        first = cut & (filled == 0)
        second = cut & (filled == 1) & ~first
        seg[first, 0:2] = p[first]
        seg[second, 2:4] = p[second]
        filled += cut
    return seg[filled == 2]


class SliceCaster:
    """Beams against the world mesh's cross-section at the lidar's height (C++, see the module doc)."""

    def __init__(self, vertices: np.ndarray, indices, z: float):
        if SegmentCaster is None:
            raise ImportError("offload_nav._sim_core is not built: run `make setup` "
                              f"(import failed: {_CORE_ERROR})") from _CORE_ERROR
        self.z = float(z)
        self.segments = slice_mesh(vertices, indices, self.z)
        self._core = SegmentCaster(self.segments, 0.5)

    def distances(self, x: float, y: float, z: float, angles: np.ndarray, range_max: float) -> np.ndarray:
        if abs(z - self.z) > 1e-9:
            raise ValueError(f"SliceCaster: built for a lidar at z = {self.z} m, asked at z = {z} m")
        return self._core.cast(x, y, angles, range_max)


class BulletCaster:
    """Beams cast in pybullet's 3D world (``rayTestBatch``): every body, the robot's own included."""

    def __init__(self, client):
        self.client = client
        self._from = self._to = None

    def distances(self, x: float, y: float, z: float, angles: np.ndarray, range_max: float) -> np.ndarray:
        if self._from is None or len(self._from) != len(angles):
            self._from, self._to = np.zeros((len(angles), 3)), np.zeros((len(angles), 3))
        self._from[:] = (x, y, z)
        self._to[:, 0] = x + range_max * np.cos(angles)
        self._to[:, 1] = y + range_max * np.sin(angles)
        self._to[:, 2] = z
        hits = self.client.rayTestBatch(self._from, self._to, numThreads=1)
        fraction = np.fromiter((h[2] for h in hits), dtype=np.float64, count=len(angles))
        return np.where(fraction < 1.0, fraction * range_max, np.inf)


class PlanarLidar:
    """Beams evenly spaced over 360 degrees, counter-clockwise from angle_min = -pi (REP 103).

    Readings follow REP 117: +inf for no return within range_max, -inf for a return closer than
    range_min. Hits get Gaussian range noise; a dropped-out beam reads +inf.
    """

    def __init__(self, caster, beams: int, range_min: float, range_max: float,
                 noise_std: float, dropout_prob: float, rng: np.random.Generator):
        self.caster = caster
        self.beams = beams
        self.range_min = range_min
        self.range_max = range_max
        self.noise_std = noise_std
        self.dropout_prob = dropout_prob
        self.rng = rng
        self.angle_increment = 2.0 * math.pi / beams
        self.angle_min = -math.pi
        self.angle_max = self.angle_min + (beams - 1) * self.angle_increment
        self.angles = self.angle_min + self.angle_increment * np.arange(beams)

    def true_ranges(self, x: float, y: float, z: float, yaw: float) -> np.ndarray:
        """Noise-free distance per beam to the first obstacle within range_max (inf: none)."""
        return self.caster.distances(x, y, z, self.angles + yaw, self.range_max)

    def cast(self, x: float, y: float, z: float, yaw: float) -> np.ndarray:
        """Ranges (float32, one per beam) from a sensor at (x, y, z) facing yaw: a return (below
        range_max) gets the noise, a dropped-out one reads +inf, then returns at or beyond range_max
        read +inf and those below range_min -inf (the C++ core's one pass; :meth:`readings_numpy`
        is the same in numpy). The noise, then the dropout, are drawn for every beam."""
        distances = self.true_ranges(x, y, z, yaw)
        noise = self.rng.normal(0.0, self.noise_std, self.beams) if self.noise_std > 0 else None
        draw = self.rng.random(self.beams) if self.dropout_prob > 0 else None
        if lidar_readings is None:
            return self.readings_numpy(distances, noise, draw)
        return lidar_readings(distances, noise, draw, self.dropout_prob, self.range_min, self.range_max)

    def readings_numpy(self, distances: np.ndarray, noise: Optional[np.ndarray],
                       draw: Optional[np.ndarray]) -> np.ndarray:
        """:meth:`cast`'s readings from the true distances and the draws, in numpy."""
        hit = distances < self.range_max
        ranges = np.where(hit, distances, self.range_max)
        if noise is not None:
            ranges = ranges + hit * noise
        if draw is not None:
            hit &= draw >= self.dropout_prob
        out = np.where(hit, ranges, np.inf)
        out[hit & (ranges >= self.range_max)] = np.inf
        out[hit & (ranges < self.range_min)] = -np.inf
        return out.astype(np.float32)
