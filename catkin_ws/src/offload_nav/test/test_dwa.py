"""DWA local planner: dynamic window, vectorised scoring, obstacle avoidance, slowing and stopping at the goal."""
import math

import numpy as np
import pytest

from offload_nav.core.grid import Grid
from offload_nav.nav.costmap import Costmap, CostmapConfig
from offload_nav.nav.dwa import DWAConfig, DWAPlanner, rollout
from offload_nav.nav.global_planner import GlobalPlanner
from offload_nav.sim.kinematics import BaseLimits, SkidSteerBase, integrate_pose

RES = 0.05


def world(w=160, h=100):
    return Grid(np.zeros((h, w), dtype=np.int8), RES, 0.0, 0.0)


def setup(grid, start, goal):
    cm = Costmap(grid, CostmapConfig(), include=[start[:2], goal])
    plan = GlobalPlanner().plan(cm, start[:2], goal)
    assert plan.ok, plan.reason
    return cm, plan


class Unicycle:
    """The simulator's base: commands followed within its (higher) acceleration limits."""

    def __init__(self, pose, v=0.0, w=0.0):
        self.x, self.y, self.yaw = pose
        self.base = SkidSteerBase(BaseLimits(2.0, 4.0, 10.0, 20.0))
        self.base.v, self.base.w = v, w

    def step(self, v, w, dt):
        self.base.update(v, w, dt)
        self.x, self.y, self.yaw = integrate_pose(self.x, self.y, self.yaw, self.base.v, self.base.w, dt)

    @property
    def pose(self):
        return self.x, self.y, self.yaw

    @property
    def velocity(self):
        return self.base.v, self.base.w


def test_samples_lie_in_the_dynamic_window():
    cfg = DWAConfig(vx_samples=20, vth_samples=20)
    dwa = DWAPlanner(cfg)
    dt = 1.0 / cfg.controller_frequency
    s = dwa.samples(0.3, 0.2)
    assert s.shape == (20 * 20, 2)
    assert np.all(np.abs(s[:, 0] - 0.3) <= cfg.acc_lim_x * dt + 1e-9)
    assert np.all(np.abs(s[:, 1] - 0.2) <= cfg.acc_lim_theta * dt + 1e-9)
    s = dwa.samples(0.3, 0.05)
    assert s.shape == (20 * 21, 2) and np.any(s[:, 1] == 0.0)     # plus vth = 0 when in the window
    top = dwa.samples(cfg.max_vel_x, cfg.max_vel_theta)
    assert top[:, 0].max() <= cfg.max_vel_x + 1e-12 and top[:, 1].max() <= cfg.max_vel_theta + 1e-12
    stopped = dwa.samples(0.0, 0.0)
    assert stopped[:, 0].min() >= cfg.min_vel_x


@pytest.mark.parametrize("nv, nw", [(20, 20), (1, 1), (2, 7), (13, 1)])
def test_the_largest_sample_speeds_are_the_windows_ends(nv, nw):
    """compute() takes the horizon's step count from the largest |v| and |w| of the samples without
    scanning them: the window's ends (or the one sample's), exactly the samples' own maxima."""
    from offload_nav.nav.dwa import _largest_magnitude
    dwa = DWAPlanner(DWAConfig(vx_samples=nv, vth_samples=nw, min_vel_x=-0.5))
    rng = np.random.default_rng(nv * 31 + nw)
    for vx, wz in rng.uniform((-0.8, -3.0), (2.5, 3.0), (300, 2)):
        lo_v, hi_v, lo_w, hi_w = dwa._window(float(vx), float(wz), None)
        s = dwa.samples(float(vx), float(wz))
        assert _largest_magnitude(lo_v, hi_v, nv) == np.abs(s[:, 0]).max()
        assert _largest_magnitude(lo_w, hi_w, nw) == np.abs(s[:, 1]).max()


def test_rollout_is_exact_on_arcs():
    xs, ys, th = rollout(0.0, 0.0, 0.0, np.array([1.0, 1.0]), np.array([0.0, 1.0]), np.array([math.pi]))
    assert xs[0, 0] == pytest.approx(math.pi) and ys[0, 0] == pytest.approx(0.0)
    assert xs[1, 0] == pytest.approx(0.0, abs=1e-12) and ys[1, 0] == pytest.approx(2.0)
    assert th[1, 0] == pytest.approx(math.pi)


def test_scores_all_samples_in_one_pass_and_returns_the_trajectories():
    g = world()
    cm, plan = setup(g, (1.0, 2.5, 0.0), (7.0, 2.5))
    res = DWAPlanner().compute((1.0, 2.5, 0.0), (0.2, 0.0), cm, plan)
    n = res.samples.shape[0]
    assert res.costs.shape == (n,) and res.valid_mask.shape == (n,)
    assert res.trajectories.shape[0] == n and res.trajectories.shape[2] == 3
    assert res.valid and res.best == int(np.argmin(res.costs))
    assert np.allclose(res.best_trajectory[-1, :2], res.trajectories[res.best, -1, :2])
    horizon = DWAConfig().sim_time * res.samples[res.best, 0]
    assert math.dist(res.best_trajectory[-1, :2], (1.0, 2.5)) == pytest.approx(horizon, rel=0.05, abs=0.02)


def test_drives_toward_the_goal_in_free_space():
    g = world()
    start, goal = (1.0, 2.5, 0.0), (7.0, 2.5)
    cm, plan = setup(g, start, goal)
    dwa = DWAPlanner()
    robot = Unicycle(start)
    dt = dwa.period
    d0 = math.dist(start[:2], goal)
    for _ in range(60):                                   # 3 s
        res = dwa.compute(robot.pose, robot.velocity, cm, plan)
        assert res.valid
        robot.step(res.vx, res.wz, dt)
    assert robot.velocity[0] == pytest.approx(DWAConfig().max_vel_x, abs=0.06)
    assert d0 - math.dist(robot.pose[:2], goal) > 1.0
    assert abs(robot.y - 2.5) < 0.1


def test_turns_toward_a_goal_behind_it():
    g = world()
    start, goal = (4.0, 2.5, 0.0), (1.0, 2.5)
    cm, plan = setup(g, start, goal)
    dwa = DWAPlanner()
    robot = Unicycle(start)
    for _ in range(100):
        res = dwa.compute(robot.pose, robot.velocity, cm, plan)
        robot.step(res.vx, res.wz, dwa.period)
    assert math.dist(robot.pose[:2], goal) < 2.5


def test_never_chooses_a_trajectory_into_an_obstacle():
    g = world()
    g.data[20:80, 70:72] = 100                            # a wall across at x = 3.5, y 1..4
    start = (2.4, 2.5, 0.0)
    cm = Costmap(g, CostmapConfig())
    # the plan goes straight through where the wall now is (planned before it appeared)
    plan = GlobalPlanner().plan(Costmap(world(), CostmapConfig()), start[:2], (7.0, 2.5))
    dwa = DWAPlanner()
    res = dwa.compute(start, (0.5, 0.0), cm, plan)
    assert res.collides.any()                              # driving on at 0.5 m/s would hit it
    assert not np.any(res.valid_mask & res.collides)
    if res.valid:
        traj = res.best_trajectory
        assert not cm.footprint_collides(traj[:, 0], traj[:, 1], traj[:, 2]).any()
    # driven on, the robot never touches the wall
    robot = Unicycle(start, 0.5, 0.0)
    for _ in range(100):
        res = dwa.compute(robot.pose, robot.velocity, cm, plan)
        robot.step(res.vx, res.wz, dwa.period)
        assert not cm.footprint_collides(*robot.pose)
        assert robot.x + 0.254 < 3.5


def test_slows_and_stops_at_the_goal_within_tolerance():
    g = world()
    start, goal = (1.0, 2.5, 0.0), (5.0, 2.5)
    cm, plan = setup(g, start, goal)
    cfg = DWAConfig()
    dwa = DWAPlanner(cfg)
    robot = Unicycle(start)
    dt = dwa.period
    speeds = []
    for _ in range(400):
        d = math.dist(robot.pose[:2], goal)
        if d <= cfg.xy_goal_tolerance:
            if dwa.stopped(robot.velocity):
                break
            v, w = dwa.brake(robot.velocity)
        else:
            res = dwa.compute(robot.pose, robot.velocity, cm, plan,
                              near_goal=d <= cfg.forward_point_distance + cfg.xy_goal_tolerance)
            v, w = res.vx, res.wz
        robot.step(v, w, dt)
        speeds.append((d, robot.velocity[0]))
    for _ in range(10):                                   # brake to a standstill
        robot.step(*dwa.brake(robot.velocity), dt)
    assert dwa.stopped(robot.velocity)
    assert math.dist(robot.pose[:2], goal) <= cfg.xy_goal_tolerance
    near = [v for d, v in speeds if d < 0.4]
    far = [v for d, v in speeds if 1.0 < d < 2.0]
    assert max(near) < 0.8 * min(far)                      # it slows down before the goal


def test_config_checks():
    from offload_nav.core.params import ConfigError
    with pytest.raises(ConfigError, match="min_vel_x"):
        DWAConfig(min_vel_x=1.0, max_vel_x=0.5)
    with pytest.raises(ConfigError, match="sim_time"):
        DWAConfig(sim_time=0.0)


def test_wedged_robot_escapes_using_the_padding_not_the_chassis():
    # moving at 0.5 m/s beside the end of a wall: every trajectory the dynamic window allows grazes
    # the padded footprint (a robot that wedged at a wall tip in the dead-end world), none the chassis
    g = world()
    x0, y0 = 4.025, 2.525
    row = int((y0 - 0.3) / RES)
    g.data[row - 1:row + 1, 0:int((x0 - 0.1) / RES) + 1] = 100
    start, goal, vel = (x0, y0, -0.3), (x0 + 2.0, y0 - 1.5), (0.5, 0.0)

    def plan_and_compute(escape_padding):
        cfg = CostmapConfig(escape_padding=escape_padding)
        cm = Costmap(g, cfg, include=[start[:2], goal])
        plan = GlobalPlanner().plan(cm, start[:2], goal)
        assert plan.ok and not bool(cm.footprint_collides(*start))
        return cm, DWAPlanner(DWAConfig()).compute(start, vel, cm, plan)

    cm, strict = plan_and_compute(CostmapConfig().footprint_padding)
    assert not strict.valid and strict.collides.all()
    cm, res = plan_and_compute(CostmapConfig().escape_padding)
    assert res.valid and res.vx > 0.0
    traj = res.best_trajectory
    assert cm.footprint_collides(traj[:, 0], traj[:, 1], traj[:, 2]).any()          # uses the margin
    assert not cm.footprint_collides(traj[:, 0], traj[:, 1], traj[:, 2], cm.config.escape_padding).any()


def test_footprint_padding_argument():
    g = world()
    g.data[50, :] = 100                                   # a wall at y = 2.5
    cm = Costmap(g, CostmapConfig())
    a, b = cm.config.half_extents
    y = 2.5 - b - 0.02                                    # within the padding of the wall, yaw 0
    assert bool(cm.footprint_collides(4.0, y, 0.0))
    assert not bool(cm.footprint_collides(4.0, y, 0.0, padding=0.0))
    assert bool(cm.footprint_collides(4.0, 2.5 - 0.1, 0.0, padding=0.0))
