"""The true occupancy grid of a world (offload_nav.world.raster) against the simulator's own geometry:
beams cast on the grid and the lidar's true ranges (SliceCaster on the pybullet mesh) see the same
surfaces, on every shipped world, SDF included."""
import math

import numpy as np
import pytest

from offload_nav.core.geometry import rpy_to_quat
from offload_nav.core.paths import resolve
from offload_nav.sim.jackal_sim import JackalSim, SimConfig
from offload_nav.world import load_world
from offload_nav.world.model import Box, Cylinder, Sphere, World
from offload_nav.world.raster import OCCUPIED, robot_band, true_grid
from support.lidar_raster import check_against_lidar

_FILES = list(resolve("worlds").iterdir())
WORLD_FILES = sorted(p.name for p in _FILES if p.suffix == ".sdf" or
                     (p.suffix == ".yaml" and not p.with_suffix(".sdf").exists()))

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
