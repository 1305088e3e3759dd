"""The launch file's nodes in one process, scheduled on sim time: the twin of launch/offload_nav.launch.

``jackal_sim`` (:class:`JackalSim`), both ``scan_clipper``s (:func:`clip_ranges`), ``robot_slam`` on
1.2 m scans and ``cloud_slam`` on 12 m scans (:class:`GridSlam`, the ``grid_slam`` node's core, maps
published on its :class:`MapSchedule`), ``cloud_link`` (:class:`CloudLink`, the very object the node
wraps, carrying scans clipped to the step's range: :mod:`offload_nav.core.scan_codec`), ``map_fusion`` (:func:`fuse` on each arriving map) and the ``navigator`` (:class:`Navigator`,
at its ``controller_frequency``). :class:`offload_nav.offload.env.OffloadNavEnv` puts the MDP on top.

Frames follow the ROS graph: the map frame is the odom frame at the episode's start (the SLAM
instances' origin); the robot's map pose is the robot SLAM's map -> odom correction composed with
odometry.

With the env's ``map_source: true`` the graph is the ``true-map`` reference instead: the navigator
plans and drives on the world's exact occupancy grid (:func:`offload_nav.world.raster.true_grid`, in
the map frame, at the SLAM's resolution) from the true pose; no SLAM runs and nothing is offloaded, so
its scan computation is 0. It is the time to goal that any map could give, not an offloading policy.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from offload_nav.core.geometry import compose, inverse
from offload_nav.core.grid import Grid
from offload_nav.core.scan import clip_ranges, front_clearance
from offload_nav.core.scan_codec import scan_message_bytes
from offload_nav.nav.fusion import fuse
from offload_nav.nav.navigator import Navigator, NavigatorConfig, NavStatus
from offload_nav.net.cloud_link import CloudLink, episode_link_rng
from offload_nav.net.link_model import LinkConfig
from offload_nav.offload import mdp
from offload_nav.offload.actions import ScanPlan
from offload_nav.offload.costs import CostConfig, scan_computation, throttle_factor
from offload_nav.sim.jackal_sim import JackalSim
from offload_nav.slam.grid_slam import GridSlam, MapSchedule
from offload_nav.world.model import NetworkSpec, TemperatureSpec, World
from offload_nav.world.raster import grid_in_frame, true_grid

OCCUPANCY_GRID_OVERHEAD = 100  # bytes of a serialized OccupancyGrid besides its data


def slam_grid(slam: GridSlam) -> Grid:
    data, resolution, origin_x, origin_y = slam.occupancy_percent()
    return Grid.trusted(data, resolution, origin_x, origin_y)      # the SLAM core writes -1..100 only


class InProcessGraph:
    """See the module docstring. ``config`` is the env's (ranges, beams, intervals, max_cloud_age)."""

    def __init__(self, config, robot_slam: GridSlam, cloud_slam: GridSlam, link_config: LinkConfig,
                 navigator_config: NavigatorConfig, cost_config: CostConfig, front_half_angle: float):
        self.config, self.robot_slam, self.cloud_slam = config, robot_slam, cloud_slam
        self.link_config, self.navigator_config, self.cost_config = link_config, navigator_config, cost_config
        self.front_half_angle = front_half_angle
        self._true_maps: dict = {}

    def start(self, sim: JackalSim, start: tuple, goal_world: tuple, network: NetworkSpec,
              temperature: TemperatureSpec, episode_seed: int) -> None:
        """A new episode: the robot at ``start`` (world frame), every node reset."""
        self.sim, self.temperature = sim, temperature
        self.start_pose = tuple(start)
        sim.reset(start, seed=episode_seed)
        self.robot_slam.reset()
        self.cloud_slam.reset()
        self.link = CloudLink(self.link_config, network, rng=episode_link_rng(episode_seed),
                              source=sim.world.source)
        self.navigator = Navigator(self.navigator_config)
        gx, gy, _ = compose(inverse(start), (goal_world[0], goal_world[1], 0.0))
        self.goal_map = (gx, gy)
        self.sim_steps = 0       # sim time runs on across resets; the episode's starts at 0
        self.t = 0.0
        self.map_to_odom = (0.0, 0.0, 0.0)
        self.robot_grid: Optional[Grid] = None
        self.cloud_grid: Optional[Grid] = None
        self.cloud_stamp: Optional[float] = None
        self.cloud_scan_pose: Optional[tuple] = None   # map-frame pose of the newest scan in the cloud map
        self.fused: Optional[Grid] = None
        self.robot_maps = MapSchedule(self.config.map_interval)
        self.cloud_maps = MapSchedule(self.config.cloud_map_interval)
        self.next_control_t = 0.0
        self.slam_credit = 1.0
        self.measured = self._zero_measures()
        self.last_scan = None
        self.last_full_front = math.inf
        self.plan = ScanPlan(robot_range=self.config.robot_range)
        self.nav_status, self.nav_reason = NavStatus.ACTIVE, ""
        self.nav_plan: Optional[np.ndarray] = None     # the navigator's remaining global plan (map frame)
        self.trajectory = [(start[0], start[1], mdp.ROBOT)]
        self.stall_since, self.longest_stall = None, 0.0   # sim s of the DWA's "no valid trajectory" spells
        self.true_map = self._true_map(sim.world, start) if self.config.map_source == "true" else None
        if self.true_map is not None:
            self.fused = self.true_map
            self._known = int(np.count_nonzero(self.fused.data >= 0))

    def _true_map(self, world: World, start: tuple) -> Grid:
        """The world's true grid (rasterised once per world) in this episode's map frame."""
        key = (world.source, world.name)
        if key not in self._true_maps:
            self._true_maps[key] = true_grid(world, resolution=self.robot_slam.config.resolution)
        return grid_in_frame(self._true_maps[key], start)

    @staticmethod
    def _zero_measures() -> dict:
        return {"collisions": 0, "scan_computation": 0.0, "cloud_maps": 0, "robot_slam_cpu_s": 0.0,
                "cloud_slam_cpu_s": 0.0}

    def set_plan(self, plan: ScanPlan) -> None:
        """The offload agent's decision: offload_request to cloud_link, scan_range to the robot's clipper
        and cloud_link."""
        if self.true_map is not None:
            plan = ScanPlan(robot_range=self.config.robot_range)    # the reference offloads nothing
        self.plan = plan
        self.link.set_offloading(plan.offloading, self.t, *self.true_xy())

    def advance(self, until: float) -> tuple[float, dict]:
        """Runs every node up to sim time ``until`` with the plan held; returns the m^2 the fused map
        gained from cloud maps merged meanwhile, and what was measured meanwhile (collisions, scan
        computation, cloud maps received, SLAM CPU seconds)."""
        self.measured = self._zero_measures()
        gain = self._advance(until)
        return gain, self.measured

    def _advance(self, until: float) -> float:
        """Runs the sim, SLAMs, link, fusion and navigator up to sim time ``until``; returns the m^2
        the fused map gained from cloud maps merged meanwhile."""
        c, sim = self.config, self.sim
        cloud_gain = 0.0
        while self.t < until - 1e-9:
            if self.t >= self.next_control_t - 1e-9:
                self._control()
                self.next_control_t += self.navigator.dwa.period   # the navigator node's controller_frequency
            res = sim.step()
            self.sim_steps += 1
            self.t = self.sim_steps * sim.dt     # exact, so equal seeds give equal episodes bit for bit
            if res.new_collision:
                self.measured["collisions"] += 1
            if res.scan is not None:
                self._on_scan(res.scan, self.plan)
            cloud_gain += self._deliver()
        p = sim.pose
        self.trajectory.append((p[0], p[1], self.plan.kind))
        return cloud_gain

    def _odom(self):
        o = self.sim.odometry
        return (o.x, o.y, o.yaw)

    def map_pose(self):
        return compose(self.map_to_odom, self._odom())

    def true_xy(self):
        return self.sim.x, self.sim.y

    def goal_distance(self) -> float:
        # the MDP's distance to goal is the robot's own estimate (map frame), as on the real robot
        p = self.map_pose()
        return math.hypot(self.goal_map[0] - p[0], self.goal_map[1] - p[1])

    def _on_scan(self, ranges: np.ndarray, plan: ScanPlan) -> None:
        c, sim = self.config, self.sim
        angles = sim.lidar.angles
        self.last_full_front = front_clearance(ranges, angles, self.front_half_angle)
        angle_min, inc = float(angles[0]), float(angles[1] - angles[0])
        odom = self._odom()
        x, y = self.true_xy()
        temp = self.temperature.at(x, y)
        self.slam_credit = min(1.0, self.slam_credit + throttle_factor(temp, self.temperature.optimal,
                                                                     self.cost_config))
        local = clip_ranges(ranges, plan.robot_range)    # the robot's clipper follows scan_range
        self.last_scan = (local, plan.robot_range)
        if self.true_map is not None:    # no SLAM: the true pose, on the true map
            self.map_to_odom = compose(compose(inverse(self.start_pose), sim.pose), inverse(odom))
            return
        if self.slam_credit >= 1.0 - 1e-9:     # temperature throttling skips robot SLAM updates
            self.slam_credit -= 1.0
            self.robot_slam.process(local, angle_min, inc, sim.lidar.range_min, plan.robot_range, odom, self.t)
            self.measured["robot_slam_cpu_s"] += self.robot_slam.last_update_ms * 1e-3
            self.measured["scan_computation"] += scan_computation(plan.robot_range, c.beams)
            pose = self.robot_slam.pose
            self.map_to_odom = compose(pose, inverse(odom))
            if self.robot_maps.due(self.t):      # robot_slam publishes its map; map_fusion fuses it
                self.robot_grid = slam_grid(self.robot_slam)
                self._fuse()
        if plan.offloading:    # cloud_link clips the 12 m scan to the step's range and sends it up
            r = plan.cloud_range
            cloud = clip_ranges(ranges, r)
            self.last_scan = (cloud, r)
            self.link.send_scan((cloud, r, odom, self.map_pose(), angle_min, inc),
                                scan_message_bytes(cloud, r), self.t, self.t, x, y)

    def _deliver(self) -> float:
        """The link's arrivals by now: scans into the cloud SLAM (which publishes its map when due,
        as grid_slam does), maps into the fusion; returns the m^2 the fused map gained."""
        c = self.config
        scans, maps = self.link.deliver(self.t + 1e-9)
        for m in scans:
            cloud, r, odom, pose, angle_min, inc = m.item
            self.cloud_slam.process(cloud, angle_min, inc, self.sim.lidar.range_min, r, odom, m.stamp)
            self.measured["cloud_slam_cpu_s"] += self.cloud_slam.last_update_ms * 1e-3
            self.measured["scan_computation"] += scan_computation(r, c.beams)
            if self.cloud_maps.due(m.stamp):
                grid = slam_grid(self.cloud_slam)
                self.link.map_from_cloud((grid, pose), grid.size + OCCUPANCY_GRID_OVERHEAD, m.stamp, self.t,
                                         *self.true_xy())
        gain = 0.0
        for m in maps:
            grid, pose = m.item
            self.measured["cloud_maps"] += 1
            if self.t - m.stamp > c.max_cloud_age:
                continue      # too late: discarded by its stamp
            before = self.known_cells()
            self.cloud_grid, self.cloud_stamp, self.cloud_scan_pose = grid, m.stamp, pose
            self._fuse()
            gain += max(0, self.known_cells() - before) * grid.resolution ** 2
        return gain

    def _fuse(self) -> None:
        if self.robot_grid is None:
            self.robot_grid = slam_grid(self.robot_slam)
        cloud = self.cloud_grid
        if cloud is not None and self.cloud_stamp is not None and self.t - self.cloud_stamp > self.config.max_cloud_age:
            cloud = None
        self.fused = fuse(self.robot_grid, cloud)
        self._known = int(np.count_nonzero(self.fused.data >= 0))

    def known_cells(self) -> int:
        return self._known if self.fused is not None else 0

    def _control(self) -> None:
        if self.fused is None:
            self.sim.command(0.0, 0.0)
            return
        v, w = self.sim.velocity
        out = self.navigator.step(self.fused, self.map_pose(), (v, w), goal=self.goal_map, t=self.t)
        self.nav_status, self.nav_reason = out.status, out.reason
        self.nav_plan = out.plan
        if out.reason == "no valid trajectory":      # a DWA stall: how long the longest one lasts
            self.stall_since = self.t if self.stall_since is None else self.stall_since
            self.longest_stall = max(self.longest_stall, self.t - self.stall_since)
        else:
            self.stall_since = None
        self.sim.command(out.vx, out.wz)
