"""Costmap from an occupancy grid: obstacles inflated by the Jackal's footprint, in costmap_2d's manner.

Cell costs follow costmap_2d (uint8):

* ``LETHAL`` (254): the map says occupied (value >= ``lethal_threshold``);
* ``INSCRIBED`` (253): the cell centre is within the padded footprint's inscribed radius of an
  obstacle, so the robot centred there collides whatever its heading;
* ``252 * exp(-cost_scaling_factor * (d - inscribed_radius))`` up to ``inflation_radius``, 0 beyond;
* unknown cells (-1) are *traversable*: they cost ``max(unknown_cost, inflation)``, because the robot
  navigates to a waypoint without a prior map.

The costmap covers the grid enlarged on the same lattice to include given points (robot, goal) with
``unknown_margin`` around them, so a goal beyond the mapped area can be planned to through unknown space.

Footprint collision is exact up to the cell size and a heading bin: the lethal cells are dilated
(``cv2.dilate``) with the rasterised, rotated padded rectangle for each of ``heading_bins`` headings (each
kernel is the union over its bin's range), giving a configuration-space obstacle stack queried with one
gather per pose. Everything is vectorised (numpy + OpenCV); no Python loop over cells.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Optional

import cv2
import numpy as np

from offload_nav.core.grid import Grid
from offload_nav.core.params import param, validate


LETHAL = 254
INSCRIBED = 253
MAX_NON_OBSTACLE = 252


@dataclass
class CostmapConfig:
    """Costmap parameters (navigator ``~params``; see config/costmap.yaml), costmap_2d's names."""
    footprint_length: float = param(0.42, "Footprint length along x, m, before padding (jackal_navigation: 0.42)",
                                    lo=0.0, lo_open=True, hi=10.0)
    footprint_width: float = param(0.33, "Footprint width along y, m, before padding (jackal_navigation: 0.33)",
                                   lo=0.0, lo_open=True, hi=10.0)
    footprint_padding: float = param(0.1, "Padding added on every side of the footprint, m (covers the "
                                          "0.508 x 0.43 m chassis)", lo=0.0, hi=2.0)
    escape_padding: float = param(0.05, "Padding of the footprint the local planner checks instead when no "
                                        "trajectory clears the full padding (the robot may use the margin, "
                                        "not its chassis, to leave a tight spot), m", lo=0.0, hi=2.0)
    inflation_radius: float = param(0.55, "Distance from an obstacle within which cells get a cost, m. "
                                          "jackal_navigation's 0.30 is below the padded footprint's "
                                          "circumscribed radius (0.41): plans then hug convex corners where "
                                          "the turning robot wedges", lo=0.0, hi=10.0)
    cost_scaling_factor: float = param(10.0, "Exponential decay rate of the inflation cost beyond the "
                                             "inscribed radius, 1/m (costmap_2d: 10)", lo=0.0, hi=1000.0)
    lethal_threshold: int = param(65, "Occupancy values (0..100) at or above this are obstacles "
                                      "(map_server's occupied_thresh 0.65)", lo=1, hi=100)
    unknown_cost: int = param(20, "Cost (0..252) of an unknown cell: traversable, mildly avoided",
                              lo=0, hi=MAX_NON_OBSTACLE)
    heading_bins: int = param(32, "Heading bins of the footprint collision stack (configuration space)",
                              lo=4, hi=360)
    unknown_margin: float = param(3.0, "Unknown space kept around the robot and the goal beyond the map's "
                                       "extent, m", lo=0.0, hi=100.0)

    def __post_init__(self):
        validate(self, "CostmapConfig")

    @property
    def half_extents(self) -> tuple[float, float]:
        """Padded footprint half-length (x) and half-width (y), m."""
        return self.padded_half_extents(self.footprint_padding)

    def padded_half_extents(self, padding: float) -> tuple[float, float]:
        """Half-length and half-width of the footprint with ``padding`` on every side, m."""
        return 0.5 * self.footprint_length + padding, 0.5 * self.footprint_width + padding

    @property
    def inscribed_radius(self) -> float:
        return min(self.half_extents)

    @property
    def circumscribed_radius(self) -> float:
        return math.hypot(*self.half_extents)


def footprint_polygon(config: CostmapConfig) -> np.ndarray:
    """The padded footprint's corners (4, 2) in the base frame, counter-clockwise."""
    a, b = config.half_extents
    return np.array([[a, b], [-a, b], [-a, -b], [a, -b]])


def _kernel(a: float, b: float, res: float, angles: Iterable[float]) -> np.ndarray:
    """uint8 kernel: offsets (rows = y, cols = x, centred) whose cell may overlap the rectangle of half
    extents (a, b) rotated by any of ``angles``: cell centres within the rectangle grown by half a cell
    diagonal (conservative for any relative rotation of cell and rectangle)."""
    r = int(math.ceil((math.hypot(a, b) + res) / res))
    d = np.arange(-r, r + 1) * res
    dx, dy = d[None, :], d[:, None]
    out = np.zeros((2 * r + 1, 2 * r + 1), dtype=bool)
    grow = 0.5 * math.sqrt(2.0) * res
    for th in angles:
        c, s = math.cos(th), math.sin(th)
        u = c * dx + s * dy
        v = -s * dx + c * dy
        out |= (np.abs(u) <= a + grow) & (np.abs(v) <= b + grow)
    return out.astype(np.uint8)


class Costmap:
    """Inflated costs and footprint collision on a grid's lattice (see the module docstring)."""

    def __init__(self, grid: Grid, config: CostmapConfig | None = None,
                 include: Iterable[tuple[float, float]] = ()):
        self.config = c = config or CostmapConfig()
        res = grid.resolution
        self.resolution = res
        pts = [(float(x), float(y)) for x, y in include if math.isfinite(x) and math.isfinite(y)]
        # window on the grid's lattice: the grid plus every included point with the margin
        x0, y0, x1, y1 = grid.extent() if grid.size else (math.inf, math.inf, -math.inf, -math.inf)
        m = c.unknown_margin
        for x, y in pts:
            x0, y0, x1, y1 = min(x0, x - m), min(y0, y - m), max(x1, x + m), max(y1, y + m)
        if not math.isfinite(x0):
            x0, y0, x1, y1 = grid.origin_x, grid.origin_y, grid.origin_x + res, grid.origin_y + res
        col0 = int(math.floor((x0 - grid.origin_x) / res + 1e-9))
        row0 = int(math.floor((y0 - grid.origin_y) / res + 1e-9))
        col1 = int(math.ceil((x1 - grid.origin_x) / res - 1e-9))
        row1 = int(math.ceil((y1 - grid.origin_y) / res - 1e-9))
        col0, row0 = min(col0, 0), min(row0, 0)
        col1, row1 = max(col1, grid.width), max(row1, grid.height)
        self.origin_x = grid.origin_x + col0 * res
        self.origin_y = grid.origin_y + row0 * res
        h, w = row1 - row0, col1 - col0
        occ = np.full((h, w), -1, dtype=np.int8)
        if grid.size:
            occ[-row0:-row0 + grid.height, -col0:-col0 + grid.width] = grid.data
        self.occupancy = occ
        self.lethal = occ >= c.lethal_threshold
        self.unknown = occ < 0
        self.cost = self._inflate()
        self._cspace: Optional[np.ndarray] = None
        self._windows: dict[float, tuple] = {}       # padding -> (r0, c0, r1, c1, stack)
        self._kernel_lists: dict[float, list] = {}

    # --- geometry ------------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return self.cost.shape

    @property
    def width(self) -> int:
        return self.cost.shape[1]

    @property
    def height(self) -> int:
        return self.cost.shape[0]

    def extent(self) -> tuple[float, float, float, float]:
        return (self.origin_x, self.origin_y, self.origin_x + self.width * self.resolution,
                self.origin_y + self.height * self.resolution)

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        """Whether (x, y) lies inside the costmap at least ``margin`` from its edge."""
        x0, y0, x1, y1 = self.extent()
        return x0 + margin <= x <= x1 - margin and y0 + margin <= y <= y1 - margin

    def cells(self, x, y):
        """(rows, cols, inside) of map-frame points (arrays); rows/cols are clipped into the grid."""
        col = np.floor((np.asarray(x, dtype=np.float64) - self.origin_x) / self.resolution).astype(np.int64)
        row = np.floor((np.asarray(y, dtype=np.float64) - self.origin_y) / self.resolution).astype(np.int64)
        inside = (row >= 0) & (row < self.height) & (col >= 0) & (col < self.width)
        return np.clip(row, 0, self.height - 1), np.clip(col, 0, self.width - 1), inside

    def cost_at(self, x, y) -> np.ndarray:
        """Cost of the cells containing the points; outside the costmap: ``unknown_cost``."""
        r, c, inside = self.cells(x, y)
        return np.where(inside, self.cost[r, c], np.uint8(self.config.unknown_cost))

    def lethal_at(self, x, y) -> np.ndarray:
        r, c, inside = self.cells(x, y)
        return inside & self.lethal[r, c]

    # --- inflation -----------------------------------------------------------------------------
    def _inflate(self) -> np.ndarray:
        c = self.config
        cost = np.zeros(self.lethal.shape, dtype=np.uint8)
        if self.lethal.any():
            free = np.ascontiguousarray((~self.lethal).astype(np.uint8))
            dist = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE).astype(np.float32)
            dist *= self.resolution
            inscribed = c.inscribed_radius
            band = (dist > inscribed) & (dist <= c.inflation_radius)
            decay = MAX_NON_OBSTACLE * np.exp(-c.cost_scaling_factor * (dist[band] - inscribed))
            cost[band] = np.clip(np.rint(decay), 0, MAX_NON_OBSTACLE).astype(np.uint8)
            cost[dist <= inscribed] = INSCRIBED
            cost[self.lethal] = LETHAL
            self.distance = dist
        else:
            self.distance = np.full(self.lethal.shape, np.inf, dtype=np.float32)
        unk = self.unknown & (cost < c.unknown_cost)
        cost[unk] = c.unknown_cost
        return cost

    # --- footprint collision (configuration space) ---------------------------------------------
    def _kernels(self, padding: float) -> list[np.ndarray]:
        if padding not in self._kernel_lists:
            c = self.config
            a, b = c.padded_half_extents(padding)
            n = c.heading_bins
            step = 2.0 * math.pi / n
            self._kernel_lists[padding] = [_kernel(a, b, self.resolution, (k * step - 0.5 * step, k * step,
                                                                           k * step + 0.5 * step)) for k in range(n)]
        return self._kernel_lists[padding]

    def _stack(self, r0: int, c0: int, r1: int, c1: int, padding: Optional[float] = None) -> np.ndarray:
        """bool (heading_bins, r1 - r0, c1 - c0): configuration-space obstacles of that window for the
        footprint with ``padding`` (default: footprint_padding)."""
        n = self.config.heading_bins
        kernels = self._kernels(self.config.footprint_padding if padding is None else padding)
        pad = kernels[0].shape[0] // 2 + 1
        R0, C0 = max(0, r0 - pad), max(0, c0 - pad)
        R1, C1 = min(self.height, r1 + pad), min(self.width, c1 + pad)
        src = self.lethal[R0:R1, C0:C1]
        stack = np.zeros((n, r1 - r0, c1 - c0), dtype=bool)
        if not src.any():
            return stack
        src = np.ascontiguousarray(src.astype(np.uint8))
        half = n // 2 if n % 2 == 0 else None
        for k in range(n):
            if half is not None and k >= half:       # a rectangle is symmetric under a half turn
                stack[k] = stack[k - half]
                continue
            d = cv2.dilate(src, kernels[k], borderType=cv2.BORDER_CONSTANT, borderValue=0)
            stack[k] = d[r0 - R0:r1 - R0, c0 - C0:c1 - C0] > 0
        return stack

    @property
    def cspace(self) -> np.ndarray:
        """bool (heading_bins, H, W): the padded footprint centred on the cell at the bin's heading
        overlaps a lethal cell, for the whole costmap (built on first use)."""
        if self._cspace is None:
            self._cspace = self._stack(0, 0, self.height, self.width)
        return self._cspace

    def heading_bin(self, yaw) -> np.ndarray:
        n = self.config.heading_bins
        return np.mod(np.rint(np.asarray(yaw) / (2.0 * math.pi / n)).astype(np.int64), n)

    def footprint_collides(self, x, y, yaw, padding: Optional[float] = None) -> np.ndarray:
        """Whether the footprint padded by ``padding`` (default: footprint_padding) at each pose
        overlaps an obstacle (vectorised; outside the costmap is unknown, i.e. free). The
        configuration space is built for a window around the queried poses and cached, so a local
        planner's queries around the robot cost one gather."""
        padding = self.config.footprint_padding if padding is None else float(padding)
        default = padding == self.config.footprint_padding
        r, c, inside = self.cells(x, y)
        bins = self.heading_bin(yaw)
        if default and self._cspace is not None:
            return inside & self._cspace[bins, r, c]
        if not np.any(inside):
            return np.zeros(np.shape(r), dtype=bool)
        ri, ci = r[inside] if np.ndim(r) else r, c[inside] if np.ndim(c) else c
        lo_r, hi_r, lo_c, hi_c = int(np.min(ri)), int(np.max(ri)) + 1, int(np.min(ci)), int(np.max(ci)) + 1
        w = self._windows.get(padding)
        if w is None or lo_r < w[0] or lo_c < w[1] or hi_r > w[2] or hi_c > w[3]:
            grow = max(hi_r - lo_r, hi_c - lo_c, int(round(2.0 / self.resolution)))
            r0, c0 = max(0, lo_r - grow), max(0, lo_c - grow)
            r1, c1 = min(self.height, hi_r + grow), min(self.width, hi_c + grow)
            if default and (r1 - r0) * (c1 - c0) >= 0.5 * self.height * self.width:
                return inside & self.cspace[bins, r, c]
            w = self._windows[padding] = (r0, c0, r1, c1, self._stack(r0, c0, r1, c1, padding))
        return inside & w[4][bins, r - w[0], c - w[1]]
