"""The planar lidar's two ray casters: the 2D slice caster (C++, the default) and pybullet's 3D
rayTestBatch agree within 1 cm on every shipped world, and the slice is the mesh's cross-section."""
import math

import numpy as np
import pytest

from offload_nav.core.paths import resolve
from offload_nav.sim.jackal_sim import JackalSim, SimConfig
from offload_nav.sim.lidar import BulletCaster, SliceCaster, slice_mesh
from offload_nav.world import load_world

_FILES = list(resolve("worlds").iterdir())
# every world: the YAML ones and the SDF ones (an SDF world's .yaml beside it is its sidecar, not a world)
WORLD_FILES = sorted(p.name for p in _FILES if p.suffix == ".sdf" or
                     (p.suffix == ".yaml" and not p.with_suffix(".sdf").exists()))


@pytest.mark.parametrize("world_file", WORLD_FILES)
def test_slice_and_bullet_casters_agree_within_1cm_on_every_world(world_file):
    world = load_world(resolve(world_file, "worlds"))
    sim = JackalSim(world, SimConfig(range_noise_std=0.0, lidar_caster="planar"))
    try:
        bullet = BulletCaster(sim.bullet.client)
        rng = np.random.default_rng(7)
        x0, y0, x1, y1 = world.bounds
        poses = [sim.laser_pose()]
        while len(poses) < 30:
            x, y, yaw = rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(-math.pi, math.pi)
            if sim.bullet.robot_contact(x, y, yaw) is None:
                sim.bullet.place_robot(x, y, yaw)
                poses.append((x, y, sim.laser_offset[2], yaw))
        corners = sim.lidar.caster.segments.reshape(-1, 2)
        hits = grazes = 0
        for x, y, z, yaw in poses:
            a = sim.lidar.angles + yaw
            planar = sim.lidar.caster.distances(x, y, z, a, sim.lidar.range_max)
            ref = bullet.distances(x, y, z, a, sim.lidar.range_max)
            both = np.isfinite(planar) & np.isfinite(ref)
            with np.errstate(invalid="ignore"):
                apart = np.abs(np.fmin(planar, sim.lidar.range_max) - np.fmin(ref, sim.lidar.range_max)) > 0.01
            for k in np.flatnonzero(apart):
                # Bullet grows every triangle's edges by a tolerance that scales with its size, so a
                # beam passing just beside an obstacle's corner can hit in 3D and miss in 2D: allowed
                # when the 3D hit lies within 1 cm of a corner of the 2D outline
                d = min(planar[k], ref[k])
                hit = np.array([x + d * math.cos(a[k]), y + d * math.sin(a[k])])
                assert np.min(np.hypot(*(corners - hit).T)) <= 0.01, (world_file, x, y, k, planar[k], ref[k])
                grazes += 1
            hits += int(both.sum())
        assert hits > 0
        assert grazes <= 0.002 * len(poses) * sim.lidar.beams, grazes
    finally:
        sim.close()


def test_the_simulator_uses_the_caster_it_is_configured_with():
    world = load_world(resolve("dead_end.yaml", "worlds"))
    for name, kind in (("planar", SliceCaster), ("bullet", BulletCaster)):
        sim = JackalSim(world, SimConfig(lidar_caster=name, seed=3))
        try:
            assert isinstance(sim.lidar.caster, kind)
            assert sim.scan().shape == (sim.lidar.beams,)
        finally:
            sim.close()


def test_slicing_a_unit_cube_gives_its_square_outline():
    # a cube [0, 1]^3 as 12 triangles
    v = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], dtype=float)
    faces = [(0, 1, 3), (0, 3, 2), (4, 7, 5), (4, 6, 7), (0, 5, 1), (0, 4, 5),
             (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    seg = slice_mesh(v, np.array(faces).ravel(), 0.5)
    assert len(seg) == 8                     # two triangles per side face
    ends = seg.reshape(-1, 2)
    assert np.all((np.isclose(ends, 0.0) | np.isclose(ends, 1.0)).any(axis=1))
    total = np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]).sum()
    assert total == pytest.approx(4.0)       # the square's perimeter
    assert len(slice_mesh(v, np.array(faces).ravel(), 1.5)) == 0   # above the cube: nothing
    caster = SliceCaster(v, np.array(faces).ravel(), 0.5)
    d = caster.distances(-2.0, 0.5, 0.5, np.array([0.0, math.pi, math.pi / 2]), 12.0)
    assert d[0] == pytest.approx(2.0) and math.isinf(d[1]) and math.isinf(d[2])
    inside = caster.distances(0.5, 0.5, 0.5, np.array([0.0]), 12.0)  # from inside: the far wall
    assert inside[0] == pytest.approx(0.5)
    with pytest.raises(ValueError, match="z = 0.5"):
        caster.distances(0.0, 0.0, 0.7, np.array([0.0]), 12.0)


@pytest.mark.parametrize("noise_std,dropout", [(0.0, 0.0), (0.02, 0.0), (0.0, 0.1), (0.3, 0.25)])
def test_readings_of_the_core_equal_the_numpy_steps_bit_for_bit(noise_std, dropout):
    """PlanarLidar.cast's one C++ pass gives the numpy steps' readings: misses, returns at and around
    range_max and range_min, noise that pushes a return past either, dropped-out beams."""
    from offload_nav._sim_core import lidar_readings
    from offload_nav.sim.lidar import PlanarLidar
    rng = np.random.default_rng(3)
    lidar = PlanarLidar(None, 720, 0.15, 12.0, noise_std, dropout, rng)
    for _ in range(20):
        d = rng.uniform(0.0, 14.0, 720)
        d[rng.random(720) < 0.2] = np.inf
        d[:6] = (12.0, np.nextafter(12.0, 0.0), 0.15, np.nextafter(0.15, 0.0), 0.0, np.inf)
        noise = rng.normal(0.0, noise_std, 720) if noise_std > 0 else None
        draw = rng.random(720) if dropout > 0 else None
        got = lidar_readings(d, noise, draw, dropout, 0.15, 12.0)
        want = lidar.readings_numpy(d, noise, draw)
        assert got.dtype == np.float32 and want.dtype == np.float32
        np.testing.assert_array_equal(got, want)
        assert np.isposinf(got[d >= 12.0]).all()
        if noise is None and draw is None:
            assert np.isneginf(got[d < 0.15]).all()
    with pytest.raises(ValueError, match="noise must be 1-D"):
        lidar_readings(np.zeros(4), np.zeros(3), None, 0.0, 0.15, 12.0)
