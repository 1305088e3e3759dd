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

Footprint collision is exact up to the cell size and a heading bin: the lethal cells are dilated with
the rasterised, rotated padded rectangle for each of ``heading_bins`` headings (each kernel is the union
over its bin's range; C++ ``_nav_core.footprint_stack``, all bins in one pass), giving a
configuration-space obstacle stack queried with one gather per pose. No Python loop over cells.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Iterable, Optional

import numpy as np

from offload_nav.core.grid import Grid

try:
    from offload_nav._nav_core import footprint_stack, inflate_costs
    _CORE_ERROR: Optional[ImportError] = None
except ImportError as _exc:  # pragma: no cover - an unbuilt workspace: Costmap says how to build it
    footprint_stack = inflate_costs = None
    _CORE_ERROR = _exc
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


@functools.lru_cache(maxsize=16)
def _heading_kernels(a: float, b: float, res: float, bins: int) -> tuple[np.ndarray, ...]:
    """One kernel per heading bin, each the union over its bin's range (built once per footprint: every
    map update makes a new Costmap, and rebuilding 32 kernels each time was a tenth of the env's time)."""
    step = 2.0 * math.pi / bins
    return tuple(_kernel(a, b, res, (k * step - 0.5 * step, k * step, k * step + 0.5 * step))
                 for k in range(bins))


@functools.lru_cache(maxsize=16)
def _inflation_table(inscribed: float, inflation_radius: float, cost_scaling_factor: float, res: float,
                     reach: int) -> np.ndarray:
    """uint8 (reach^2 + 1,): the cost of a cell whose nearest lethal cell is sqrt(i) cells away, with the
    arithmetic (float32 metres, costmap_2d's decay) once applied to cv2.distanceTransform's exact
    distances: 0 is LETHAL, INSCRIBED within the inscribed radius, then the decay to 0 at the inflation
    radius (inflate_costs looks every cell up in it)."""
    cells = np.sqrt(np.arange(reach * reach + 1, dtype=np.float64)).astype(np.float32)
    dist = cells * np.float32(res)
    cost = np.zeros(dist.shape, dtype=np.uint8)
    band = (dist > inscribed) & (dist <= inflation_radius)
    decay = MAX_NON_OBSTACLE * np.exp(-cost_scaling_factor * (dist[band] - inscribed))
    cost[band] = np.clip(np.rint(decay), 0, MAX_NON_OBSTACLE).astype(np.uint8)
    cost[dist <= inscribed] = INSCRIBED
    cost[0] = LETHAL
    return cost


@functools.lru_cache(maxsize=16)
def _kernel_array(a: float, b: float, res: float, bins: int) -> np.ndarray:
    """The heading kernels as footprint_stack takes them: (bins, 2R+1, 2R+1), only the first half of an
    even count (a rectangle is symmetric under a half turn: bin k + n/2 is bin k)."""
    kernels = _heading_kernels(a, b, res, bins)
    return np.ascontiguousarray(np.stack(kernels[: bins // 2] if bins % 2 == 0 else kernels))


class Costmap:
    """Inflated costs and footprint collision on a grid's lattice (see the module docstring)."""

    def __init__(self, grid: Grid, config: CostmapConfig | None = None,
                 include: Iterable[tuple[float, float]] = (), previous: Optional["Costmap"] = None):
        """``previous``: the costmap this one replaces (same config and lattice); its inflation is
        reused wherever no obstacle within the inflation radius changed, with identical results."""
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
        if footprint_stack is None:
            raise ImportError("offload_nav._nav_core is not built: run `make setup` "
                              f"(import failed: {_CORE_ERROR})") from _CORE_ERROR
        reuse = self._reuse(previous) if previous is not None else None
        self.cost = self._inflate(previous, reuse)
        self._cspace: Optional[np.ndarray] = None
        self._windows: dict[float, tuple] = {}       # padding -> (r0, c0, r1, c1, stack)
        if reuse is not None:
            self._take_windows(previous, *reuse)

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
    def _inflate(self, previous: Optional["Costmap"], reuse: Optional[tuple]) -> np.ndarray:
        """Costs: the inflation of the lethal cells (exact distances up to the inflation radius, from
        scratch or updated from ``previous`` in the windows where obstacles changed), then unknown."""
        c = self.config
        reach = self._reach_cells()
        h, w = self.lethal.shape
        self._inflation = np.zeros((h, w), dtype=np.uint8)
        if reuse is None:
            rects = [(0, 0, h, w)]
        else:
            dr, dc, overlap, changed = reuse
            r0, c0, r1, c1 = overlap
            self._inflation[r0:r1, c0:c1] = previous._inflation[r0 - dr:r1 - dr, c0 - dc:c1 - dc]
            rects = [self._grown(r, reach) for r in changed]
        table = _inflation_table(c.inscribed_radius, c.inflation_radius, c.cost_scaling_factor, self.resolution,
                                 reach)
        for r0, c0, r1, c1 in rects:
            self._inflation[r0:r1, c0:c1] = inflate_costs(self.lethal, r0, c0, r1, c1, table, reach)
        # unknown cells cost at least unknown_cost: two whole-grid passes, no boolean indexing
        floor = self.unknown.view(np.uint8) * np.uint8(c.unknown_cost)
        return np.maximum(self._inflation, floor, out=floor)

    def _reach_cells(self) -> int:
        """Cells beyond which an obstacle cannot change a cell's cost."""
        c = self.config
        return int(math.ceil(max(c.inflation_radius, c.inscribed_radius) / self.resolution)) + 2

    def _grown(self, rect: tuple[int, int, int, int], by: int) -> tuple[int, int, int, int]:
        r0, c0, r1, c1 = rect
        h, w = self.lethal.shape
        return max(0, r0 - by), max(0, c0 - by), min(h, r1 + by), min(w, c1 + by)

    def _reuse(self, previous: "Costmap") -> Optional[tuple]:
        """How ``previous`` can be reused: (dr, dc, overlap, changed), with previous's cell (0, 0) at this
        costmap's (dr, dc), the overlap (r0, c0, r1, c1) in this costmap's cells, and the rectangles
        whose cells differ: the bounding box of the changed obstacles and the cells previous did not
        cover (the map grew). None when it cannot be (another config or resolution, an offset lattice)."""
        res = self.resolution
        if previous.config != self.config or previous.resolution != res:
            return None
        fr, fc = (previous.origin_y - self.origin_y) / res, (previous.origin_x - self.origin_x) / res
        dr, dc = int(round(fr)), int(round(fc))
        if abs(fr - dr) > 1e-6 or abs(fc - dc) > 1e-6:
            return None
        h, w = self.lethal.shape
        r0, c0 = max(0, dr), max(0, dc)
        r1, c1 = min(h, dr + previous.height), min(w, dc + previous.width)
        if r0 >= r1 or c0 >= c1:
            return None
        changed = []
        diff = self.lethal[r0:r1, c0:c1] != previous.lethal[r0 - dr:r1 - dr, c0 - dc:c1 - dc]
        if diff.any():
            rows, cols = np.flatnonzero(diff.any(axis=1)), np.flatnonzero(diff.any(axis=0))
            changed.append((r0 + int(rows[0]), c0 + int(cols[0]), r0 + int(rows[-1]) + 1, c0 + int(cols[-1]) + 1))
        for a, b, cc0, cc1 in ((0, r0, 0, w), (r1, h, 0, w), (r0, r1, 0, c0), (r0, r1, c1, w)):
            if a < b and cc0 < cc1:
                changed.append((a, cc0, b, cc1))
        return dr, dc, (r0, c0, r1, c1), changed

    def _take_windows(self, previous: "Costmap", dr: int, dc: int, overlap, changed) -> None:
        """Takes previous's collision windows over, each redilated only around what changed. They are
        moved, not copied (megabytes per map update): previous builds a window afresh if asked again."""
        h, w = self.lethal.shape
        for padding, (r0, c0, r1, c1, stack) in list(previous._windows.items()):
            R0, C0, R1, C1 = r0 + dr, c0 + dc, r1 + dr, c1 + dc
            if R0 < 0 or C0 < 0 or R1 > h or C1 > w:
                continue
            del previous._windows[padding]
            pad = self._pad(padding)
            for rect in changed:
                g0, g1, g2, g3 = self._grown(rect, pad)
                a, b, cc, d = max(g0, R0), max(g1, C0), min(g2, R1), min(g3, C1)
                if a < cc and b < d:
                    stack[:, a - R0:cc - R0, b - C0:d - C0] = self._stack(a, b, cc, d, padding)
            self._windows[padding] = (R0, C0, R1, C1, stack)

    # --- footprint collision (configuration space) ---------------------------------------------
    def _kernels(self, padding: Optional[float] = None) -> np.ndarray:
        """The heading kernels of the footprint with ``padding`` (default: footprint_padding), as
        footprint_stack takes them."""
        c = self.config
        return _kernel_array(*c.padded_half_extents(c.footprint_padding if padding is None else padding),
                             self.resolution, c.heading_bins)

    def _pad(self, padding: Optional[float] = None) -> int:
        """Cells around a window whose lethal cells can reach into its stack."""
        return self._kernels(padding).shape[1] // 2 + 1

    def _stack(self, r0: int, c0: int, r1: int, c1: int, padding: Optional[float] = None) -> np.ndarray:
        """bool (heading_bins, r1 - r0, c1 - c0): configuration-space obstacles of that window for the
        footprint with ``padding`` (default: footprint_padding)."""
        n = self.config.heading_bins
        kernels, pad = self._kernels(padding), self._pad(padding)
        if not self.lethal[max(0, r0 - pad):r1 + pad, max(0, c0 - pad):c1 + pad].any():
            return np.zeros((n, r1 - r0, c1 - c0), dtype=bool)
        # each bin's dilation of the lethal cells by its kernel (C++: all bins in one pass)
        return footprint_stack(self.lethal, r0, c0, r1, c1, kernels, n)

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
        r, c, inside = self.cells(x, y)
        bins = self.heading_bin(yaw)
        if padding == self.config.footprint_padding and self._cspace is not None:
            return inside & self._cspace[bins, r, c]
        if not np.any(inside):
            return np.zeros(np.shape(r), dtype=bool)
        ri, ci = r[inside] if np.ndim(r) else r, c[inside] if np.ndim(c) else c
        r0, c0, stack = self._window(int(np.min(ri)), int(np.max(ri)) + 1, int(np.min(ci)), int(np.max(ci)) + 1,
                                     padding)
        return inside & stack[bins, r - r0, c - c0]

    def collision_window(self, box: tuple[float, float, float, float],
                         padding: Optional[float] = None) -> tuple[int, int, np.ndarray]:
        """(row0, col0, stack): the configuration-space stack (heading_bins, h, w) of a window whose cell
        (0, 0) is costmap cell (row0, col0) and which holds every cell of the map-frame box (x0, y0, x1,
        y1) that lies in the costmap: what the local planner's C++ core checks trajectories against."""
        padding = self.config.footprint_padding if padding is None else float(padding)
        x0, y0, x1, y1 = box
        (r_lo, c_lo), (r_hi, c_hi) = self._clipped(*self._cell(x0, y0)), self._clipped(*self._cell(x1, y1))
        return self._window(r_lo, r_hi + 1, c_lo, c_hi + 1, padding)

    def _cell(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of one point as :meth:`cells` computes it (unclipped), without numpy's overhead."""
        return (math.floor((float(y) - self.origin_y) / self.resolution),
                math.floor((float(x) - self.origin_x) / self.resolution))

    def _clipped(self, row: int, col: int) -> tuple[int, int]:
        return min(max(row, 0), self.height - 1), min(max(col, 0), self.width - 1)

    def pose_collides(self, x: float, y: float, yaw: float) -> bool:
        """:meth:`footprint_collides` of one pose with the default padding (the local planner asks it
        every cycle; scalar arithmetic, the same cells and heading bin)."""
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(yaw)):
            return bool(self.footprint_collides(x, y, yaw))
        row, col = self._cell(x, y)
        if not (0 <= row < self.height and 0 <= col < self.width):
            return False
        n = self.config.heading_bins
        b = round(yaw / (2.0 * math.pi / n)) % n        # half to even, as heading_bin's np.rint
        r0, c0, stack = self._window(row, row + 1, col, col + 1, self.config.footprint_padding)
        return bool(stack[b, row - r0, col - c0])

    def _window(self, lo_r: int, hi_r: int, lo_c: int, hi_c: int, padding: float) -> tuple[int, int, np.ndarray]:
        """A cached stack window holding rows [lo_r, hi_r) and cols [lo_c, hi_c); grown generously when
        rebuilt, so a local planner's queries around the robot reuse it (the whole costmap's stack once
        the window would be half of it)."""
        default = padding == self.config.footprint_padding
        if default and self._cspace is not None:
            return 0, 0, self._cspace
        w = self._windows.get(padding)
        if w is None or lo_r < w[0] or lo_c < w[1] or hi_r > w[2] or hi_c > w[3]:
            grow = max(hi_r - lo_r, hi_c - lo_c, int(round(2.0 / self.resolution)))
            r0, c0 = max(0, lo_r - grow), max(0, lo_c - grow)
            r1, c1 = min(self.height, hi_r + grow), min(self.width, hi_c + grow)
            if default and (r1 - r0) * (c1 - c0) >= 0.5 * self.height * self.width:
                return 0, 0, self.cspace
            w = self._windows[padding] = (r0, c0, r1, c1, self._stack(r0, c0, r1, c1, padding))
        return w[0], w[1], w[4]
