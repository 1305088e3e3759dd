"""The simulator core: lidar against analytic distances, kinematics, limits, collisions, reset."""
import math

import numpy as np
import pytest

from support.helpers import drive, exact_sim, wall_world
from offload_nav.core.params import ConfigError, from_mapping
from offload_nav.sim.jackal_sim import JackalSim, SimConfig


def beam(sim, angle):
    return int(np.argmin(np.abs(np.angle(np.exp(1j * (sim.lidar.angles - angle))))))


@pytest.fixture
def sim():
    s = exact_sim()
    yield s
    s.close()


def test_lidar_reads_wall_at_known_distance(sim):
    ranges = sim.scan()
    lx = sim.laser_pose()[0]
    expected = 3.0 - 0.05 - lx          # wall centre 3.0, half thickness 0.05, laser 0.12 ahead
    assert abs(ranges[beam(sim, 0.0)] - expected) < 0.02
    # an oblique beam at 30 degrees hits the same plane at expected / cos(30)
    assert abs(ranges[beam(sim, math.radians(30))] - expected / math.cos(math.radians(30))) < 0.02


def test_lidar_reads_cylinder_and_reports_no_return_as_inf(sim):
    ranges = sim.scan()
    lx = sim.laser_pose()[0]
    expected = 3.0 - math.sqrt(0.3 ** 2 - lx ** 2)   # beam x = lx meets the circle of radius 0.3 at (0, 3)
    left = beam(sim, math.pi / 2)
    assert abs(ranges[left] - expected) < 0.02
    assert np.isinf(ranges[beam(sim, -math.pi / 2)]) and ranges[beam(sim, -math.pi / 2)] > 0  # empty side


def test_lidar_geometry_and_noise():
    s = exact_sim(range_noise_std=0.05, beams=360)
    assert s.lidar.beams == 360 and len(s.scan()) == 360
    assert s.lidar.angle_min == pytest.approx(-math.pi)
    assert s.lidar.angle_increment == pytest.approx(2 * math.pi / 360)
    samples = np.array([s.scan()[beam(s, 0.0)] for _ in range(200)])
    assert 0.03 < samples.std() < 0.07
    s.close()


def test_lidar_dropout_gives_inf():
    s = exact_sim(dropout_prob=0.5)
    front = [s.scan()[beam(s, 0.0)] for _ in range(200)]
    inf_share = np.mean(np.isinf(front))
    assert 0.35 < inf_share < 0.65
    s.close()


def test_straight_drive_distance(sim):
    drive(sim, 0.5, 0.0, 2.0)
    assert abs(sim.x - 1.0) < 0.05 and abs(sim.y) < 1e-6
    assert sim.odometry.x == pytest.approx(sim.x)   # noise-free odometry equals the truth


def test_turn_in_place_angle():
    s = exact_sim()
    drive(s, 0.0, 0.5, 2.0)                         # 1.0 rad
    assert abs(s.yaw - 1.0) < 0.05
    assert math.hypot(s.x, s.y) < 1e-9
    s.close()


def test_velocity_and_acceleration_limits(sim):
    sim.command(5.0, 0.0)
    sim.step()
    assert sim.velocity[0] == pytest.approx(sim.config.acc_lim_x * sim.dt)
    drive(sim, 5.0, 0.0, 0.5)
    assert sim.velocity[0] == pytest.approx(2.0)
    sim.reset()
    drive(sim, 0.0, -50.0, 1.0)
    assert sim.velocity[1] == pytest.approx(-4.0)


def test_command_timeout_stops_robot(sim):
    sim.command(1.0, 0.0)
    for _ in range(10):
        sim.step()
    assert sim.velocity[0] > 0.5
    t_end = sim.time + 2.0
    timed_out = False
    while sim.time < t_end:
        timed_out |= sim.step().command_timed_out
    assert timed_out and sim.velocity == (0.0, 0.0)


def test_non_finite_commands_are_rejected(sim):
    assert sim.command(0.3, 0.0)
    assert not sim.command(float("nan"), 0.0)
    assert not sim.command(0.0, float("inf"))
    assert sim.target_v == 0.3
    for _ in range(5):
        sim.step()
    assert all(math.isfinite(v) for v in sim.pose)


def test_driving_into_wall_is_one_collision_and_robot_stays_outside(sim):
    drive(sim, 1.0, 0.0, 6.0)
    assert sim.collisions == 1
    assert sim.x + 0.254 <= 3.0 - 0.05 + 1e-6       # chassis front never passes the wall's face
    assert sim.x > 2.5                               # it did get to the wall
    drive(sim, -0.5, 0.0, 1.0)
    drive(sim, 0.5, 0.0, 3.0)
    assert sim.collisions == 2                       # backing off and hitting again counts again


def test_reset_returns_to_start_and_clears_state(sim):
    drive(sim, 1.0, 0.5, 3.0)
    t = sim.time
    sim.reset()
    assert sim.pose == (0.0, 0.0, 0.0)
    assert sim.velocity == (0.0, 0.0) and sim.collisions == 0
    assert (sim.odometry.x, sim.odometry.y, sim.odometry.yaw) == (0.0, 0.0, 0.0)
    assert sim.time == t                             # time never goes back
    sim.reset((1.0, -1.0, 0.5))
    assert sim.pose == (1.0, -1.0, 0.5)
    with pytest.raises(ValueError, match="inside an obstacle"):
        sim.reset((3.0, 0.0, 0.0))


def test_seeded_noise_is_deterministic():
    def run():
        s = JackalSim(wall_world(), SimConfig(seed=7))
        drive(s, 1.0, 0.3, 2.0)
        out = (s.odometry.x, s.odometry.yaw, s.scan().copy())
        s.close()
        return out
    a, b = run(), run()
    assert a[0] == b[0] and a[1] == b[1] and np.array_equal(a[2], b[2])


def test_odometry_drifts_with_noise():
    s = JackalSim(wall_world(), SimConfig(seed=3, odom_noise_linear=0.05, odom_noise_angular=0.05))
    drive(s, 1.0, 0.2, 2.0)
    err = math.hypot(s.odometry.x - s.x, s.odometry.y - s.y)   # start pose is (0, 0, 0) in both frames
    assert 0.0 < err < 0.3
    s.close()


def test_scans_come_at_scan_rate(sim):
    n_scans = sum(sim.step().scan is not None for _ in range(100))   # 2 s at 50 Hz
    assert n_scans == 20


def test_bad_params_are_rejected_with_their_name():
    with pytest.raises(ConfigError, match="'beams'"):
        from_mapping(SimConfig, {"beams": 2}, "test")
    with pytest.raises(ConfigError, match="'max_vel_x'.*expected a number"):
        from_mapping(SimConfig, {"max_vel_x": "fast"}, "test")
    with pytest.raises(ConfigError, match="unknown parameter"):
        from_mapping(SimConfig, {"max_speed": 1.0}, "test")
    with pytest.raises(ConfigError, match="range_noise_std"):
        SimConfig(range_noise_std=-1.0)


SHIPPED_WORLDS = ("dead_end.yaml", "office.yaml", "cylinders.yaml", "open_room.yaml", "sdf_example.sdf")


@pytest.mark.parametrize("name", SHIPPED_WORLDS)
def test_where_the_clearance_skips_pybullet_the_chassis_touches_nothing(name):
    """JackalSim skips pybullet's contact query where BulletWorld.surely_clear holds: there, at any
    yaw, the chassis must be clear of the world by more than pybullet's contact distance."""
    from offload_nav.core.paths import resolve
    from offload_nav.world import load_world
    sim = JackalSim(load_world(resolve(name, "worlds")), SimConfig())
    b = sim.bullet
    rng = np.random.default_rng(5)
    h, w = b.clearance.distance.shape
    skipped = 0
    for _ in range(1500):
        x = b.clearance.x0 + rng.uniform(0, w * b.clearance.cell)
        y = b.clearance.y0 + rng.uniform(0, h * b.clearance.cell)
        if b.surely_clear(x, y):
            skipped += 1
            for yaw in rng.uniform(-math.pi, math.pi, 4):
                assert not b.near_world(x, y, yaw, 0.05), (name, x, y, yaw)
    assert skipped > 300          # open space is skipped (the bound is not uselessly loose)
    assert not b.surely_clear(*sim.world.start[:2]) or b.robot_contact(*sim.world.start) is None
    sim.close()


def test_skipping_clear_contact_queries_changes_no_step():
    """The same drive, with the clearance skip and with pybullet asked at every step (wall hits,
    scrapes and turns in place included): the same poses, collisions and scans."""
    from offload_nav.core.paths import resolve
    from offload_nav.world import load_world
    runs = []
    for skip in (True, False):
        sim = JackalSim(load_world(resolve("dead_end.yaml", "worlds")), SimConfig(seed=4))
        if not skip:
            sim.bullet.surely_clear = lambda x, y: False
        rng = np.random.default_rng(9)
        poses, scans = [], []
        for k in range(60):      # down the corridor into its back wall, then wandering about
            v, w = (2.0, 0.0) if k < 8 else (float(rng.uniform(-0.5, 2.0)), float(rng.uniform(-1.5, 1.5)))
            sim.command(v, w)
            for _ in range(10):
                res = sim.step()
                poses.append((sim.x, sim.y, sim.yaw, sim.collisions, sim.in_contact))
                if res.scan is not None:
                    scans.append(res.scan)
        runs.append((poses, np.array(scans)))
        sim.close()
    assert runs[0][0] == runs[1][0]
    assert max(p[3] for p in runs[0][0]) > 0          # the drive hit something
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
