"""``OffloadNavEnv``: the offloading MDP on the real components, in-process, without ROS.

Per episode: a world (from a list), the pybullet Jackal and its lidar (:class:`JackalSim`), robot SLAM
on 1.2 m scans and cloud SLAM on 12 m scans (the same MRPT core as the ``grid_slam`` node), the
wireless link (:class:`CloudLink`, the very object the ``cloud_link`` node wraps: size / capacity
delays, loss, in-order delivery, the throttle and its forwarding rules; the cloud SLAM publishes maps
on the ``grid_slam`` node's :class:`MapSchedule`), the fused map (:func:`fuse`, as ``map_fusion``), the global planner and DWA
(:class:`Navigator`, as the ``navigator`` node) driving the robot, the state of
:func:`offload_nav.offload.mdp.build_state` and the reward of :func:`offload_nav.offload.mdp.compute_reward`.

One step is one offloading decision, held for ``decision_period`` sim seconds. Frames follow the
ROS graph: the map frame is the odom frame at the episode's start (the SLAM instances' origin), the
robot's map pose is the robot SLAM's map -> odom correction composed with odometry.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Optional

import gymnasium as gym
import numpy as np

from offload_nav.core.geometry import compose, inverse
from offload_nav.core.grid import Grid
from offload_nav.core.params import ConfigError, param, validate
from offload_nav.core.paths import resolve
from offload_nav.core.scan import clip_ranges, front_clearance
from offload_nav.nav.fusion import fuse
from offload_nav.nav.navigator import Navigator, NavigatorConfig, NavStatus
from offload_nav.net.cloud_link import CloudLink
from offload_nav.net.link_model import LinkConfig
from offload_nav.offload import mdp
from offload_nav.offload.accounting import EpisodeAccounting, StepMeasures
from offload_nav.offload.costs import CostConfig, EpisodeCosts, scan_computation, throttle_factor
from offload_nav.offload.map_features import known_fraction_near
from offload_nav.offload.task import sample_task
from offload_nav.sim.jackal_sim import JackalSim, SimConfig
from offload_nav.slam.grid_slam import GridSlam, MapSchedule, SlamConfig, to_ros_occupancy
from offload_nav.world import load_world

LASER_SCAN_OVERHEAD = 70       # bytes of a serialized LaserScan besides ranges/intensities (header, angles)
OCCUPANCY_GRID_OVERHEAD = 100  # bytes of a serialized OccupancyGrid besides its data


@dataclass
class EnvConfig:
    """Options of :class:`OffloadNavEnv` (config/offload_env.yaml)."""
    worlds: list = param(["dead_end.yaml"], "World files; each episode draws one (names in worlds/ or paths)")
    decision_period: float = param(1.0, "Sim seconds one offloading decision is held", lo=0.1, hi=60.0)
    max_episode_time: float = param(150.0, "Sim seconds before the episode is truncated", lo=1.0, hi=36000.0)
    goal_tolerance: float = param(0.5, "The robot believes it arrived within this distance of the goal "
                                  "(its own map-frame estimate; the navigator's xy_goal_tolerance)", lo=0.05, hi=10.0)
    success_radius: float = param(1.0, "Evaluation: the episode is a success if the TRUE distance to the goal "
                                  "is within this when it ends (the robot's estimate can be off)", lo=0.05, hi=10.0)
    robot_range: float = param(1.2, "Range of the robot's own scans, m", lo=0.2, hi=100.0)
    cloud_range: float = param(12.0, "Range of the offloaded scans, m", lo=0.2, hi=100.0)
    beams: int = param(720, "Lidar beams per revolution", lo=8, hi=100000)
    sim_rate: float = param(20.0, "Simulation rate, Hz (the lidar runs at 10 Hz)", lo=10.0, hi=1000.0)
    map_interval: float = param(1.0, "Sim seconds between robot-map snapshots fused for the planner (robot_slam's map_update_interval)",
                                lo=0.05, hi=10.0)
    cloud_map_interval: float = param(1.0, "Cloud SLAM publishes a map with the first scan stamped this long, s, "
                                      "after its last map (cloud_slam's map_update_interval)", lo=0.1, hi=60.0)
    slam_method: str = param("icp", "Robot SLAM back-end", choices=("icp", "rbpf"))
    cloud_slam_method: str = param("icp", "Cloud SLAM back-end", choices=("icp", "rbpf"))
    max_cloud_age: float = param(30.0, "Cloud maps older than this, s, are not fused (map_fusion's)",
                                 lo=0.1, hi=1.0e6)
    random_start_goal: bool = param(False, "Draw start and goal in free space instead of the world's",
                                    )
    min_start_goal_distance: float = param(6.0, "With random_start_goal: minimum start-goal distance, m",
                                           lo=0.0, hi=1000.0)
    sensor_noise: float = param(0.01, "Lidar range noise std, m", lo=0.0, hi=1.0)
    odom_noise: float = param(1.0, "Scale of the simulator's odometry noise (1 = jackal_sim defaults)",
                              lo=0.0, hi=100.0)
    randomize_access_point: bool = param(False, "Move the access point to a random free spot each episode")
    randomize_temperature: bool = param(False, "Random ambient temperature and a random hot zone each episode")
    network_range: float = param(0.0, "Override of the world's network range, m (0 keeps it): held-out "
                                 "network conditions", lo=0.0, hi=10000.0)
    seed: int = param(0, "Default seed of reset() without a seed", lo=0)

    def __post_init__(self):
        validate(self, "EnvConfig")
        if not self.worlds:
            raise ConfigError("EnvConfig: parameter 'worlds': give at least one world file")


def slam_grid(slam: GridSlam) -> Grid:
    g = slam.grid()
    data = to_ros_occupancy(g, "probabilistic").reshape(g.height, g.width)
    return Grid(data=data, resolution=g.resolution, origin_x=g.origin_x, origin_y=g.origin_y)


class OffloadNavEnv(gym.Env):
    """The offloading MDP (see the module docstring and :mod:`offload_nav.offload.mdp`)."""
    metadata = {"render_modes": []}
    observation_names = mdp.STATE_NAMES

    def __init__(self, config: Optional[EnvConfig] = None, reward: Optional[mdp.RewardConfig] = None,
                 state: Optional[mdp.StateConfig] = None, costs: Optional[CostConfig] = None,
                 link: Optional[LinkConfig] = None, navigator: Optional[NavigatorConfig] = None,
                 slam: Optional[SlamConfig] = None, **overrides):
        self.config = replace(config or EnvConfig(), **overrides) if overrides else (config or EnvConfig())
        validate(self.config, "EnvConfig")
        self.reward_config = (reward or mdp.RewardConfig()).resolved()
        self.state_config = state or mdp.StateConfig(max_laser_range=self.config.cloud_range)
        self.cost_config = costs or CostConfig()
        self.front_half_angle = math.radians(self.state_config.front_half_angle_deg)   # s1's sector
        self.link_config = link or LinkConfig()
        self.navigator_config = navigator or NavigatorConfig()
        c = self.config
        self.worlds = [load_world(resolve(w, "worlds")) for w in c.worlds]
        self.sims: dict[int, JackalSim] = {}
        for w in self.worlds:
            if w.network is None:
                raise ConfigError(f"{w.source}: the world has no 'network' section: offloading needs one")
        # the laser's mount from the URDF, as the grid_slam node reads it from tf
        lx, ly, lz, lyaw = self._sim_for(0).laser_offset
        base_slam = replace(slam or SlamConfig(), laser_x=lx, laser_y=ly, laser_z=lz, laser_yaw=lyaw)
        self.robot_slam = GridSlam(replace(base_slam, method=c.slam_method))
        self.cloud_slam = GridSlam(replace(base_slam, method=c.cloud_slam_method))
        self.observation_space = gym.spaces.Box(mdp.STATE_LOW, mdp.STATE_HIGH, dtype=np.float32)
        self.action_space = gym.spaces.Discrete(2)
        self.navigator: Optional[Navigator] = None
        self._episode_seed = c.seed
        self.accounting = EpisodeAccounting(self.reward_config, self.state_config, self.cost_config, c.beams,
                                            c.max_episode_time, c.goal_tolerance, c.success_radius,
                                            self.worlds[0].name)

    # --- episode set-up ------------------------------------------------------------------------
    def _sim_for(self, index: int) -> JackalSim:
        if index not in self.sims:
            c = self.config
            d = SimConfig()
            self.sims[index] = JackalSim(self.worlds[index], SimConfig(
                update_rate=c.sim_rate, beams=c.beams, range_max=c.cloud_range, range_noise_std=c.sensor_noise,
                odom_noise_linear=d.odom_noise_linear * c.odom_noise,
                odom_noise_angular=d.odom_noise_angular * c.odom_noise,
                odom_yaw_drift=d.odom_yaw_drift * c.odom_noise, seed=0))
        return self.sims[index]

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        if seed is None and not hasattr(self, "_seeded"):
            super().reset(seed=self.config.seed)
        self._seeded = True
        rng = self.np_random
        c = self.config
        options = options or {}
        index = int(options.get("world_index", rng.integers(len(self.worlds))))
        sim = self.sim = self._sim_for(index)
        task = sample_task(sim, c, rng)
        self.start, self.goal_world, self.network, self.temperature = task.start, task.goal, task.network, \
            task.temperature
        if "start" in options:
            self.start = tuple(float(v) for v in options["start"])
        if "goal" in options:
            self.goal_world = tuple(float(v) for v in options["goal"][:2])
        episode_seed = int(rng.integers(2 ** 31))
        sim.reset(self.start, seed=episode_seed)
        self.robot_slam.reset()
        self.cloud_slam.reset()
        self.link = CloudLink(self.link_config, self.network, rng=np.random.default_rng(episode_seed + 1),
                              source=sim.world.source)
        self.capacity_at_ap = max(self.link.model.channel.capacity(0.0), 1e-9)
        self.navigator = Navigator(self.navigator_config)
        gx, gy, _ = compose(inverse(self.start), (self.goal_world[0], self.goal_world[1], 0.0))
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
        self.accounting.start(sim.world.name)
        self.measured = {"collisions": 0, "scan_computation": 0.0, "cloud_maps": 0}
        self.last_scan = None
        self.last_full_front = math.inf
        self.nav_status, self.nav_reason = NavStatus.ACTIVE, ""
        self.trajectory = [(self.start[0], self.start[1], mdp.ROBOT)]
        # the first snapshot: the robot's first scan, so the planner starts with a map
        self._advance(mdp.ROBOT, until=self.sim.dt * 2.01 * max(1, self.sim._steps_per_scan))
        obs = self._observation(mdp.ROBOT, gain_m2=0.0)
        return obs, self._info(mdp.ROBOT, {})

    # --- the step ------------------------------------------------------------------------------
    def step(self, action):
        if not self.action_space.contains(int(action)):
            raise ValueError(f"action must be 0 (robot) or 1 (cloud), got {action!r}")
        action = int(action)
        c = self.config
        d_before = self._goal_distance()
        known_before = self._known_cells()
        link_state = self.link.state_at(*self._true_xy())
        self.accounting.decide(action, link_state.up)
        self.link.set_offloading(action == mdp.CLOUD, self.t, *self._true_xy())
        self.measured = {"collisions": 0, "scan_computation": 0.0, "cloud_maps": 0}
        cloud_gain = self._advance(action, until=self.t + c.decision_period)
        d_after = self._goal_distance()
        gain_cells = max(0, self._known_cells() - known_before)
        res = self.fused.resolution if self.fused is not None else 0.05
        obs = self._observation(action, gain_m2=gain_cells * res * res)
        x, y = self._true_xy()
        from_cloud_scan = math.inf
        if self.cloud_scan_pose is not None:
            p = self._map_pose()
            from_cloud_scan = math.hypot(p[0] - self.cloud_scan_pose[0], p[1] - self.cloud_scan_pose[1])
        carried = self.link.model.bytes_carried
        m = StepMeasures(
            action=action, dt=c.decision_period, link_up=link_state.up, collisions=self.measured["collisions"],
            goal_distance_before=d_before, goal_distance_after=d_after,
            scan_computation=self.measured["scan_computation"], cloud_result_gain_m2=cloud_gain,
            capacity_ratio=link_state.capacity_bps / self.capacity_at_ap, temperature=self.temperature.at(x, y),
            optimal_temperature=self.temperature.optimal,
            cloud_staleness=math.inf if self.cloud_stamp is None else self.t - self.cloud_stamp,
            distance_from_cloud_scan=from_cloud_scan,
            nav_succeeded=self.nav_status == NavStatus.SUCCEEDED,
            nav_failed=self.nav_status in (NavStatus.FAILED, NavStatus.NO_PATH), sim_time=self.t,
            true_goal_distance=math.hypot(self.sim.x - self.goal_world[0], self.sim.y - self.goal_world[1]),
            path_length=self.sim.distance_travelled, cloud_maps=self.measured["cloud_maps"],
            bytes_up=carried["up"], bytes_down=carried["down"])
        r = self.accounting.step(m, self.nav_reason)
        info = self._info(action, r.terms)
        info.update(arrived=r.arrived, success=r.success, true_goal_distance=m.true_goal_distance,
                    nav_failed=m.nav_failed, nav_reason=self.nav_reason, link_up=link_state.up)
        if r.episode is not None:
            info["episode"] = r.episode
        return obs, r.reward, r.terminated, r.truncated, info

    def _advance(self, action: int, until: float) -> float:
        """Runs the sim, SLAMs, link, fusion and navigator up to sim time ``until``; returns the m^2
        the fused map gained from cloud maps merged meanwhile."""
        c, sim = self.config, self.sim
        cloud_gain = 0.0
        offloading = action == mdp.CLOUD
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
                self._on_scan(res.scan, offloading)
            cloud_gain += self._deliver()
        p = sim.pose
        self.trajectory.append((p[0], p[1], action))
        return cloud_gain

    def _odom(self):
        o = self.sim.odometry
        return (o.x, o.y, o.yaw)

    def _map_pose(self):
        return compose(self.map_to_odom, self._odom())

    def _true_xy(self):
        return self.sim.x, self.sim.y

    def _goal_distance(self) -> float:
        # the MDP's distance to goal is the robot's own estimate (map frame), as on the real robot
        p = self._map_pose()
        return math.hypot(self.goal_map[0] - p[0], self.goal_map[1] - p[1])

    def _on_scan(self, ranges: np.ndarray, offloading: bool) -> None:
        c, sim = self.config, self.sim
        angles = sim.lidar.angles
        self.last_full_front = front_clearance(ranges, angles, self.front_half_angle)
        angle_min, inc = float(angles[0]), float(angles[1] - angles[0])
        odom = self._odom()
        x, y = self._true_xy()
        temp = self.temperature.at(x, y)
        self.slam_credit = min(1.0, self.slam_credit + throttle_factor(temp, self.temperature.optimal,
                                                                     self.cost_config))
        local = clip_ranges(ranges, c.robot_range)
        self.last_scan = (local, c.robot_range)
        if self.slam_credit >= 1.0 - 1e-9:     # temperature throttling skips robot SLAM updates
            self.slam_credit -= 1.0
            self.robot_slam.process(local, angle_min, inc, sim.lidar.range_min, c.robot_range, odom, self.t)
            self.costs.robot_slam_cpu_s += self.robot_slam.last_update_ms * 1e-3
            self.measured["scan_computation"] += scan_computation(c.robot_range, c.beams)
            pose = self.robot_slam.pose
            self.map_to_odom = compose(pose, inverse(odom))
            if self.robot_maps.due(self.t):      # robot_slam publishes its map; map_fusion fuses it
                self.robot_grid = slam_grid(self.robot_slam)
                self._fuse()
        if offloading:    # the clipper's 12 m scan; cloud_link sends it up while offloading
            cloud = clip_ranges(ranges, c.cloud_range)
            self.last_scan = (cloud, c.cloud_range)
            self.link.send_scan((cloud, odom, self._map_pose(), angle_min, inc),
                                4 * len(cloud) + LASER_SCAN_OVERHEAD, self.t, self.t, x, y)

    def _deliver(self) -> float:
        """The link's arrivals by now: scans into the cloud SLAM (which publishes its map when due,
        as grid_slam does), maps into the fusion; returns the m^2 the fused map gained."""
        c = self.config
        scans, maps = self.link.deliver(self.t + 1e-9)
        for m in scans:
            cloud, odom, pose, angle_min, inc = m.item
            self.cloud_slam.process(cloud, angle_min, inc, self.sim.lidar.range_min, c.cloud_range, odom, m.stamp)
            self.costs.cloud_slam_cpu_s += self.cloud_slam.last_update_ms * 1e-3
            self.measured["scan_computation"] += scan_computation(c.cloud_range, c.beams)
            if self.cloud_maps.due(m.stamp):
                grid = slam_grid(self.cloud_slam)
                self.link.map_from_cloud((grid, pose), grid.size + OCCUPANCY_GRID_OVERHEAD, m.stamp, self.t,
                                         *self._true_xy())
        gain = 0.0
        for m in maps:
            grid, pose = m.item
            self.measured["cloud_maps"] += 1
            if self.t - m.stamp > c.max_cloud_age:
                continue      # too late: discarded by its stamp
            before = self._known_cells()
            self.cloud_grid, self.cloud_stamp, self.cloud_scan_pose = grid, m.stamp, pose
            self._fuse()
            gain += max(0, self._known_cells() - before) * grid.resolution ** 2
        return gain

    def _fuse(self) -> None:
        if self.robot_grid is None:
            self.robot_grid = slam_grid(self.robot_slam)
        cloud = self.cloud_grid
        if cloud is not None and self.cloud_stamp is not None and self.t - self.cloud_stamp > self.config.max_cloud_age:
            cloud = None
        self.fused = fuse(self.robot_grid, cloud)
        self._known = int(np.count_nonzero(self.fused.data >= 0))

    def _known_cells(self) -> int:
        return self._known if self.fused is not None else 0

    def _control(self) -> None:
        if self.fused is None:
            self.sim.command(0.0, 0.0)
            return
        v, w = self.sim.velocity
        out = self.navigator.step(self.fused, self._map_pose(), (v, w), goal=self.goal_map, t=self.t)
        self.nav_status, self.nav_reason = out.status, out.reason
        self.sim.command(out.vx, out.wz)

    # --- observation and info ------------------------------------------------------------------
    def _observation(self, action: int, gain_m2: float) -> np.ndarray:
        x, y = self._true_xy()
        p = self._map_pose()
        gx, gy = self.goal_map
        ranges, scan_range = self.last_scan if self.last_scan is not None else (None, self.config.robot_range)
        front = front_clearance(ranges, self.sim.lidar.angles, self.front_half_angle) if ranges is not None \
            else math.inf
        inputs = mdp.StateInputs(
            front_range=front, scan_range=scan_range, speed=self.sim.velocity[0],
            temperature=self.temperature.at(x, y), optimal_temperature=self.temperature.optimal,
            goal_distance=math.hypot(gx - p[0], gy - p[1]),
            goal_angle=math.atan2(gy - p[1], gx - p[0]) - p[2],
            distance_to_edge=self.network.distance_to_edge(x, y), network_range=self.network.range,
            known_fraction_near=known_fraction_near(self.fused, p[0], p[1], self.state_config.feature_radius)
            if self.fused is not None else 0.0,
            information_gain_m2=gain_m2,
            cloud_staleness=math.inf if self.cloud_stamp is None else self.t - self.cloud_stamp)
        self.last_state = mdp.build_state(inputs, self.state_config)
        return self.last_state

    def _info(self, action: int, terms: dict) -> dict:
        return {"t": self.t, "action": action, "true_front_range": self.last_full_front,
                "reward_terms": terms, "pose": self.sim.pose, "map_pose": self._map_pose(),
                "nav_status": self.nav_status.name if hasattr(self.nav_status, "name") else str(self.nav_status),
                "world": self.sim.world.name}

    @property
    def costs(self) -> EpisodeCosts:
        """The episode's running totals (:class:`EpisodeAccounting` keeps them)."""
        return self.accounting.costs

    def close(self):
        for sim in self.sims.values():
            sim.close()
        self.sims.clear()


# --- registered ids ------------------------------------------------------------------------------
ENV_IDS = {
    "OffloadNav-DeadEnd-v0": dict(worlds=["dead_end.yaml"]),
    "OffloadNav-Office-v0": dict(worlds=["office.yaml"]),
    "OffloadNav-OpenRoom-v0": dict(worlds=["open_room.yaml"]),
    "OffloadNav-Cylinders-v0": dict(worlds=["cylinders.yaml"]),
    "OffloadNav-OutOfRange-v0": dict(worlds=["out_of_range.yaml"]),
    # the training mixture: the thesis trained over a mixture of environments
    "OffloadNav-Mixed-v0": dict(worlds=["dead_end.yaml", "office.yaml", "open_room.yaml", "cylinders.yaml"]),
}


def make_env(env_id: str = "OffloadNav-DeadEnd-v0", **kwargs) -> OffloadNavEnv:
    """The env of a registered id; ``kwargs`` override EnvConfig fields or pass reward=/state=/... ."""
    if env_id not in ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}: one of {', '.join(ENV_IDS)}")
    config_keys = set(EnvConfig.__dataclass_fields__)
    overrides = {**ENV_IDS[env_id], **{k: v for k, v in kwargs.items() if k in config_keys}}
    others = {k: v for k, v in kwargs.items() if k not in config_keys}
    return OffloadNavEnv(EnvConfig(**overrides), **others)


def register_envs() -> None:
    for env_id in ENV_IDS:
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point="offload_nav.offload.env:make_env", kwargs={"env_id": env_id})


register_envs()
