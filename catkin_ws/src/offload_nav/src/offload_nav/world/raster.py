"""The true occupancy grid of a world: its obstacles' cross-sections the robot can hit, rasterised.

A cell is occupied (100) when an obstacle's solid, cut to the robot's height band, covers one of the
cell's sample points (``samples`` x ``samples`` per cell, so a wall thinner than a cell still marks
its cells); free (0) otherwise. Cells whose centre lies outside the world's bounds and which no
obstacle covers are ``outside`` (default -1, unknown: the world file says nothing there). YAML worlds
carry their boundary walls as obstacles (the loader adds them just outside the bounds), so the grid
reaches ``margin`` beyond the bounds to hold them; SDF worlds have no walls but the ones they model.

The height band runs from the bottom of the chassis' collision box to the lidar's scan plane (both
read from the robot's URDF): an obstacle counts if the chassis can hit it or the lidar sees it, which
is what a SLAM map of the world can show. The grid is in the ``world`` frame (not the robot's ``map``
frame, whose origin is the start pose), its origin on a multiple of the resolution.
"""
from __future__ import annotations

import functools
import math
import os
from typing import Optional

import defusedxml.ElementTree as DET
import numpy as np

from offload_nav.core.geometry import quat_to_matrix
from offload_nav.core.grid import UNKNOWN, Grid
from offload_nav.core.paths import resolve
from offload_nav.world.model import Box, Cylinder, Obstacle, Sphere, World, obstacle_extent_2d

OCCUPIED = 100
FREE = 0
DEFAULT_URDF = "urdf/jackal.urdf"
DEFAULT_MARGIN = 0.25
"""Metres of grid beyond the bounds: the YAML loader's 0.1 m boundary walls and a few cells around them."""


@functools.lru_cache(maxsize=4)
def robot_band(urdf: str = DEFAULT_URDF) -> tuple[float, float]:
    """(z_low, z_high), m: the bottom of base_link's collision boxes to the higher of their top and the
    lidar's scan plane (the origin of the joint whose child is the ``laser`` link)."""
    path = resolve(urdf)
    root = DET.parse(os.fspath(path)).getroot()
    lows, highs = [], []
    for link in root.findall("link"):
        if link.get("name") != "base_link":
            continue
        for col in link.findall("collision"):
            box = col.find("geometry/box")
            if box is None:
                continue
            origin = col.find("origin")
            z = float((origin.get("xyz") if origin is not None else "0 0 0").split()[2])
            half = float(box.get("size").split()[2]) / 2.0
            lows.append(z - half)
            highs.append(z + half)
    for joint in root.findall("joint"):
        child, origin = joint.find("child"), joint.find("origin")
        if child is not None and child.get("link") == "laser" and origin is not None:
            highs.append(float(origin.get("xyz").split()[2]))
    if not lows:
        raise ValueError(f"{path}: base_link has no collision box to take the robot's height band from")
    return min(lows), max(highs)


def true_grid(world: World, resolution: float = 0.05, band: Optional[tuple[float, float]] = None,
              margin: float = DEFAULT_MARGIN, outside: int = UNKNOWN, samples: int = 3) -> Grid:
    """The world's occupancy grid (see the module docstring); ``band`` defaults to :func:`robot_band`."""
    if not (math.isfinite(resolution) and resolution > 0):
        raise ValueError(f"true_grid: resolution must be > 0, got {resolution}")
    if samples < 1:
        raise ValueError(f"true_grid: samples must be >= 1, got {samples}")
    if not (outside == UNKNOWN or 0 <= outside <= 100):
        raise ValueError(f"true_grid: outside must be -1 or 0..100, got {outside}")
    z0, z1 = band if band is not None else robot_band()
    if not z0 <= z1:
        raise ValueError(f"true_grid: band needs low <= high, got {band}")
    xmin, ymin, xmax, ymax = world.bounds
    ox = math.floor((xmin - margin) / resolution) * resolution
    oy = math.floor((ymin - margin) / resolution) * resolution
    grid = Grid.empty(resolution, ox, oy, xmax + margin, ymax + margin)
    occ = np.zeros((grid.height, grid.width), dtype=bool)
    offsets = (np.arange(samples) + 0.5) / samples * resolution
    for ob in world.obstacles:
        ex0, ey0, ex1, ey1 = obstacle_extent_2d(ob)
        c0 = max(0, int(math.floor((ex0 - ox) / resolution)))
        r0 = max(0, int(math.floor((ey0 - oy) / resolution)))
        c1 = min(grid.width, int(math.floor((ex1 - ox) / resolution)) + 1)
        r1 = min(grid.height, int(math.floor((ey1 - oy) / resolution)) + 1)
        if c0 >= c1 or r0 >= r1:
            continue
        xs = ox + np.arange(c0, c1)[:, None] * resolution + offsets[None, :]      # (cols, samples)
        ys = oy + np.arange(r0, r1)[:, None] * resolution + offsets[None, :]      # (rows, samples)
        X = xs.reshape(-1)[None, :]
        Y = ys.reshape(-1)[:, None]
        hit = _covers(ob, X, Y, z0, z1)                  # (rows*samples, cols*samples)
        hit = hit.reshape(r1 - r0, samples, c1 - c0, samples).any(axis=(1, 3))
        occ[r0:r1, c0:c1] |= hit
    data = np.full(occ.shape, FREE, dtype=np.int8)
    cx, cy = grid.cell_centers()
    out = (cx[None, :] < xmin) | (cx[None, :] > xmax) | (cy[:, None] < ymin) | (cy[:, None] > ymax)
    data[out] = outside
    data[occ] = OCCUPIED
    return Grid(data, resolution, grid.origin_x, grid.origin_y)


def _covers(ob: Obstacle, X: np.ndarray, Y: np.ndarray, z0: float, z1: float) -> np.ndarray:
    """Whether the vertical line through each (X, Y) meets the solid between heights z0 and z1
    (broadcast arrays; exact for any orientation, as :func:`~offload_nav.world.model.footprint_contains`)."""
    if isinstance(ob, Sphere):
        rho2 = (X - ob.center[0]) ** 2 + (Y - ob.center[1]) ** 2
        half = np.sqrt(np.maximum(ob.radius ** 2 - rho2, 0.0))
        return (rho2 <= ob.radius ** 2) & (ob.center[2] - half <= z1) & (ob.center[2] + half >= z0)
    r = quat_to_matrix(ob.orientation)
    rel = (X - ob.center[0], Y - ob.center[1], -ob.center[2])
    # the line is p + z * d in the obstacle's frame, z the world height: p = R^T rel, d = R^T e_z
    p = [r[0][j] * rel[0] + r[1][j] * rel[1] + r[2][j] * rel[2] for j in range(3)]
    d = (r[2][0], r[2][1], r[2][2])
    lo = np.full(np.broadcast(X, Y).shape, float(z0))
    hi = np.full(lo.shape, float(z1))
    if isinstance(ob, Box):
        for j in range(3):
            lo, hi = _slab(p[j], d[j], ob.size[j] / 2.0, lo, hi)
    elif isinstance(ob, Cylinder):
        lo, hi = _slab(p[2], d[2], ob.length / 2.0, lo, hi)
        lo, hi = _radial(p, d, ob.radius, lo, hi)
    else:  # the loaders only produce the three kinds
        raise TypeError(f"unknown obstacle type {type(ob).__name__}")
    return lo <= hi


def _slab(p: np.ndarray, d: float, half: float, lo: np.ndarray, hi: np.ndarray):
    """(lo, hi) narrowed to the heights where p + z*d lies in [-half, half]."""
    if abs(d) < 1e-12:
        inside = np.abs(p) <= half
        return np.where(inside, lo, np.inf), hi
    a, b = (-half - p) / d, (half - p) / d
    return np.maximum(lo, np.minimum(a, b)), np.minimum(hi, np.maximum(a, b))


def _radial(p, d, radius: float, lo: np.ndarray, hi: np.ndarray):
    """(lo, hi) narrowed to the heights where p + z*d lies within ``radius`` of the local z axis."""
    a = d[0] ** 2 + d[1] ** 2
    c = p[0] ** 2 + p[1] ** 2 - radius ** 2
    if a < 1e-12:
        return np.where(c <= 0, lo, np.inf), hi
    b = 2 * (p[0] * d[0] + p[1] * d[1])
    disc = b * b - 4 * a * c
    s = np.sqrt(np.maximum(disc, 0.0))
    t0, t1 = (-b - s) / (2 * a), (-b + s) / (2 * a)
    lo = np.where(disc >= 0, np.maximum(lo, t0), np.inf)
    return lo, np.minimum(hi, t1)


def grid_in_frame(grid: Grid, frame: tuple[float, float, float], samples: int = 3) -> Grid:
    """``grid`` (world frame) seen from ``frame``, the pose (x, y, yaw) in the world of the frame's
    origin: the robot's ``map`` frame is the start pose. A frame without yaw only moves the origin
    (the cells are the same). A turned one is resampled: each new cell takes the world cells under its
    ``samples`` x ``samples`` points, occupied if any is (so thin walls stay closed), unknown if all
    are, free otherwise."""
    fx, fy, fyaw = (float(v) for v in frame)
    if fyaw == 0.0:
        return Grid(grid.data.copy(), grid.resolution, grid.origin_x - fx, grid.origin_y - fy)
    res = grid.resolution
    c, s = math.cos(fyaw), math.sin(fyaw)
    x0, y0, x1, y1 = grid.origin_x, grid.origin_y, grid.origin_x + grid.width * res, grid.origin_y + grid.height * res
    corners = np.array([[x0, y0], [x1, y0], [x0, y1], [x1, y1]]) - (fx, fy)
    local = corners @ np.array([[c, -s], [s, c]])          # world offsets into the frame: R(-yaw) p
    lo, hi = local.min(axis=0), local.max(axis=0)
    out = Grid.empty(res, math.floor(lo[0] / res) * res, math.floor(lo[1] / res) * res, hi[0], hi[1])
    offsets = (np.arange(samples) + 0.5) / samples * res
    mx = out.origin_x + np.arange(out.width)[:, None] * res + offsets[None, :]       # (cols, samples)
    my = out.origin_y + np.arange(out.height)[:, None] * res + offsets[None, :]      # (rows, samples)
    X, Y = mx.reshape(-1)[None, :], my.reshape(-1)[:, None]
    wx, wy = fx + c * X - s * Y, fy + s * X + c * Y
    col = np.floor((wx - grid.origin_x) / res).astype(np.int64)
    row = np.floor((wy - grid.origin_y) / res).astype(np.int64)
    inside = (col >= 0) & (col < grid.width) & (row >= 0) & (row < grid.height)
    value = np.where(inside, grid.data[np.clip(row, 0, grid.height - 1), np.clip(col, 0, grid.width - 1)],
                     UNKNOWN).astype(np.int16)
    value = value.reshape(out.height, samples, out.width, samples)
    occupied = (value > 0).any(axis=(1, 3))
    unknown = (value < 0).all(axis=(1, 3))
    data = np.full((out.height, out.width), FREE, dtype=np.int8)
    data[unknown] = UNKNOWN
    data[occupied] = OCCUPIED
    return Grid(data, res, out.origin_x, out.origin_y)
