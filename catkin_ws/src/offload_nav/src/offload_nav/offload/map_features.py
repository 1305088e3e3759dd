"""Occupancy features of the fused map for the offloading state and reward (offload_nav/MapFeatures).

* ``known_fraction_near``: known cells whose centre lies within ``radius`` of the robot, divided by all
  cells of the map's lattice whose centre lies within ``radius`` (cells beyond the grid's extent count,
  as unknown). When the radius is smaller than half a cell and no centre is within it, the cell under the
  robot is the neighbourhood.
* ``newly_known_cells``: cells known now that were unknown, or outside the grid, at the previous update
  (the previous grid is looked up at the current cell centres, so extent growth and a moved origin are
  handled). On the first update after construction or :meth:`MapFeatureTracker.reset` every known cell
  is new (both SLAM maps start empty).
* ``information_gain``: ``newly_known_cells * resolution**2``, m^2.
* ``cloud_map_age``: ``now - cloud_stamp``, s, or ``inf`` when there is no cloud map.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from offload_nav.core.grid import Grid


@dataclass
class MapFeaturesData:
    stamp: float
    known_fraction_near: float
    information_gain: float
    newly_known_cells: int
    cloud_map_age: float
    radius: float


def known_fraction_near(grid: Grid, x: float, y: float, radius: float) -> float:
    """Fraction of the lattice cells with centre within ``radius`` of ``(x, y)`` that are known."""
    res = grid.resolution
    c_lo = int(math.floor((x - radius - grid.origin_x) / res))
    c_hi = int(math.floor((x + radius - grid.origin_x) / res))
    r_lo = int(math.floor((y - radius - grid.origin_y) / res))
    r_hi = int(math.floor((y + radius - grid.origin_y) / res))
    cols = np.arange(c_lo, c_hi + 1)
    rows = np.arange(r_lo, r_hi + 1)
    dx = grid.origin_x + (cols + 0.5) * res - x
    dy = grid.origin_y + (rows + 0.5) * res - y
    inside = dy[:, None] ** 2 + dx[None, :] ** 2 <= radius * radius
    total = int(inside.sum())
    if total == 0:  # radius below half a cell: the cell under the robot
        row, col = grid.world_to_cell(x, y)
        return float(bool(grid.contains_cell(row, col)) and grid.data[row, col] >= 0)
    # the window's part inside the grid (cells outside are unknown), read as a slice: not the whole grid
    r0, r1 = max(r_lo, 0), min(r_hi + 1, grid.height)
    c0, c1 = max(c_lo, 0), min(c_hi + 1, grid.width)
    if r0 >= r1 or c0 >= c1:
        return 0.0
    sub_known = grid.data[r0:r1, c0:c1] >= 0
    known = int((sub_known & inside[r0 - r_lo:r1 - r_lo, c0 - c_lo:c1 - c_lo]).sum())
    return known / total


class MapFeatureTracker:
    """Computes :class:`MapFeaturesData` from successive fused grids (see the module docstring)."""

    def __init__(self, radius: float = 3.0):
        if not (math.isfinite(radius) and radius > 0.0):
            raise ValueError(f"MapFeatureTracker: radius must be > 0 and finite, got {radius}")
        self.radius = float(radius)
        self._previous: Optional[Grid] = None

    def reset(self) -> None:
        """Forgets the previous grid: the next update counts every known cell as new."""
        self._previous = None

    def update(self, fused: Grid, robot_x: float, robot_y: float, now: float,
               cloud_stamp: Optional[float]) -> MapFeaturesData:
        known = fused.known_mask()
        if self._previous is None:
            newly = int(known.sum())
        else:
            xs, ys = fused.cell_centers()
            before = self._previous.sample_axes(xs, ys) >= 0
            newly = int((known & ~before).sum())
        # only the known mask matters for the next update
        self._previous = Grid(np.where(known, np.int8(0), np.int8(-1)), fused.resolution,
                              fused.origin_x, fused.origin_y)
        age = math.inf if cloud_stamp is None else float(now) - float(cloud_stamp)
        return MapFeaturesData(stamp=float(now),
                               known_fraction_near=known_fraction_near(fused, robot_x, robot_y, self.radius),
                               information_gain=newly * fused.resolution ** 2,
                               newly_known_cells=newly, cloud_map_age=age, radius=self.radius)
