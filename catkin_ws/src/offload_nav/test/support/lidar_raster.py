"""A world's true grid against the simulator's lidar: beams cast on the grid and SliceCaster's true
ranges see the same surfaces (used by the raster and the world generator tests)."""
import math

import cv2
import numpy as np

from offload_nav.sim.jackal_sim import JackalSim, SimConfig
from offload_nav.world.model import footprint_contains
from offload_nav.world.raster import OCCUPIED, true_grid

RANGE = 12.0


def grid_ranges(grid, x, y, angles, range_max):
    """Distance along each beam to the first occupied cell, sampled every quarter cell (inf: none)."""
    step = grid.resolution / 4.0
    t = np.arange(step, range_max, step)
    r, c = grid.world_to_cell(x + np.cos(angles)[:, None] * t, y + np.sin(angles)[:, None] * t)
    inside = grid.contains_cell(r, c)
    occ = np.zeros(r.shape, dtype=bool)
    occ[inside] = grid.data[r[inside], c[inside]] == OCCUPIED
    return np.where(occ.any(axis=1), t[occ.argmax(axis=1)], np.inf)


def distance_to_segments(points, segments):
    a, ab = segments[:, :2], segments[:, 2:] - segments[:, :2]
    t = np.clip(((points[:, None, :] - a) * ab).sum(2) / np.maximum((ab ** 2).sum(1), 1e-18), 0.0, 1.0)
    return np.hypot(*(points[:, None, :] - a - t[..., None] * ab).transpose(2, 0, 1)).min(axis=1)


def check_against_lidar(world, poses=20, seed=1):
    """Beams from random free poses: every true hit has an occupied cell within one cell, every hit on
    the grid lies within 1.5 cells of the mesh's cross-section, and most ranges agree within 2 cells
    (the rest graze a surface the grid, covering whole cells, holds up to a cell wider)."""
    grid = true_grid(world)
    res = grid.resolution
    near = cv2.dilate((grid.data == OCCUPIED).astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    sim = JackalSim(world, SimConfig(range_noise_std=0.0, lidar_caster="planar"))
    try:
        segments, z = sim.lidar.caster.segments, sim.laser_offset[2]
        rng = np.random.default_rng(seed)
        x0, y0, x1, y1 = world.bounds
        agree, hits, done = [], 0, 0
        while done < poses:
            x, y, yaw = rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(-math.pi, math.pi)
            # a pose inside a solid touches no triangle of the mesh: footprint_contains rules it out
            if sim.bullet.robot_contact(x, y, yaw) is not None or any(footprint_contains(o, x, y)
                                                                       for o in world.obstacles):
                continue
            done += 1
            a = sim.lidar.angles + yaw
            exact = sim.lidar.caster.distances(x, y, z, a, RANGE)
            raster = grid_ranges(grid, x, y, a, RANGE)
            h = np.isfinite(exact)
            r, c = grid.world_to_cell(x + exact[h] * np.cos(a[h]), y + exact[h] * np.sin(a[h]))
            assert near[r, c].all(), (world.name, x, y, "a true hit with no occupied cell near it")
            g = np.isfinite(raster)
            pts = np.column_stack([x + raster[g] * np.cos(a[g]), y + raster[g] * np.sin(a[g])])
            if len(pts):
                worst = distance_to_segments(pts, segments).max()
                assert worst <= 1.5 * res, (world.name, x, y, f"a grid hit {worst:.3f} m from any surface")
            agree.append(np.abs(np.fmin(exact, RANGE) - np.fmin(raster, RANGE)) <= 2 * res)
            hits += int(h.sum())
        assert hits > 0
        return float(np.concatenate(agree).mean())
    finally:
        sim.close()
