"""``OffloadNavEnv``: the offloading MDP on the real components, in-process, without ROS.

Per episode: a world (from a list) and its task (:func:`offload_nav.offload.task.sample_task`), the
launch file's nodes in one process (:class:`offload_nav.offload.graph.InProcessGraph`: simulator,
clippers, both SLAMs, the cloud link, fusion, navigator), the state of
:func:`offload_nav.offload.mdp.build_state` and the bookkeeping of
:class:`offload_nav.offload.accounting.EpisodeAccounting` (costs, eq. 2.6's reward, the episode's end).

One step is one offloading decision, held for ``decision_period`` sim seconds. The actions are the
thesis' two (0: robot, 1: cloud) or, with ``ranges``, one per scan range
(:class:`offload_nav.offload.actions.ActionSet`); a privileged baseline may also step with a
:class:`offload_nav.offload.actions.ScanRange`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Optional

import gymnasium as gym
import numpy as np

from offload_nav.core.params import ConfigError, param, validate
from offload_nav.core.paths import resolve
from offload_nav.core.scan import front_clearance
from offload_nav.nav.navigator import NavigatorConfig, NavStatus
from offload_nav.net.link_model import LinkConfig
from offload_nav.offload import mdp
from offload_nav.offload.actions import ActionSet
from offload_nav.offload.accounting import EpisodeAccounting, StepMeasures
from offload_nav.offload.costs import CostConfig, EpisodeCosts
from offload_nav.offload.diagnosis import EpisodeRecorder
from offload_nav.offload.graph import InProcessGraph
from offload_nav.offload.map_features import known_fraction_near
from offload_nav.offload.task import sample_task
from offload_nav.sim.jackal_sim import JackalSim, SimConfig
from offload_nav.slam.grid_slam import GridSlam, SlamConfig
from offload_nav.world import load_world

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
    ranges: list = param([], "Scan ranges the policy chooses among, m, increasing (one action each): those "
                         "within robot_range are mapped on board, longer ones are cloud queries at that range; "
                         "[] = the thesis' two actions, [robot_range, cloud_range]")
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
    map_source: str = param("slam", "The planner's map: slam (the robot's and the cloud's SLAM maps fused: the "
                            "offloading MDP) or true (the world's exact grid and the true pose, no SLAM, nothing "
                            "offloaded: the true-map reference)", choices=("slam", "true"))

    def __post_init__(self):
        validate(self, "EnvConfig")
        if not self.worlds:
            raise ConfigError("EnvConfig: parameter 'worlds': give at least one world file")
        self.action_set()      # fails here on a bad list

    def action_set(self) -> ActionSet:
        return ActionSet(self.ranges, self.robot_range, self.cloud_range, source="EnvConfig: parameter 'ranges'")


def draw_episode_seed(rng: np.random.Generator) -> int:
    """A reset's last draw: the seed of the episode's sensor and odometry noise (the link's is it + 1)."""
    return int(rng.integers(2 ** 31))


def own_task_episode_seed(rng: np.random.Generator) -> int:
    """The episode seed :meth:`OffloadNavEnv.reset` draws from ``rng`` with one world and the world's own
    task (nothing randomised): after the world index. The ROS env draws the same, so a reset seed gives
    the graph's simulator the fast env's noise, and the first 12 m scan, which decides the route round a
    dead end, is the same scan in both."""
    rng.integers(1)
    return draw_episode_seed(rng)


class OffloadNavEnv(gym.Env):
    """The offloading MDP (see the module docstring and :mod:`offload_nav.offload.mdp`)."""
    metadata = {"render_modes": []}
    observation_names = mdp.STATE_NAMES

    def __init__(self, config: Optional[EnvConfig] = None, reward: Optional[mdp.RewardConfig] = None,
                 state: Optional[mdp.StateConfig] = None, costs: Optional[CostConfig] = None,
                 link: Optional[LinkConfig] = None, navigator: Optional[NavigatorConfig] = None,
                 slam: Optional[SlamConfig] = None, diagnostics: bool = False, **overrides):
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
        self.observation_space = gym.spaces.Box(mdp.STATE_LOW, mdp.STATE_HIGH, dtype=np.float32)
        self.actions = c.action_set()
        self.action_space = gym.spaces.Discrete(self.actions.n)
        self.graph = InProcessGraph(c, GridSlam(replace(base_slam, method=c.slam_method)),
                                    GridSlam(replace(base_slam, method=c.cloud_slam_method)), self.link_config,
                                    self.navigator_config, self.cost_config, self.front_half_angle)
        self._episode_seed = c.seed
        self.accounting = EpisodeAccounting(self.reward_config, self.state_config, self.cost_config, c.beams,
                                            c.max_episode_time, c.goal_tolerance, c.success_radius,
                                            self.worlds[0].name)
        # per-step records for evaluate's episode reasons and pictures: a plan per step, so off in training
        self.recorder = EpisodeRecorder() if diagnostics else None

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
        sim = self._sim_for(index)
        task = sample_task(sim, c, rng)
        self.start, self.goal_world, self.network, self.temperature = task.start, task.goal, task.network, \
            task.temperature
        if "start" in options:
            self.start = tuple(float(v) for v in options["start"])
        if "goal" in options:
            self.goal_world = tuple(float(v) for v in options["goal"][:2])
        episode_seed = self.episode_seed = draw_episode_seed(rng)
        g = self.graph
        g.start(sim, self.start, self.goal_world, self.network, self.temperature, episode_seed)
        if self.recorder is not None:
            self.recorder.start(self.start, g.goal_map, g.navigator.dwa.config.max_vel_x, g.navigator.planner.config)
        self.capacity_at_ap = max(g.link.model.channel.capacity(0.0), 1e-9)
        self.accounting.start(sim.world.name)
        # the first snapshot: the robot's first scan, so the planner starts with a map
        g.set_plan(self.actions.plan(self.actions.on_board()))
        self._advance(until=sim.dt * 2.01 * max(1, sim._steps_per_scan))
        obs = self._observation(mdp.ROBOT, gain_m2=0.0)
        return obs, self._info(mdp.ROBOT, {})

    # --- the step ------------------------------------------------------------------------------
    def step(self, action):
        action = self.actions.check(action)       # ValueError naming the valid actions
        plan = self.actions.plan(action)
        c = self.config
        g = self.graph
        d_before = g.goal_distance()
        known_before = g.known_cells()
        link_state = g.link.state_at(*g.true_xy())
        self.accounting.decide(plan.kind, link_state.up)
        g.set_plan(plan)
        cloud_gain = self._advance(until=g.t + c.decision_period)
        gain_cells = max(0, g.known_cells() - known_before)
        res = g.fused.resolution if g.fused is not None else 0.05
        obs = self._observation(plan.kind, gain_m2=gain_cells * res * res)
        x, y = g.true_xy()
        from_cloud_scan = math.inf
        if g.cloud_scan_pose is not None:
            p = g.map_pose()
            from_cloud_scan = math.hypot(p[0] - g.cloud_scan_pose[0], p[1] - g.cloud_scan_pose[1])
        carried, measured = g.link.model.bytes_carried, self.measured
        m = StepMeasures(
            action=plan.kind, dt=c.decision_period, link_up=link_state.up, collisions=measured["collisions"],
            goal_distance_before=d_before, goal_distance_after=g.goal_distance(),
            scan_computation=measured["scan_computation"], cloud_result_gain_m2=cloud_gain,
            capacity_ratio=link_state.capacity_bps / self.capacity_at_ap, temperature=self.temperature.at(x, y),
            optimal_temperature=self.temperature.optimal,
            cloud_staleness=math.inf if g.cloud_stamp is None else g.t - g.cloud_stamp,
            distance_from_cloud_scan=from_cloud_scan,
            nav_succeeded=g.nav_status == NavStatus.SUCCEEDED,
            nav_failed=g.nav_status in (NavStatus.FAILED, NavStatus.NO_PATH), sim_time=g.t,
            true_goal_distance=math.hypot(g.sim.x - self.goal_world[0], g.sim.y - self.goal_world[1]),
            path_length=g.sim.distance_travelled, cloud_maps=measured["cloud_maps"],
            bytes_up=carried["up"], bytes_down=carried["down"])
        r = self.accounting.step(m, g.nav_reason)
        info = self._info(action if isinstance(action, int) else plan.kind, r.terms)
        info.update(arrived=r.arrived, success=r.success, true_goal_distance=m.true_goal_distance,
                    nav_failed=m.nav_failed, nav_reason=g.nav_reason, link_up=link_state.up,
                    scan_range=plan.scan_range, offloading=plan.offloading)
        if self.recorder is not None:
            info["diagnostics"] = self.recorder.record(
                g.t, g.sim.pose, g.map_pose(), info["nav_status"], g.nav_reason, self.costs.collisions,
                g.sim.distance_travelled, g.fused, g.navigator.costmap, g.nav_plan)
            if r.episode is not None:
                self.recorder.finish(g.navigator.costmap)
        if r.episode is not None:
            info["episode"] = r.episode
        return obs, r.reward, r.terminated, r.truncated, info

    # --- observation and info ------------------------------------------------------------------
    def _advance(self, until: float) -> float:
        """Runs the graph with its plan held until sim time ``until``; its SLAM CPU goes to the costs."""
        gain, self.measured = self.graph.advance(until)
        self.costs.robot_slam_cpu_s += self.measured["robot_slam_cpu_s"]
        self.costs.cloud_slam_cpu_s += self.measured["cloud_slam_cpu_s"]
        return gain

    def _observation(self, action: int, gain_m2: float) -> np.ndarray:
        g = self.graph
        x, y = g.true_xy()
        p = g.map_pose()
        gx, gy = g.goal_map
        ranges, scan_range = g.last_scan if g.last_scan is not None else (None, self.config.robot_range)
        front = front_clearance(ranges, g.sim.lidar.angles, self.front_half_angle) if ranges is not None \
            else math.inf
        inputs = mdp.StateInputs(
            front_range=front, scan_range=scan_range, speed=g.sim.velocity[0],
            temperature=self.temperature.at(x, y), optimal_temperature=self.temperature.optimal,
            goal_distance=math.hypot(gx - p[0], gy - p[1]),
            goal_angle=math.atan2(gy - p[1], gx - p[0]) - p[2],
            distance_to_edge=self.network.distance_to_edge(x, y), network_range=self.network.range,
            known_fraction_near=known_fraction_near(g.fused, p[0], p[1], self.state_config.feature_radius)
            if g.fused is not None else 0.0,
            information_gain_m2=gain_m2,
            cloud_staleness=math.inf if g.cloud_stamp is None else g.t - g.cloud_stamp)
        self.last_state = mdp.build_state(inputs, self.state_config)
        return self.last_state

    def _info(self, action: int, terms: dict) -> dict:
        g = self.graph
        return {"t": g.t, "action": action, "true_front_range": g.last_full_front,
                "reward_terms": terms, "pose": g.sim.pose, "map_pose": g.map_pose(),
                "nav_status": g.nav_status.name if hasattr(g.nav_status, "name") else str(g.nav_status),
                "world": g.sim.world.name}

    # the graph's state, for callers of the env (evaluate's trajectories, tests)
    t = property(lambda self: self.graph.t, doc="Sim seconds since the episode's start.")
    sim = property(lambda self: self.graph.sim, doc="The episode's simulator.")
    link = property(lambda self: self.graph.link, doc="The episode's cloud link.")
    fused = property(lambda self: self.graph.fused, doc="The fused map the planner uses.")
    trajectory = property(lambda self: self.graph.trajectory, doc="(x, y, action) per decision, world frame.")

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
    # the scan range as the decision: 1.2 m on board, 4 m or 12 m in the cloud
    "OffloadNav-Mixed-3Range-v0": dict(worlds=["dead_end.yaml", "office.yaml", "open_room.yaml", "cylinders.yaml"],
                                       ranges=[1.2, 4.0, 12.0]),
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
