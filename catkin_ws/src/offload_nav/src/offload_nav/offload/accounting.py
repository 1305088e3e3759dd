"""The offloading MDP's bookkeeping of one episode, with no ROS: costs, reward, the episode's end.

One object for the fast env (:class:`offload_nav.offload.env.OffloadNavEnv`) and the ROS graph
(:class:`offload_nav.ros.ros_env.NavigationEnvROS`): each measures a decision step its own way (the
env in-process, the graph from topics) and hands the same :class:`StepMeasures` here, so the reward,
the cost totals and the episode summary are computed once.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from offload_nav.offload import mdp
from offload_nav.offload.costs import CostConfig, EpisodeCosts, compute_energy, radio_energy


@dataclass
class StepMeasures:
    """What one decision step measured (see :class:`offload_nav.offload.mdp.StepOutcome` for the reward's part)."""
    action: int                         # where the step's scan was processed: mdp.ROBOT or mdp.CLOUD
    dt: float                           # sim s the decision was held
    link_up: bool                       # at the decision
    collisions: int                     # new collisions during the step
    goal_distance_before: float         # m, the robot's own estimate
    goal_distance_after: float
    scan_computation: float             # range x beams processed during the step
    cloud_result_gain_m2: float         # m^2 the fused map gained from cloud maps merged during the step
    capacity_ratio: float               # link capacity / capacity at the access point
    temperature: float
    optimal_temperature: float
    cloud_staleness: float              # s since the stamp of the last cloud map merged (inf: none)
    distance_from_cloud_scan: float     # m from where the newest merged cloud map's scan was taken
    nav_succeeded: bool                 # the navigator reports the goal reached
    nav_failed: bool                    # the navigator gave up
    sim_time: float                     # s since the episode started, at the step's end
    true_goal_distance: float           # m, from the true pose: judges success
    path_length: float                  # m driven since the episode started (true)
    cloud_maps: int = 0                 # cloud maps that reached the robot during the step
    bytes_up: int = 0                   # bytes the link carried since the episode started, robot -> cloud
    bytes_down: int = 0                 # ... cloud -> robot


@dataclass
class StepResult:
    arrived: bool                       # by the robot's own estimate (it cannot know the truth)
    reward: float
    terms: dict
    terminated: bool
    truncated: bool
    success: bool
    episode: Optional[dict]             # the episode's summary when it ended, else None


class EpisodeAccounting:
    """Per episode: :meth:`start`, then per decision :meth:`decide` (before acting) and :meth:`step`."""

    def __init__(self, reward: mdp.RewardConfig, state: mdp.StateConfig, costs: CostConfig, beams: int,
                 max_episode_time: float, goal_tolerance: float, success_radius: float, world: str):
        self.reward_config, self.state_config, self.cost_config = reward, state, costs
        self.beams, self.max_episode_time = beams, max_episode_time
        self.goal_tolerance, self.success_radius = goal_tolerance, success_radius
        self.world = world
        self.start()

    def start(self, world: Optional[str] = None) -> None:
        self.costs = EpisodeCosts()
        if world is not None:
            self.world = world

    def decide(self, action: int, link_up: bool) -> None:
        """The decision about to be acted on: a cloud query is counted (and whether the link was down)."""
        if action == mdp.CLOUD:
            self.costs.cloud_queries += 1
            self.costs.cloud_queries_link_down += int(not link_up)

    def step(self, m: StepMeasures, nav_reason: str = "") -> StepResult:
        c = self.costs
        # arrived: the robot's own estimate within goal_tolerance, or the navigator says so (its goal
        # tolerance may be tighter, and it may turn to a goal heading the MDP does not ask for)
        arrived = m.goal_distance_after <= self.goal_tolerance or m.nav_succeeded
        c.steps += 1
        c.collisions += int(m.collisions)
        c.scan_computation += m.scan_computation
        c.energy_compute_j += compute_energy(m.dt, m.action == mdp.CLOUD and m.link_up, self.cost_config)
        c.sim_time, c.path_length = m.sim_time, m.path_length
        c.cloud_maps_received += int(m.cloud_maps)
        c.bytes_up, c.bytes_down = int(m.bytes_up), int(m.bytes_down)
        c.energy_radio_j = radio_energy(c.bytes_up + c.bytes_down, self.cost_config)
        outcome = mdp.StepOutcome(
            action=m.action, dt=m.dt, collided=m.collisions > 0, goal_distance_before=m.goal_distance_before,
            goal_distance_after=m.goal_distance_after, scan_computation=m.scan_computation, beams=self.beams,
            cloud_result_gain_m2=m.cloud_result_gain_m2, capacity_ratio=m.capacity_ratio,
            temperature=m.temperature, optimal_temperature=m.optimal_temperature,
            cloud_staleness=m.cloud_staleness, distance_from_cloud_scan=m.distance_from_cloud_scan,
            reached_goal=arrived)
        reward, terms = mdp.compute_reward(outcome, self.reward_config, self.state_config.max_laser_range)
        terminated = arrived or m.nav_failed
        success = terminated and not m.nav_failed and m.true_goal_distance <= self.success_radius
        truncated = not terminated and m.sim_time >= self.max_episode_time - 1e-9
        episode = self.summary(success, m.true_goal_distance, m.nav_failed, nav_reason) \
            if terminated or truncated else None
        return StepResult(arrived, reward, terms, terminated, truncated, success, episode)

    def summary(self, success: bool, true_goal_distance: float, nav_failed: bool, nav_reason: str = "") -> dict:
        """What every episode reports: success (judged on the true pose), time to goal, costs."""
        d = self.costs.as_dict()
        d.update(world=self.world, success=bool(success), nav_failed=bool(nav_failed),
                 time_to_goal=self.costs.sim_time if success else math.nan,
                 final_goal_distance=true_goal_distance, nav_reason=nav_reason)
        return d
