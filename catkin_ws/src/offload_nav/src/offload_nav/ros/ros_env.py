"""``NavigationEnvROS``: the offloading MDP driven through the running ROS graph, as in the thesis.

The same observation (:class:`LiveState`, i.e. :func:`offload_nav.offload.mdp.build_state`) and reward
(:func:`offload_nav.offload.mdp.compute_reward`) as :class:`offload_nav.offload.env.OffloadNavEnv`, but every quantity
comes from topics of the live graph (``launch/offload_nav.launch`` with ``agent:=false``): reset calls
the simulator's, both SLAMs', the link's and the fusion's ``~reset`` services and sends the goal to
``move_base``; a step publishes ``scan_plan`` (as the offload agent does) and
waits ``decision_period`` seconds of sim time. The actions are the fast env's (``ranges``; a
:class:`offload_nav.offload.actions.ScanRange` too). A reset seeds the simulator's sensor and odometry
noise as the fast env seeds its own (:func:`offload_nav.offload.env.own_task_episode_seed`), so the same
seed starts both from the same scans.
Use it to check that a policy trained in the fast env behaves the same through ROS.
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Optional

import gymnasium as gym
import numpy as np
import rospy
from actionlib_msgs.msg import GoalStatus
from move_base_msgs.msg import MoveBaseAction, MoveBaseGoal
from std_srvs.srv import Trigger

from offload_nav.core.geometry import compose, inverse
from offload_nav.core.paths import resolve
from offload_nav.net.link_model import LinkConfig, effective_channel
from offload_nav.offload import mdp
from offload_nav.offload.accounting import EpisodeAccounting, StepMeasures
from offload_nav.offload.costs import CostConfig, EpisodeCosts
from offload_nav.offload.env import EnvConfig, own_task_episode_seed
from offload_nav.ros.action_client import SimpleActionClient
from offload_nav.ros.graph_counters import TOPICS, GraphCounters
from offload_nav.ros.live_state import LiveState
from offload_nav.ros.scan_plan import ScanPlanPublisher
from offload_nav.srv import ResetLink, ResetLinkRequest, ResetSim, ResetSimRequest
from offload_nav.world import load_world
from offload_nav.world.model import World


class NavigationEnvROS(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, world: World, config: Optional[EnvConfig] = None,
                 reward: Optional[mdp.RewardConfig] = None, state: Optional[mdp.StateConfig] = None,
                 costs: Optional[CostConfig] = None, link: Optional[LinkConfig] = None,
                 service_timeout: float = 30.0, **overrides):
        """``config`` (or EnvConfig fields as keywords): the fast env's options that apply to the graph:
        decision_period, max_episode_time, beams, robot_range, cloud_range, ranges, goal_tolerance and
        success_radius (the rest is the launch file's)."""
        self.world = world
        c = self.config = replace(config or EnvConfig(), **overrides) if overrides else (config or EnvConfig())
        self.decision_period, self.max_episode_time = c.decision_period, c.max_episode_time
        self.reward_config = (reward or mdp.RewardConfig()).resolved()
        self.state_config = state or mdp.StateConfig(max_laser_range=c.cloud_range)
        self.cost_config = costs or CostConfig()
        self.actions = c.action_set()
        self.capacity_at_ap = max(effective_channel(link or LinkConfig(), world.network).capacity(0.0), 1e-9)
        self.observation_space = gym.spaces.Box(mdp.STATE_LOW, mdp.STATE_HIGH, dtype=np.float32)
        self.action_space = gym.spaces.Discrete(self.actions.n)
        self.live = LiveState(self.state_config, optimal_temperature=world.temperature.optimal)
        self.accounting = EpisodeAccounting(self.reward_config, self.state_config, self.cost_config, c.beams,
                                            c.max_episode_time, c.goal_tolerance, c.success_radius, world.name)
        self.plan_pub = ScanPlanPublisher()
        self.counters = GraphCounters()
        self.resets = {}
        for name in ("robot_slam/reset", "cloud_slam/reset", "map_fusion/reset"):
            rospy.wait_for_service(name, timeout=service_timeout)
            self.resets[name] = rospy.ServiceProxy(name, Trigger)
        rospy.wait_for_service("cloud_link/reset", timeout=service_timeout)
        self.link_reset = rospy.ServiceProxy("cloud_link/reset", ResetLink)
        rospy.wait_for_service("jackal_sim/reset", timeout=service_timeout)
        self.sim_reset = rospy.ServiceProxy("jackal_sim/reset", ResetSim)
        self.move_base = SimpleActionClient("move_base", MoveBaseAction)
        if not self.move_base.wait_for_server(rospy.Duration(service_timeout)):
            raise RuntimeError("NavigationEnvROS: no move_base action server (is the navigator running?)")

    def _goal_map(self):
        """The world's goal in the map frame (jackal_sim puts map at the start pose)."""
        return compose(inverse(self.start), (self.world.goal[0], self.world.goal[1], 0.0))[:2]

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        if seed is None and not hasattr(self, "_seeded"):
            super().reset(seed=self.config.seed)       # as the fast env: its config's seed
        self._seeded = True
        self.episode_seed = own_task_episode_seed(self.np_random)
        self.plan_pub.publish(self.actions.plan(self.actions.on_board()))
        self.move_base.cancel_all_goals()
        res = self.sim_reset(ResetSimRequest(use_seed=True, seed=self.episode_seed))
        if not res.success:
            raise RuntimeError(f"NavigationEnvROS: jackal_sim/reset failed: {res.message}")
        for name, srv in self.resets.items():
            srv()
        self.link_reset(ResetLinkRequest(use_seed=True, seed=self.episode_seed))    # the fast env's losses
        self.start = self.world.start
        goal = MoveBaseGoal()
        goal.target_pose.header.frame_id = "map"
        goal.target_pose.header.stamp = rospy.Time.now()
        goal.target_pose.pose.position.x, goal.target_pose.pose.position.y = self._goal_map()
        goal.target_pose.pose.orientation.w = 1.0
        # else the last episode's cloud map would look fresh, and its link state and gains be the first state's
        self.live.new_episode(start=rospy.Time.now().to_sec())
        deadline = rospy.Time.now() + rospy.Duration(20.0)
        while self.live.robot_pose() is None or self.live.link is None:
            if rospy.Time.now() > deadline:
                raise RuntimeError(f"NavigationEnvROS: still waiting for {', '.join(self.live.missing())}")
            rospy.sleep(0.1)
        self.t0 = rospy.Time.now().to_sec()
        self.counters.start(self.t0)     # after the sim's reset: its teleport is not driven
        self.move_base.send_goal(goal)
        self.live.on_goal(goal.target_pose)
        self.accounting.start()
        self.cloud_scan_pose = None
        # the first decision comes with the first robot scan after the goal and the map features of the
        # episode's first map, as in the fast env
        while (self.counters.snapshot()["robot_scans"] == 0 or not self.live.features_seen) and \
                rospy.Time.now().to_sec() - self.t0 < self.decision_period:
            rospy.sleep(0.02)
        self.live.discard_gain()      # the first map's is no cloud result: the fast env's first state has 0
        obs, info = self.live.take_state(self.actions.plan(self.actions.on_board()), rospy.Time.now().to_sec())
        self.last_pose = info["pose"]
        return obs, info

    def step(self, action):
        plan = self.actions.plan(action)        # ValueError naming the valid actions
        before = self.counters.snapshot()
        pose0 = self.live.robot_pose() or self.last_pose
        d_before = math.hypot(self.live.goal[0] - pose0[0], self.live.goal[1] - pose0[1])
        link = self.live.link
        self.accounting.decide(plan.kind, link.up)
        self.plan_pub.publish(plan)
        rospy.sleep(self.decision_period)
        now = rospy.Time.now().to_sec()
        obs, info = self.live.take_state(plan, now)
        inputs = info["inputs"]
        pose = self.last_pose = info["pose"]
        after = self.counters.snapshot()
        d = {k: after[k] - before[k] for k in (*TOPICS, "scan_computation")}
        if d["cloud_maps"]:
            self.cloud_scan_pose = pose
        from_cloud = math.inf if self.cloud_scan_pose is None else \
            math.hypot(pose[0] - self.cloud_scan_pose[0], pose[1] - self.cloud_scan_pose[1])
        state = self.move_base.get_state()
        truth = after["truth"]
        link_now = self.live.link
        m = StepMeasures(
            action=plan.kind, dt=self.decision_period, link_up=link.up, collisions=d["collisions"],
            goal_distance_before=d_before, goal_distance_after=inputs.goal_distance,
            scan_computation=d["scan_computation"],
            cloud_result_gain_m2=inputs.information_gain_m2 if d["cloud_maps"] else 0.0,
            capacity_ratio=link.capacity_bps / self.capacity_at_ap, temperature=inputs.temperature,
            optimal_temperature=inputs.optimal_temperature, cloud_staleness=inputs.cloud_staleness,
            distance_from_cloud_scan=from_cloud, nav_succeeded=state == GoalStatus.SUCCEEDED,
            nav_failed=state in (GoalStatus.ABORTED, GoalStatus.REJECTED), sim_time=now - self.t0,
            true_goal_distance=math.inf if truth is None else
            math.hypot(truth[0] - self.world.goal[0], truth[1] - self.world.goal[1]),
            path_length=after["path_length"], cloud_maps=d["cloud_maps"],
            bytes_up=int(link_now.bytes_up), bytes_down=int(link_now.bytes_down))
        r = self.accounting.step(m)
        info.update(scan_range=plan.scan_range, offloading=plan.offloading, reward_terms=r.terms, link_up=link.up, arrived=r.arrived, nav_failed=m.nav_failed,
                    success=r.success, true_goal_distance=m.true_goal_distance)
        if r.episode is not None:
            info["episode"] = r.episode
            self.plan_pub.publish(self.actions.plan(self.actions.on_board()))
            self.move_base.cancel_all_goals()     # arrived by its own estimate: stop there, as the env does
        return obs, r.reward, r.terminated, r.truncated, info

    def warm_up(self, steps: int = 3) -> None:
        """A short throwaway episode offloading every step, for a freshly launched graph: cloud_slam
        builds its SLAM at its first scan (tf lookup, MRPT set-up), which would delay the first real
        episode's first cloud map (a shipped-policy episode then drove into the dead end: 54 s, not 44)."""
        self.reset()
        for _ in range(steps):
            self.step(self.actions.n - 1)

    @property
    def costs(self) -> EpisodeCosts:
        """The episode's running totals (:class:`EpisodeAccounting` keeps them)."""
        return self.accounting.costs


def make_ros_env(world_file: str, node_name: str = "offload_env", **overrides) -> NavigationEnvROS:
    """A :class:`NavigationEnvROS` on world file ``world_file`` (a name in worlds/ or a path), initialising
    this process as ROS node ``node_name`` (anonymous) if it is not one yet; ``overrides``: EnvConfig fields."""
    if not rospy.core.is_initialized():
        rospy.init_node(node_name, anonymous=True)
    env = NavigationEnvROS(load_world(resolve(world_file, "worlds")), **overrides)
    env.warm_up()
    return env
