"""A planar 360-degree lidar modelled on the RPLidar A2, cast with pybullet's rayTestBatch."""
from __future__ import annotations

import math

import numpy as np


class PlanarLidar:
    """Beams evenly spaced over 360 degrees, counter-clockwise from angle_min = -pi (REP 103).

    Readings follow REP 117: +inf for no return within range_max, -inf for a return closer than
    range_min. Hits get Gaussian range noise; a dropped-out beam reads +inf.
    """

    def __init__(self, client, beams: int, range_min: float, range_max: float,
                 noise_std: float, dropout_prob: float, rng: np.random.Generator):
        self.client = client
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
        self._from = np.zeros((beams, 3))
        self._to = np.zeros((beams, 3))

    def cast(self, x: float, y: float, z: float, yaw: float) -> np.ndarray:
        """Ranges (float32, one per beam) from a sensor at (x, y, z) facing yaw."""
        a = self.angles + yaw
        self._from[:] = (x, y, z)
        self._to[:, 0] = x + self.range_max * np.cos(a)
        self._to[:, 1] = y + self.range_max * np.sin(a)
        self._to[:, 2] = z
        hits = self.client.rayTestBatch(self._from, self._to, numThreads=1)
        fraction = np.fromiter((h[2] for h in hits), dtype=np.float64, count=self.beams)
        hit = fraction < 1.0
        ranges = fraction * self.range_max
        if self.noise_std > 0:
            ranges = ranges + hit * self.rng.normal(0.0, self.noise_std, self.beams)
        if self.dropout_prob > 0:
            hit &= self.rng.random(self.beams) >= self.dropout_prob
        out = np.where(hit, ranges, np.inf)
        out[hit & (ranges >= self.range_max)] = np.inf
        out[hit & (ranges < self.range_min)] = -np.inf
        return out.astype(np.float32)
