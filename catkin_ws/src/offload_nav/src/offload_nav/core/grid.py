"""Occupancy grids in nav_msgs/OccupancyGrid's layout, without ROS.

``Grid.data[row, col]`` is the occupancy of the cell whose lower-left corner is at
``(origin_x + col * resolution, origin_y + row * resolution)`` in the map frame: rows run along y, columns
along x, row-major from the origin cell (``data.ravel()`` is exactly OccupancyGrid ``data``). Values are
``-1`` (unknown) or an occupancy percentage ``0..100``. The grid is axis-aligned (no origin rotation).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

UNKNOWN = -1

_EPS = 1e-9
"""Relative tolerance (in cells) for floating-point cell boundaries."""


def _check_data(data: np.ndarray) -> None:
    if not isinstance(data, np.ndarray):
        raise ValueError(f"Grid.data must be a numpy array, got {type(data).__name__}")
    if data.ndim != 2:
        raise ValueError(f"Grid.data must be 2-D (rows = y, cols = x), got shape {data.shape}")
    if data.dtype != np.int8:
        raise ValueError(f"Grid.data must have dtype int8, got {data.dtype}")
    bad = (data != UNKNOWN) & ((data < 0) | (data > 100))
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise ValueError(f"Grid.data has {int(bad.sum())} value(s) outside {{-1}} and 0..100, "
                         f"e.g. {int(data[r, c])} at row {r}, col {c}")


@dataclass(eq=False)
class Grid:
    """An axis-aligned occupancy grid (see the module docstring for the layout)."""
    data: np.ndarray
    resolution: float
    origin_x: float = 0.0
    origin_y: float = 0.0

    def __eq__(self, other) -> bool:
        """The same geometry and cells. (A dataclass' own ``==`` compares the arrays with ``==``, which
        Python 3.13's field-by-field comparison turns into an ambiguous truth value.)"""
        if not isinstance(other, Grid):
            return NotImplemented
        return (self.resolution, self.origin_x, self.origin_y) == (other.resolution, other.origin_x, other.origin_y) \
            and self.data.shape == other.data.shape and bool(np.array_equal(self.data, other.data))

    __hash__ = None     # mutable: no hash, as the dataclass had

    def __post_init__(self):
        _check_data(self.data)
        self._check_numbers()

    @classmethod
    def trusted(cls, data: np.ndarray, resolution: float, origin_x: float = 0.0, origin_y: float = 0.0) -> "Grid":
        """A grid of values already known valid (int8 -1..100 from our own SLAM core or fusion): the
        shape, dtype and numbers are checked, the per-cell range check is skipped (a tenth of a ms per
        map at 270 000 cells, several times a sim second in the training env)."""
        if not isinstance(data, np.ndarray) or data.ndim != 2 or data.dtype != np.int8:
            _check_data(data)
        grid = cls.__new__(cls)
        grid.data = data
        grid.resolution, grid.origin_x, grid.origin_y = resolution, origin_x, origin_y
        Grid._check_numbers(grid)
        return grid

    def _check_numbers(self) -> None:
        for name in ("resolution", "origin_x", "origin_y"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise ValueError(f"Grid.{name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"Grid.{name} must be finite, got {value}")
            setattr(self, name, float(value))
        if self.resolution <= 0.0:
            raise ValueError(f"Grid.resolution must be > 0, got {self.resolution}")

    # --- geometry ---------------------------------------------------------------------------------
    @property
    def width(self) -> int:
        """Number of columns (cells along x)."""
        return int(self.data.shape[1])

    @property
    def height(self) -> int:
        """Number of rows (cells along y)."""
        return int(self.data.shape[0])

    @property
    def size(self) -> int:
        return int(self.data.size)

    def extent(self) -> tuple[float, float, float, float]:
        """``(x0, y0, x1, y1)``: the map-frame rectangle the grid covers."""
        return (self.origin_x, self.origin_y, self.origin_x + self.width * self.resolution,
                self.origin_y + self.height * self.resolution)

    def world_to_cell(self, x, y):
        """``(row, col)`` of the cell containing map-frame point ``(x, y)``; may lie outside the grid.

        Scalars give ints, arrays give int64 arrays (vectorised)."""
        row = np.floor((np.asarray(y, dtype=np.float64) - self.origin_y) / self.resolution + _EPS)
        col = np.floor((np.asarray(x, dtype=np.float64) - self.origin_x) / self.resolution + _EPS)
        if row.ndim == 0 and col.ndim == 0:
            return int(row), int(col)
        return row.astype(np.int64), col.astype(np.int64)

    def contains_cell(self, row, col):
        """Whether ``(row, col)`` (scalars or arrays) index a cell of the grid."""
        return (np.asarray(row) >= 0) & (np.asarray(row) < self.height) & \
               (np.asarray(col) >= 0) & (np.asarray(col) < self.width)

    def cell_centers(self) -> tuple[np.ndarray, np.ndarray]:
        """``(xs, ys)``: the x of each column's centre (shape ``(W,)``) and the y of each row's centre
        (shape ``(H,)``); broadcast ``xs[None, :]`` / ``ys[:, None]`` for per-cell arrays."""
        xs = self.origin_x + (np.arange(self.width) + 0.5) * self.resolution
        ys = self.origin_y + (np.arange(self.height) + 0.5) * self.resolution
        return xs, ys

    def known_mask(self) -> np.ndarray:
        """Boolean ``(H, W)`` array, True where the cell is known (value >= 0)."""
        return self.data >= 0

    def copy(self) -> "Grid":
        return Grid(self.data.copy(), self.resolution, self.origin_x, self.origin_y)

    @staticmethod
    def empty(resolution: float, x0: float, y0: float, x1: float, y1: float) -> "Grid":
        """An all-unknown grid with its origin at ``(x0, y0)`` covering at least ``[x0, x1] x [y0, y1]``."""
        if not (math.isfinite(resolution) and resolution > 0.0):
            raise ValueError(f"Grid.empty: resolution must be > 0 and finite, got {resolution}")
        if not all(math.isfinite(v) for v in (x0, y0, x1, y1)):
            raise ValueError(f"Grid.empty: bounds must be finite, got {(x0, y0, x1, y1)}")
        if x1 < x0 or y1 < y0:
            raise ValueError(f"Grid.empty: need x0 <= x1 and y0 <= y1, got {(x0, y0, x1, y1)}")
        w = _cells(x1 - x0, resolution)
        h = _cells(y1 - y0, resolution)
        return Grid(np.full((h, w), UNKNOWN, dtype=np.int8), resolution, x0, y0)

    # --- resampling ---------------------------------------------------------------------------------
    def sample_axes(self, xs: np.ndarray, ys: np.ndarray, half_x: float = 0.0,
                    half_y: float = 0.0) -> np.ndarray:
        """Nearest-neighbour values of this grid at the points ``xs[None, :] x ys[:, None]`` (int8 array
        of shape ``(len(ys), len(xs))``; ``-1`` outside the grid).

        A point takes the value of the cell that contains it. With ``half_x``/``half_y`` > 0, the points
        are the centres of target cells of that half size: a target cell whose centre falls outside this
        grid but which still overlaps it takes the nearest edge cell (its nearest cell by centre), so a
        union of two grids whose origins differ by a fraction of a cell has no spurious unknown seam.
        """
        xs = np.asarray(xs, dtype=np.float64)
        ys = np.asarray(ys, dtype=np.float64)
        out = np.full((ys.size, xs.size), UNKNOWN, dtype=np.int8)
        if self.size == 0 or xs.size == 0 or ys.size == 0:
            return out
        block = self.block_of(xs, ys, half_x, half_y)
        if block is not None:     # aligned lattices (the usual case): one block copy
            rs, cs, src_r, src_c = block
            out[rs, cs] = self.data[src_r, src_c]
            return out
        cols, col_ok = self._axis_index(xs, self.origin_x, self.width, half_x)
        rows, row_ok = self._axis_index(ys, self.origin_y, self.height, half_y)
        ri, ci = np.nonzero(row_ok)[0], np.nonzero(col_ok)[0]
        out[np.ix_(ri, ci)] = self.data[np.ix_(rows[ri], cols[ci])]
        return out

    def block_of(self, xs: np.ndarray, ys: np.ndarray, half_x: float = 0.0,
                 half_y: float = 0.0) -> Optional[tuple[slice, slice, slice, slice]]:
        """When :meth:`sample_axes` at these points is one block of this grid, (rows, cols) of the
        points and (rows, cols) of this grid it copies, as slices; else None (offset lattices, points
        in no cell)."""
        xs = np.asarray(xs, dtype=np.float64)
        ys = np.asarray(ys, dtype=np.float64)
        if self.size == 0 or xs.size == 0 or ys.size == 0:
            return None
        cols, col_ok = self._axis_index(xs, self.origin_x, self.width, half_x)
        rows, row_ok = self._axis_index(ys, self.origin_y, self.height, half_y)
        ri, ci = np.nonzero(row_ok)[0], np.nonzero(col_ok)[0]
        if ri.size == 0 or ci.size == 0:
            return None
        parts = (_as_slice(ri), _as_slice(ci), _as_slice(rows[ri]), _as_slice(cols[ci]))
        return parts if all(p is not None for p in parts) else None

    def _axis_index(self, centres: np.ndarray, origin: float, n: int, half: float):
        res = self.resolution
        idx = np.floor((centres - origin) / res + _EPS).astype(np.int64)
        lo, hi = origin, origin + n * res
        tol = _EPS * res
        ok = (centres + half > lo + tol) & (centres - half < hi - tol) if half > 0.0 else (idx >= 0) & (idx < n)
        return np.clip(idx, 0, n - 1), ok


def _as_slice(idx: np.ndarray) -> Optional[slice]:
    """The slice equal to a non-empty index array of consecutive increasing integers, else None."""
    first, n = int(idx[0]), idx.size
    if int(idx[-1]) - first == n - 1 and (n < 3 or bool(np.all(np.diff(idx) == 1))):
        return slice(first, first + n)
    return None


def _cells(length: float, resolution: float) -> int:
    """Cells needed to cover ``length`` metres (boundaries within floating error of a cell edge snap)."""
    return max(0, int(math.ceil(length / resolution - 1e-6)))


def aligned_union(base: Grid, others: list[Grid]) -> tuple[int, int, int, int]:
    """Cell window of ``base``'s lattice covering ``base`` and every non-empty grid of ``others``.

    Returns ``(row0, col0, height, width)``: the window starts ``row0``/``col0`` cells from ``base``'s
    origin (negative = below / left of it); ``base``'s own cells map 1:1 into the window."""
    res = base.resolution
    boxes = [g.extent() for g in ([base] if base.size else []) + [g for g in others if g.size]]
    if not boxes:
        return 0, 0, base.height, base.width
    x0 = min(b[0] for b in boxes)
    y0 = min(b[1] for b in boxes)
    x1 = max(b[2] for b in boxes)
    y1 = max(b[3] for b in boxes)
    col0 = int(math.floor((x0 - base.origin_x) / res + 1e-6))
    row0 = int(math.floor((y0 - base.origin_y) / res + 1e-6))
    width = _cells(x1 - (base.origin_x + col0 * res), res)
    height = _cells(y1 - (base.origin_y + row0 * res), res)
    return row0, col0, height, width
