"""Global planner: Dijkstra on the costmap (navfn's scheme), with a clear no-path result.

Like navfn, the planner computes a *potential* from the goal: the cheapest cost-weighted distance of
every cell to the goal over the 8-connected grid (edge cost = length x mean of the two cells' step
costs, step cost = ``1 + cost_factor * cost / 252``; cells at ``INSCRIBED`` or ``LETHAL`` are not
traversable), then descends it from the start. The potential is also the local planner's goal-distance
field, so the local planner is attracted along the plan around obstacles, not through them.

The potential is Dijkstra's, exact, computed by the C++ module ``offload_nav._planner_core`` (a
binary heap: 4 ms on 200 x 180 cells, where numpy relaxation sweeps took 97 ms and were a fifth of the
training env's time). Planning runs on the costmap down-sampled by ``downsample`` (a coarse cell takes
the highest cost of its fine cells, so the plan stays conservative).
"""
from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field
from typing import Optional

import cv2
import numpy as np

from offload_nav.core.params import param, validate
from offload_nav.nav.costmap import INSCRIBED, LETHAL, MAX_NON_OBSTACLE, Costmap

try:
    from offload_nav._planner_core import cost_to_go, descend, extend_into
    _CORE_ERROR: Optional[ImportError] = None
except ImportError as _exc:  # pragma: no cover - depends on the build
    cost_to_go = descend = extend_into = None
    _CORE_ERROR = _exc

BLOCKED = 1.0e30
"""Step cost marking a non-traversable cell (any value >= the grid's ``blocked_cost`` works)."""


@dataclass
class PlannerConfig:
    """Global planner parameters (navigator ``~params``; see config/global_planner.yaml)."""
    downsample: int = param(2, "Plan on cells this many costmap cells wide (2: 0.1 m cells on a 0.05 m map)",
                            lo=1, hi=16)
    cost_factor: float = param(3.0, "Step cost of a cell = 1 + cost_factor * cost / 252 (navfn's "
                                    "COST_FACTOR role): how strongly the plan keeps off obstacles", lo=0.0, hi=100.0)
    default_tolerance: float = param(0.5, "A goal too close to obstacles is replaced by the nearest "
                                          "traversable cell within this distance, m (navfn's name)", lo=0.0, hi=10.0)
    start_escape_radius: float = param(0.4, "Cells within this distance of the start that are too close "
                                            "to obstacles are traversable (at the highest cost), so a robot "
                                            "grazing a wall can still plan out, m", lo=0.0, hi=5.0)

    def __post_init__(self):
        validate(self, "PlannerConfig")


@dataclass
class Plan:
    """The planner's answer. ``ok`` False: no path, ``reason`` says why (never an exception)."""
    ok: bool
    reason: str = ""
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))   # (K, 2) map frame, start -> goal
    cost: float = math.inf                   # potential at the start, cost-weighted metres
    length: float = math.inf                 # metres along the path
    goal: tuple[float, float] = (math.nan, math.nan)   # planning goal (moved within default_tolerance)
    potential: Optional[np.ndarray] = None   # (h, w) cost-weighted metres to the goal, inf unreachable
    path_distance: Optional[np.ndarray] = None   # (h, w) metres to the nearest path cell
    resolution: float = 0.0
    origin_x: float = 0.0
    origin_y: float = 0.0
    time_ms: float = 0.0

    def _cells(self, x, y):
        h, w = self.potential.shape
        col = np.floor((np.asarray(x, dtype=np.float64) - self.origin_x) / self.resolution).astype(np.int64)
        row = np.floor((np.asarray(y, dtype=np.float64) - self.origin_y) / self.resolution).astype(np.int64)
        inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
        return np.clip(row, 0, h - 1), np.clip(col, 0, w - 1), inside

    @functools.cached_property
    def path_distance_far(self) -> float:
        """Path distance of points outside the planned area: the largest within it."""
        return float(self.path_distance.max()) if self.path_distance.size else 0.0

    def distance_to_goal(self, x, y) -> np.ndarray:
        """Potential at map-frame points (vectorised): cost-weighted metres to the goal along the
        cheapest path; inf where unreachable or outside the planned area."""
        if self.potential is None:
            return np.full(np.shape(x), np.inf)
        if isinstance(x, float) and isinstance(y, float) and math.isfinite(x) and math.isfinite(y):
            # one point (the navigator's every cycle): the same cell without numpy's array overhead
            h, w = self.potential.shape
            col = math.floor((x - self.origin_x) / self.resolution)
            row = math.floor((y - self.origin_y) / self.resolution)
            inside = 0 <= row < h and 0 <= col < w
            return np.float64(self.potential[row, col]) if inside else np.float64(np.inf)
        r, c, inside = self._cells(x, y)
        return np.where(inside, self.potential[r, c], np.inf)

    def distance_to_path(self, x, y) -> np.ndarray:
        """Metres from map-frame points to the nearest cell of the path (vectorised)."""
        if self.path_distance is None:
            return np.full(np.shape(x), np.inf)
        r, c, inside = self._cells(x, y)
        far = self.path_distance_far
        return np.where(inside, self.path_distance[r, c], far)


def _search_window(costmap: Costmap, start, goal, k: int) -> tuple[int, int, int, int]:
    """Fine-cell window (r0, c0, r1, c1) worth planning in: the known cells' bounding box and the start
    and goal, grown by the costmap's unknown_margin; far unknown space only slows the search."""
    known = ~costmap.unknown
    res = costmap.resolution
    rows, cols = [], []
    if known.any():
        kr = np.flatnonzero(known.any(axis=1))
        kc = np.flatnonzero(known.any(axis=0))
        rows += [int(kr[0]), int(kr[-1])]
        cols += [int(kc[0]), int(kc[-1])]
    for x, y in (start, goal):
        rows.append(int((y - costmap.origin_y) // res))
        cols.append(int((x - costmap.origin_x) // res))
    m = int(math.ceil(costmap.config.unknown_margin / res))
    r0, r1 = max(0, min(rows) - m), min(costmap.height, max(rows) + m + 1)
    c0, c1 = max(0, min(cols) - m), min(costmap.width, max(cols) + m + 1)
    r0, c0 = r0 - r0 % k, c0 - c0 % k
    return r0, c0, r1, c1


def _pool_max(a: np.ndarray, k: int) -> np.ndarray:
    if k == 1:
        return a
    h, w = a.shape
    hp, wp = -(-h // k) * k, -(-w // k) * k
    if (hp, wp) != (h, w):
        pad = np.zeros((hp, wp), dtype=a.dtype)
        pad[:h, :w] = a
        a = pad
    # the max of the k x k strided views: numpy's max over two axes of a reshape is ~10x slower
    out = a[0::k, 0::k].copy()
    for i in range(k):
        for j in range(k):
            if i or j:
                np.maximum(out, a[i::k, j::k], out=out)
    return out


class GlobalPlanner:
    """Plans on a :class:`~offload_nav.nav.costmap.Costmap`; see the module docstring."""

    def __init__(self, config: PlannerConfig | None = None):
        if cost_to_go is None:
            raise ImportError("offload_nav._planner_core is not built: run `make setup` "
                              f"(import failed: {_CORE_ERROR})") from _CORE_ERROR
        self.config = config or PlannerConfig()

    def plan(self, costmap: Costmap, start: tuple[float, float], goal: tuple[float, float]) -> Plan:
        t0 = time.perf_counter()
        cfg = self.config
        sx, sy = float(start[0]), float(start[1])
        gx, gy = float(goal[0]), float(goal[1])
        if not all(math.isfinite(v) for v in (sx, sy, gx, gy)):
            return Plan(False, f"start {start} or goal {goal} is not finite")
        if not costmap.contains(sx, sy) or not costmap.contains(gx, gy):
            return Plan(False, "start or goal lies outside the costmap")
        if bool(costmap.lethal_at(gx, gy)):
            return Plan(False, f"goal ({gx:.2f}, {gy:.2f}) is inside an obstacle")
        k = cfg.downsample
        res = costmap.resolution * k
        r0, c0, r1, c1 = _search_window(costmap, (sx, sy), (gx, gy), k)
        cost = _pool_max(costmap.cost[r0:r1, c0:c1], k)
        ch, cw = cost.shape
        step = 1.0 + cfg.cost_factor * cost.astype(np.float64) / MAX_NON_OBSTACLE
        blocked = cost >= INSCRIBED
        ox, oy = costmap.origin_x + c0 * costmap.resolution, costmap.origin_y + r0 * costmap.resolution

        def cell(x, y):
            return (min(max(int((y - oy) // res), 0), ch - 1), min(max(int((x - ox) // res), 0), cw - 1))

        s_cell, g_cell = cell(sx, sy), cell(gx, gy)
        ys, xs = (np.arange(ch) + 0.5) * res + oy, (np.arange(cw) + 0.5) * res + ox
        # a robot grazing an obstacle may plan out through the too-close cells around it
        if cfg.start_escape_radius > 0.0:
            near = (xs[None, :] - sx) ** 2 + (ys[:, None] - sy) ** 2 <= cfg.start_escape_radius ** 2
            escape = near & blocked & (cost < LETHAL)
            blocked = blocked & ~escape
            step[escape] = 1.0 + cfg.cost_factor
        blocked[s_cell] = False
        step[s_cell] = min(step[s_cell], 1.0 + cfg.cost_factor)
        goal_xy = (gx, gy)
        if blocked[g_cell]:
            free = ~blocked
            if cfg.default_tolerance <= 0.0 or not free.any():
                return Plan(False, f"goal ({gx:.2f}, {gy:.2f}) is too close to obstacles", time_ms=_ms(t0))
            d2 = (xs[None, :] - gx) ** 2 + (ys[:, None] - gy) ** 2
            d2[~free] = np.inf
            idx = np.unravel_index(int(np.argmin(d2)), d2.shape)
            if d2[idx] > cfg.default_tolerance ** 2:
                return Plan(False, f"goal ({gx:.2f}, {gy:.2f}) is too close to obstacles (no traversable "
                                   f"cell within default_tolerance {cfg.default_tolerance:g} m)", time_ms=_ms(t0))
            g_cell = (int(idx[0]), int(idx[1]))
            goal_xy = (float(xs[g_cell[1]]), float(ys[g_cell[0]]))
        step[blocked] = BLOCKED
        potential = cost_to_go(step, g_cell[0], g_cell[1], BLOCKED)
        reach = float(costmap.config.circumscribed_radius) + res
        # a robot whose trajectory ends in a too-close cell (it may, when its footprint still clears the
        # obstacle) is then scored, not rejected, and drawn back out
        too_close = blocked & (cost < LETHAL)
        if too_close.any():
            extend_into(potential, too_close, int(math.ceil(reach / res)), 2.0 * (1.0 + cfg.cost_factor))
        potential *= res                      # cost-weighted cells -> cost-weighted metres
        base = dict(goal=goal_xy, potential=potential, resolution=res, origin_x=ox, origin_y=oy)
        if not math.isfinite(potential[s_cell]):
            return Plan(False, f"no path from ({sx:.2f}, {sy:.2f}) to ({gx:.2f}, {gy:.2f}): the goal is "
                               "cut off by obstacles", time_ms=_ms(t0), **base)
        rc = descend(potential, step, s_cell[0], s_cell[1], res)      # steepest descent to the goal
        if tuple(rc[-1]) != g_cell:
            return Plan(False, "descent did not reach the goal", time_ms=_ms(t0), **base)
        path = np.column_stack([xs[rc[:, 1]], ys[rc[:, 0]]])
        path[0] = (sx, sy)
        path[-1] = goal_xy
        mask = np.ones((ch, cw), dtype=np.uint8)
        mask[rc[:, 0], rc[:, 1]] = 0
        pdist = cv2.distanceTransform(mask, cv2.DIST_L2, cv2.DIST_MASK_PRECISE).astype(np.float32) * res
        length = float(np.hypot(*np.diff(path, axis=0).T).sum()) if len(path) > 1 else 0.0
        return Plan(True, "", path=path, cost=float(potential[s_cell]), length=length, path_distance=pdist,
                    time_ms=_ms(t0), **base)


def _ms(t0: float) -> float:
    return (time.perf_counter() - t0) * 1e3
