"""Fusion of the robot's own occupancy grid with the most recent cloud grid (thesis action 0: local
computation plus past cloud results).

Both SLAM instances start at the robot's start pose with the same odometry, so their ``map`` frames
agree and the grids can be combined cell by cell in the map frame without registration.

Rule, per cell of the fused grid:

* both unknown -> unknown;
* one known -> that value;
* both known -> the more confident value, i.e. the one farther from 50 % (larger ``|v - 50|``); on a tie
  the robot's value, since the robot map is the newer of the two (the cloud map arrives delayed).

Why max-confidence and not a log-odds sum: the robot's 1.2 m scans and the cloud's 12 m scans are the
same lidar sweeps clipped at different ranges, so wherever both maps know a cell they have integrated the
same measurements. Adding their log-odds would count that evidence twice and make the fused map
over-confident (and a stale cloud cell could outvote fresh robot evidence). Taking the more decisive of
the two keeps each cell as confident as the best single source, never more.

The fused grid lies on the robot map's lattice (its resolution and cell boundaries), enlarged to the
union of both extents; the robot's cells are copied unchanged and the cloud map is resampled
nearest-neighbour onto it (see :meth:`offload_nav.core.grid.Grid.sample_axes`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from offload_nav.core.grid import UNKNOWN, Grid, aligned_union
from offload_nav.core.params import param, validate

try:
    from offload_nav._nav_core import fuse_block
except ImportError:  # pragma: no cover - an unbuilt workspace fuses with numpy alone
    fuse_block = None


@dataclass
class FusionConfig:
    """Parameters of the ``map_fusion`` node; see config/map_fusion.yaml. Topic names are remaps."""
    rate: float = param(2.0, "How often, Hz, the held cloud map's age is checked (an expired one leaves the "
                             "fused map); input maps are fused as they arrive, as in the training env",
                        lo=0.0, lo_open=True, hi=100.0)
    max_cloud_age: float = param(30.0, "A cloud map whose header stamp is older than this, s, relative to "
                                       "now, is not merged", lo=0.0, lo_open=True, hi=1.0e6)
    feature_radius: float = param(3.0, "Radius, m, of the neighbourhood of known_fraction_near",
                                  lo=0.0, lo_open=True, hi=50.0)
    base_frame: str = param("base_link", "Robot base frame (its position comes from tf map_frame -> base_frame)")
    map_frame: str = param("map", "Frame of both input maps and of the fused map")
    warn_period: float = param(5.0, "Seconds between repeated warnings (malformed maps, missing tf)",
                               lo=0.1, hi=3600.0)

    def __post_init__(self):
        validate(self, "FusionConfig")


def fuse(robot: Grid, cloud: Optional[Grid]) -> Grid:
    """The fused grid of ``robot`` and ``cloud`` (see the module docstring); ``cloud=None`` (or an empty
    cloud grid) returns a copy of ``robot``. No Python loop over cells: aligned lattices (the SLAMs'
    usual case) by one C++ pass over the cloud's block, others with numpy."""
    if cloud is None or cloud.size == 0:
        return _frozen(Grid.trusted(robot.data.copy(), robot.resolution, robot.origin_x, robot.origin_y))
    res = robot.resolution
    row0, col0, height, width = aligned_union(robot, [cloud])
    out_x0 = robot.origin_x + col0 * res
    out_y0 = robot.origin_y + row0 * res
    xs = out_x0 + (np.arange(width) + 0.5) * res
    ys = out_y0 + (np.arange(height) + 0.5) * res

    r = np.full((height, width), UNKNOWN, dtype=np.int8)
    if robot.size:  # row0, col0 <= 0: the window contains the robot grid
        r[-row0:-row0 + robot.height, -col0:-col0 + robot.width] = robot.data

    # the cloud wins where it knows the cell and the robot does not, or is more confident
    block = cloud.block_of(xs, ys, half_x=0.5 * res, half_y=0.5 * res)
    if block is not None and fuse_block is not None:   # aligned lattices: the rule in one C++ pass
        rows, cols, src_rows, src_cols = block
        fuse_block(r, rows.start, cols.start, cloud.data[src_rows, src_cols])
        return _frozen(Grid.trusted(r, res, out_x0, out_y0))   # cells of the two valid inputs
    c = cloud.sample_axes(xs, ys, half_x=0.5 * res, half_y=0.5 * res)
    cloud_wins = _CONFIDENCE[c.view(np.uint8)] > _CONFIDENCE[r.view(np.uint8)]
    fused = np.where(cloud_wins, c, r)
    return _frozen(Grid.trusted(fused.astype(np.int8, copy=False), res, out_x0, out_y0))


def _frozen(grid: Grid) -> Grid:
    """The fused grid, read-only: a consumer holding it (the navigator) knows that the same object is
    the same map without comparing every cell. A new map is a new grid."""
    grid.data.flags.writeable = False
    return grid


def _confidence_table() -> np.ndarray:
    """|v - 50| of every int8 value v >= 0 (indexed by its uint8 bit pattern), -1 for unknown (< 0):
    one table lookup per cell instead of a dozen int16 array passes."""
    v = np.arange(256, dtype=np.uint8).view(np.int8).astype(np.int16)
    return np.where(v >= 0, np.abs(v - 50), -1).astype(np.int16)


_CONFIDENCE = _confidence_table()
