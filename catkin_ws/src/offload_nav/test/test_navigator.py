"""The combined Navigator (what the node and the training env drive): goals, statuses, replanning,
recovery and failure, driving the pybullet Jackal or a unicycle in a Grid world."""
import math
import time

import numpy as np
import pytest

from support.helpers import EXACT, world_grid
from offload_nav.core.grid import Grid
from offload_nav.core.paths import resolve
from offload_nav.nav.dwa import DWAConfig
from offload_nav.nav.navigator import Navigator, NavigatorConfig, NavStatus
from offload_nav.nav.recovery import RecoveryConfig
from offload_nav.sim.jackal_sim import JackalSim, SimConfig
from offload_nav.world import load_world

from test_dwa import Unicycle

RES = 0.05


def to_map(world, x, y, yaw):
    sx, sy, syaw = world.start
    c, s = math.cos(syaw), math.sin(syaw)
    return c * (x - sx) + s * (y - sy), -s * (x - sx) + c * (y - sy), yaw - syaw


def run_sim(world_name, nav, seconds=120.0, rate=20.0):
    world = load_world(resolve(world_name, "worlds"))
    grid = world_grid(world, RES)
    sim = JackalSim(world, SimConfig(**EXACT))
    goal = to_map(world, *world.goal, 0.0)[:2]
    per = int(round(sim.config.update_rate / rate))
    cycles, spent, modes = 0, 0.0, set()
    try:
        while sim.time < seconds:
            t0 = time.perf_counter()
            out = nav.step(grid, to_map(world, *sim.pose), sim.velocity, goal, sim.time)
            spent += time.perf_counter() - t0
            cycles += 1
            modes.add(out.mode)
            if out.status.terminal:
                break
            sim.command(out.vx, out.wz)
            for _ in range(per):
                sim.step()
        return out, sim.collisions, math.dist(to_map(world, *sim.pose)[:2], goal), sim.time, spent / cycles, modes
    finally:
        sim.close()


def test_reaches_the_goal_in_open_room_without_collision():
    nav = Navigator(dwa=DWAConfig(max_vel_x=1.0, max_vel_trans=1.0))
    out, collisions, dist, t, per_cycle, modes = run_sim("open_room.yaml", nav)
    assert out.status == NavStatus.SUCCEEDED, out.reason
    assert collisions == 0
    assert dist <= DWAConfig().xy_goal_tolerance
    assert out.vx == 0.0 and out.wz == 0.0
    assert t < 40.0                                        # 11 m at up to 1 m/s
    print(f"navigator cycle: {per_cycle * 1e3:.2f} ms (bench/env_speed.py measures it)")


def test_goes_round_the_dead_end_with_a_known_map():
    out, collisions, dist, t, _, _ = run_sim("dead_end.yaml", Navigator())
    assert out.status == NavStatus.SUCCEEDED, out.reason
    assert collisions == 0


def test_goal_with_yaw_is_reached_turned():
    g = Grid(np.zeros((80, 120), dtype=np.int8), RES)
    nav = Navigator()
    robot = Unicycle((1.0, 2.0, 0.0))
    t = 0.0
    for _ in range(600):
        out = nav.step(g, robot.pose, robot.velocity, (4.0, 2.0, math.pi / 2), t)
        if out.status.terminal:
            break
        robot.step(out.vx, out.wz, 0.05)
        t += 0.05
    assert out.status == NavStatus.SUCCEEDED
    assert abs(math.atan2(math.sin(robot.yaw - math.pi / 2), math.cos(robot.yaw - math.pi / 2))) <= 0.1 + 0.05


def test_invalid_goals_fail_with_a_clear_reason():
    g = Grid(np.zeros((40, 40), dtype=np.int8), RES)
    g.data[20, 20] = 100
    nav = Navigator()
    out = nav.step(g, (0.5, 0.5, 0.0), (0.0, 0.0), (math.nan, 1.0), 0.0)
    assert out.status == NavStatus.FAILED and "not finite" in out.reason
    assert (out.vx, out.wz) == (0.0, 0.0)
    out = nav.step(g, (0.5, 0.5, 0.0), (0.0, 0.0), (1.02, 1.02), 0.05)
    assert out.status == NavStatus.FAILED and "inside an obstacle" in out.reason
    out = nav.step(g, (0.5, 0.5, 0.0), (0.0, 0.0), (1.5, 0.5), 0.1)     # a good goal afterwards
    assert out.status == NavStatus.ACTIVE and out.vx >= 0.0


def test_no_path_after_planner_patience():
    g = Grid(np.zeros((80, 80), dtype=np.int8), RES)
    g.data[30:50, 30] = g.data[30:50, 50] = 100
    g.data[30, 30:51] = g.data[50, 30:51] = 100          # a closed box around (2, 2)
    nav = Navigator(recovery=RecoveryConfig(planner_patience=1.0))
    robot = Unicycle((0.5, 0.5, 0.0))
    t, statuses = 0.0, []
    for _ in range(40):
        out = nav.step(g, robot.pose, robot.velocity, (2.0, 2.0), t)
        statuses.append(out.status)
        if out.status.terminal:
            break
        robot.step(out.vx, out.wz, 0.05)
        t += 0.05
    assert statuses[0] == NavStatus.ACTIVE and out.status == NavStatus.NO_PATH
    assert "no path" in out.reason and t == pytest.approx(1.0, abs=0.11)
    assert out.vx == 0.0 and out.wz == 0.0


def test_replans_when_the_map_changes_under_the_path():
    g = Grid(np.full((80, 160), -1, dtype=np.int8), RES)     # nothing known yet
    nav = Navigator()
    robot = Unicycle((1.0, 2.0, 0.0))
    out = nav.step(g, robot.pose, robot.velocity, (7.0, 2.0), 0.0)
    assert out.replanned and np.abs(out.plan[:, 1] - 2.0).max() < 0.2      # straight through unknown
    t = 0.05
    for _ in range(5):
        out = nav.step(g, robot.pose, robot.velocity, None, t)
        assert not out.replanned                              # no new map: no replanning
        robot.step(out.vx, out.wz, 0.05)
        t += 0.05
    g2 = Grid(g.data.copy(), RES)
    g2.data[10:70, 80:82] = 100                               # a wall across the path at x = 4
    out = nav.step(g2, robot.pose, robot.velocity, None, t)
    assert out.replanned
    assert np.abs(out.plan[:, 1] - 2.0).max() > 1.5           # round the wall's end


def test_stuck_robot_recovers_then_fails():
    """A robot whose wheels do nothing: oscillation -> back-off and rotate recoveries -> FAILED."""
    g = Grid(np.zeros((80, 160), dtype=np.int8), RES)
    rec = RecoveryConfig(oscillation_timeout=1.0, max_recoveries=2, backoff_distance=0.2, rotate_angle=1.0,
                         progress_timeout=1000.0)
    nav = Navigator(recovery=rec)
    pose = (1.0, 2.0, 0.0)
    t, modes = 0.0, []
    for _ in range(400):
        out = nav.step(g, pose, (0.0, 0.0), (7.0, 2.0), t)
        modes.append(out.mode)
        if out.status.terminal:
            break
        t += 0.05
    assert "recovery:backoff" in modes and "recovery:rotate" in modes
    assert modes.index("recovery:backoff") < modes.index("recovery:rotate")
    assert out.status == NavStatus.FAILED and "stuck" in out.reason and "2 recoveries" in out.reason
    assert (out.vx, out.wz) == (0.0, 0.0)


def test_no_progress_fails_after_the_timeout():
    """A robot that moves (no oscillation) but never gets closer: FAILED after progress_timeout."""
    g = Grid(np.zeros((160, 160), dtype=np.int8), RES)
    nav = Navigator(recovery=RecoveryConfig(progress_timeout=3.0))
    t = 0.0
    for k in range(200):
        a = 0.5 * t
        pose = (4.0 + 1.5 * math.cos(a), 4.0 + 1.5 * math.sin(a), a + math.pi / 2)   # circling the goal
        out = nav.step(g, pose, (0.75, 0.5), (4.0, 4.0), t)
        if out.status.terminal:
            break
        t += 0.05
    assert out.status == NavStatus.FAILED and "no progress" in out.reason
    assert t == pytest.approx(3.0, abs=0.2)


def test_cancel_stops_and_goes_idle():
    g = Grid(np.zeros((80, 160), dtype=np.int8), RES)
    nav = Navigator()
    robot = Unicycle((1.0, 2.0, 0.0))
    for k in range(10):
        out = nav.step(g, robot.pose, robot.velocity, (7.0, 2.0), 0.05 * k)
        robot.step(out.vx, out.wz, 0.05)
    assert out.vx > 0.0
    nav.cancel()
    out = nav.step(g, robot.pose, robot.velocity, None, 1.0)
    assert out.status == NavStatus.IDLE and (out.vx, out.wz) == (0.0, 0.0)


def test_a_new_goal_replaces_the_old_one_and_time_may_restart():
    g = Grid(np.zeros((80, 160), dtype=np.int8), RES)
    nav = Navigator(NavigatorConfig(planner_frequency=1.0))
    out = nav.step(g, (1.0, 2.0, 0.0), (0.0, 0.0), (7.0, 2.0), 10.0)
    first = out.plan.copy()
    out = nav.step(g, (1.0, 2.0, 0.0), (0.0, 0.0), (1.0, 3.5), 10.05)
    assert out.replanned and np.allclose(out.plan[-1], (1.0, 3.5))
    out = nav.step(g, (1.0, 2.0, 0.0), (0.0, 0.0), (7.0, 2.0), 0.0)      # an env reset: t back to 0
    assert out.status == NavStatus.ACTIVE and np.allclose(out.plan[-1], first[-1])


def test_map_changes_are_seen_whether_the_grid_is_writable_or_frozen():
    """A writable grid edited in place is a changed map; an equal new grid is not; a read-only grid
    (the fusion's) passed again is the same map without a cell comparison, and a new one is compared."""
    nav = Navigator()
    data = np.zeros((40, 40), dtype=np.int8)
    grid = Grid(data, RES)
    assert nav._grid_changed(grid)
    assert not nav._grid_changed(grid)
    grid.data[5, 5] = 100                      # edited in place
    assert nav._grid_changed(grid)
    assert not nav._grid_changed(Grid(grid.data.copy(), RES))      # another object, the same cells
    frozen = Grid(grid.data.copy(), RES)
    frozen.data.flags.writeable = False
    assert not nav._grid_changed(frozen)        # equal cells: compared once
    assert nav._grid_copy is frozen.data        # ... and held, not copied
    assert not nav._grid_changed(frozen)
    other = frozen.data.copy()
    other[6, 6] = 100
    other.flags.writeable = False
    assert nav._grid_changed(Grid(other, RES))
    assert nav._grid_changed(Grid(np.zeros((40, 41), dtype=np.int8), RES))    # another shape
