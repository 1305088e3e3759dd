"""Memory under load, short versions of bench/memory.py (< 60 s together).

RSS is read from /proc after malloc_trim, so freed heap pages do not count. The bounds leave room for
allocator noise; a leak of a scan or a map per step would exceed them by far (a 1440-beam scan is
5.8 kB, 40 of them per sim second). The RSS bounds depend on the allocator and on what else the process
holds, so they are ``perf`` tests (`make perf`); what a SLAM keeps (its keyframes) is checked always.
"""
from __future__ import annotations

import pytest

from offload_nav.core.paths import resolve
from offload_nav.offload.baselines import make_policy
from offload_nav.offload.env import make_env
from offload_nav.sim.jackal_sim import JackalSim, SimConfig
from support.proc_memory import rss_bytes
from offload_nav.core.scan import clip_ranges, front_clearance
from offload_nav.nav.wander import wander_command
from offload_nav.slam.grid_slam import GridSlam, SlamConfig
from offload_nav.world import load_world
from support.reliability_log import record



def drive(sim, slams, seconds, command=None):
    angles = sim.lidar.angles
    amin, inc = float(angles[0]), float(angles[1] - angles[0])
    end = sim.time + seconds
    while sim.time < end:
        res = sim.step()
        if res.scan is None:
            continue
        o = sim.odometry
        sim.command(*(command or wander_command(front_clearance(res.scan, angles), speed=0.8)))
        for slam, limit in slams:
            slam.process(clip_ranges(res.scan, limit), amin, inc, sim.lidar.range_min, limit, (o.x, o.y, o.yaw),
                         sim.time)


def cells(slam) -> int:
    g = slam.grid()
    return g.width * g.height


@pytest.fixture(scope="module")
def sim():
    s = JackalSim(load_world(resolve("office.yaml", "worlds")), SimConfig(beams=1440, scan_rate=40.0, update_rate=200.0))
    yield s
    s.close()


KEYFRAME_BYTES = 32e3


@pytest.mark.perf
@pytest.mark.reliability
def test_growth_over_minutes_is_the_maps_and_their_keyframes(sim):
    """2 sim minutes of 40 Hz x 1440 scans through robot (1.2 m) and cloud (12 m) ICP SLAM: RSS grows by
    at most the grids' new cells (1 B each), what the cloud's keyframes keep to be matched against (their
    thinned points and normals: measured ~20 kB per 12 m office keyframe, KEYFRAME_BYTES allowed) and
    8 MB. The robot's 1.2 m keyframes keep nothing once rendered (their scans are never matched), and no
    scan is kept: a leak of one 1440-beam scan per scan (5.8 kB, 4800 per SLAM here) would exceed it."""
    lx, ly, lz, lyaw = sim.laser_offset
    cfg = SlamConfig(laser_x=lx, laser_y=ly, laser_z=lz, laser_yaw=lyaw)
    robot, cloud = GridSlam(cfg), GridSlam(cfg)
    slams = [(robot, 1.2), (cloud, 12.0)]
    drive(sim, slams, 10.0)
    r0, c0, k0 = rss_bytes(trim=True), cells(robot) + cells(cloud), cloud.n_keyframes
    drive(sim, slams, 110.0)
    r1, c1, k1 = rss_bytes(trim=True), cells(robot) + cells(cloud), cloud.n_keyframes
    allowed = (c1 - c0) + KEYFRAME_BYTES * (k1 - k0) + 8e6
    print(f"rss +{(r1 - r0) / 1e6:.1f} MB; cells +{c1 - c0}; cloud keyframes +{k1 - k0}; "
          f"allowed {allowed / 1e6:.1f} MB")
    record("memory_minutes_of_load", runs=1, crashes=0, faults=0, lost=0)
    assert r1 - r0 <= allowed
    robot.reset()
    cloud.reset()


@pytest.mark.perf
@pytest.mark.reliability
def test_env_resets_do_not_grow():
    """After one episode per world (the env keeps one simulator per world), 12 more short episodes of the
    four-world mixture leave RSS within 10 MB: each reset frees the maps and keyframes."""
    env = make_env("OffloadNav-Mixed-v0")
    policy = make_policy("all-cloud")

    def episode(seed, options=None):
        obs, info = env.reset(seed=seed, options=options)
        for _ in range(6):
            obs, r, term, trunc, info = env.step(policy.act(obs, info))
            if term or trunc:
                break

    for i in range(len(env.worlds)):
        episode(i, {"world_index": i})
    r0 = rss_bytes(trim=True)
    for seed in range(10, 22):
        episode(seed)
    r1 = rss_bytes(trim=True)
    env.close()
    print(f"12 episodes: rss {(r1 - r0) / 1e6:+.1f} MB")
    record("memory_env_resets", runs=12, crashes=0, faults=0, lost=0)
    assert r1 - r0 < 10e6


def stand_in_open_space(sim, seconds):
    """(rss before, after, keyframes before, after) of a robot SLAM standing for ``seconds`` where
    nothing is within its 1.2 m (office: the south-east room)."""
    lx, ly, lz, lyaw = sim.laser_offset
    robot = GridSlam(SlamConfig(laser_x=lx, laser_y=ly, laser_z=lz, laser_yaw=lyaw))
    sim.reset((14.0, 3.0, 0.0))
    drive(sim, [(robot, 1.2)], 2.0, command=(0.0, 0.0))
    r0, k0 = rss_bytes(trim=True), robot.n_keyframes
    drive(sim, [(robot, 1.2)], seconds, command=(0.0, 0.0))
    r1, k1 = rss_bytes(trim=True), robot.n_keyframes
    print(f"standing {seconds:g} s: keyframes +{k1 - k0}, rss {(r1 - r0) / 1e6:+.1f} MB")
    return r0, r1, k0, k1


@pytest.mark.reliability
def test_robot_standing_in_open_space_adds_no_keyframe(sim):
    # MRPT's ICP builder, with an empty points map, took every one of these 400 scans as a keyframe
    _, _, k0, k1 = stand_in_open_space(sim, 10.0)
    assert k1 == k0


@pytest.mark.perf
@pytest.mark.reliability
def test_robot_standing_in_open_space_does_not_grow(sim):
    # its scans cost no memory beyond their poses
    r0, r1, _, _ = stand_in_open_space(sim, 10.0)
    assert r1 - r0 < 2e6
