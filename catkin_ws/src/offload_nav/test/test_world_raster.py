"""The true occupancy grid of a world (offload_nav.world.raster) against the simulator's own geometry:
beams cast on the grid and the lidar's true ranges (SliceCaster on the pybullet mesh) see the same
surfaces, on every shipped world, SDF included."""
import math

import cv2
import numpy as np
import pytest

from offload_nav.core.geometry import rpy_to_quat
from offload_nav.core.paths import resolve
from offload_nav.sim.jackal_sim import JackalSim, SimConfig
from offload_nav.world import load_world
from offload_nav.world.model import Box, Cylinder, Sphere, World, footprint_contains
from offload_nav.world.raster import OCCUPIED, robot_band, true_grid

_FILES = list(resolve("worlds").iterdir())
WORLD_FILES = sorted(p.name for p in _FILES if p.suffix == ".sdf" or
                     (p.suffix == ".yaml" and not p.with_suffix(".sdf").exists()))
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


@pytest.mark.parametrize("world_file", WORLD_FILES)
def test_the_true_grid_holds_the_surfaces_the_lidar_sees_on_every_shipped_world(world_file):
    assert check_against_lidar(load_world(resolve(world_file, "worlds"))) >= 0.9


def test_the_height_band_is_the_chassis_up_to_the_lidar_plane():
    lo, hi = robot_band()
    sim = JackalSim(load_world(resolve("open_room.yaml", "worlds")), SimConfig())
    try:
        assert hi == pytest.approx(sim.laser_offset[2])
    finally:
        sim.close()
    assert lo == pytest.approx(0.05) and lo < hi


def _world(*obstacles):
    return World(name="t", bounds=(0.0, 0.0, 4.0, 4.0), obstacles=obstacles, start=(0.5, 0.5, 0.0),
                 goal=(3.5, 3.5))


def test_only_obstacles_in_the_height_band_are_rasterised():
    lo, hi = robot_band()
    above = Box((1.0, 1.0, hi + 0.3), (0.5, 0.5, 0.5))        # bottom above the lidar plane
    below = Box((3.0, 1.0, 0.02), (0.5, 0.5, 0.04))           # a mat under the chassis
    step = Box((1.0, 3.0, lo + 0.05), (0.5, 0.5, 0.2))        # reaches into the band
    ball = Sphere((3.0, 3.0, hi + 0.35), 0.3)                 # its bottom above the band
    g = true_grid(_world(above, below, step, ball))
    occ = g.data == OCCUPIED
    r, c = g.world_to_cell(np.array([1.0, 3.0, 1.0, 3.0]), np.array([1.0, 1.0, 3.0, 3.0]))
    assert occ[r, c].tolist() == [False, False, True, False]
    assert occ.sum() == pytest.approx(100, rel=0.25)           # the step's 0.5 x 0.5 m: 10 x 10 cells


def test_a_tilted_box_is_cut_to_the_band_and_outside_the_bounds_is_unknown():
    # a 2 m plank leaning at 45 degrees about y: inside the band only the part near its foot is hit
    lo, hi = robot_band()
    plank = Box((2.0, 2.0, 0.0), (2.0, 0.4, 0.05), rpy_to_quat(0.0, -math.pi / 4, 0.0))
    g = true_grid(_world(plank))
    cols = np.flatnonzero((g.data == OCCUPIED).any(axis=0))
    xs = g.origin_x + (cols + 0.5) * g.resolution
    # the plank's mid-plane is at height (x - 2); the band [lo, hi] spans x 2+lo .. 2+hi, widened by
    # its half-thickness over cos 45
    slack = 0.025 * math.sqrt(2) + g.resolution
    assert xs.min() >= 2.0 + lo - slack and xs.max() <= 2.0 + hi + slack
    assert g.data[0, 0] == -1 and g.data[g.world_to_cell(0.5, 0.5)] == 0
    assert true_grid(_world(plank), outside=0).data[0, 0] == 0


def test_a_wall_thinner_than_a_cell_stays_closed():
    wall = Box((2.013, 2.0, 0.5), (0.01, 3.0, 1.0))
    g = true_grid(_world(wall, Cylinder((1.0, 1.0, 0.5), 0.2, 1.0)))
    rows = g.world_to_cell(2.0, np.linspace(0.7, 3.3, 40))[0]
    assert all((g.data[r] == OCCUPIED).any() for r in rows)
    with pytest.raises(ValueError, match="resolution"):
        true_grid(_world(wall), resolution=0.0)
