"""Small worlds, noise-free simulators and ground-truth maps for the unit tests."""
import math

import numpy as np

from offload_nav.core.geometry import planar_yaw
from offload_nav.core.grid import Grid
from offload_nav.sim.jackal_sim import JackalSim, SimConfig
from offload_nav.world.model import Box, Cylinder, Sphere, World, footprint_contains, obstacle_extent_2d

EXACT = dict(range_noise_std=0.0, dropout_prob=0.0, odom_noise_linear=0.0, odom_noise_angular=0.0,
             odom_yaw_drift=0.0)


def wall_world(wall_x: float = 3.0, thickness: float = 0.1) -> World:
    """A 10 m wall across the x axis at wall_x (its near face at wall_x - thickness/2), a post at (0, 3)."""
    return World(name="wall", bounds=(-5.0, -5.0, 5.0, 5.0),
                 obstacles=(Box((wall_x, 0.0, 0.5), (thickness, 10.0, 1.0)), Cylinder((0.0, 3.0, 0.5), 0.3, 1.0)),
                 start=(0.0, 0.0, 0.0), goal=(2.0, 0.0))


def exact_sim(world: World | None = None, **overrides) -> JackalSim:
    return JackalSim(world or wall_world(), SimConfig(**{**EXACT, **overrides}))


def drive(sim: JackalSim, v: float, w: float, seconds: float) -> None:
    end = sim.time + seconds - 1e-9
    while sim.time < end:
        sim.command(v, w)
        sim.step()


# --- maps built from a world's obstacles (ground-truth maps for the planner tests) --------------------

def world_grid(world: World, resolution: float = 0.05, map_frame: bool = True,
               unknown_outside: bool = False) -> Grid:
    """An occupancy grid of a world's obstacles (100 occupied, 0 free) covering its bounds.

    With ``map_frame`` the grid is in the robot's ``map`` frame (SLAM's: the world's start pose is its
    origin), otherwise in the ``world`` frame; a rotated start makes the map-frame grid cover the
    rotated bounds. ``unknown_outside`` marks cells outside the world's bounds -1 instead of 0."""
    xmin, ymin, xmax, ymax = world.bounds
    pad = 0.5
    sx, sy, syaw = world.start if map_frame else (0.0, 0.0, 0.0)
    cs, sn = math.cos(syaw), math.sin(syaw)
    # world corners in the output frame
    corners = [((wx - sx) * cs + (wy - sy) * sn, -(wx - sx) * sn + (wy - sy) * cs)
               for wx in (xmin - pad, xmax + pad) for wy in (ymin - pad, ymax + pad)]
    gx0, gy0 = min(p[0] for p in corners), min(p[1] for p in corners)
    gx1, gy1 = max(p[0] for p in corners), max(p[1] for p in corners)
    grid = Grid.empty(resolution, gx0, gy0, gx1, gy1)
    xs, ys = grid.cell_centers()
    X, Y = np.meshgrid(xs, ys)
    WX = sx + cs * X - sn * Y      # cell centres in the world frame
    WY = sy + sn * X + cs * Y
    occ = np.zeros(X.shape, dtype=bool)
    for ob in world.obstacles:
        if ob.center[2] - _half_height(ob) > 0.5 or ob.center[2] + _half_height(ob) < 0.05:
            continue        # not in the lidar / chassis band
        occ |= _footprint_mask(ob, WX, WY, resolution)
    data = np.zeros(X.shape, dtype=np.int8)
    if unknown_outside:
        outside = (WX < xmin) | (WX > xmax) | (WY < ymin) | (WY > ymax)
        data[outside] = -1
    data[occ] = 100
    return Grid(data, resolution, grid.origin_x, grid.origin_y)


def _half_height(ob) -> float:
    if isinstance(ob, Box):
        return 0.5 * ob.size[2]
    if isinstance(ob, Cylinder):
        return 0.5 * ob.length
    return ob.radius


def _footprint_mask(ob, WX: np.ndarray, WY: np.ndarray, res: float) -> np.ndarray:
    """Cells whose centre lies in the obstacle's footprint grown by half a cell (thin walls stay)."""
    g = 0.5 * res
    if isinstance(ob, Sphere):
        return np.hypot(WX - ob.center[0], WY - ob.center[1]) <= ob.radius + g
    yaw = planar_yaw(ob.orientation)
    if yaw is not None:
        if isinstance(ob, Cylinder):
            return np.hypot(WX - ob.center[0], WY - ob.center[1]) <= ob.radius + g
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = WX - ob.center[0], WY - ob.center[1]
        u, v = c * dx + s * dy, -s * dx + c * dy
        return (np.abs(u) <= 0.5 * ob.size[0] + g) & (np.abs(v) <= 0.5 * ob.size[1] + g)
    # tilted primitive: exact test on the cells of its bounding box
    x0, y0, x1, y1 = obstacle_extent_2d(ob)
    box = (WX >= x0 - g) & (WX <= x1 + g) & (WY >= y0 - g) & (WY <= y1 + g)
    out = np.zeros(WX.shape, dtype=bool)
    for r, cc in zip(*np.nonzero(box)):
        out[r, cc] = footprint_contains(ob, float(WX[r, cc]), float(WY[r, cc]))
    return out
