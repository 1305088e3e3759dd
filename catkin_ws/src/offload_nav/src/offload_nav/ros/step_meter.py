"""What one decision step of the offload agent did, for a corrected step's outcome (see
:mod:`offload_nav.nodes.offload_agent_node`): the env's reward as far as the node can see it."""
from __future__ import annotations

import math
import threading
from typing import Optional

import numpy as np
import rospy
from sensor_msgs.msg import LaserScan

from offload_nav.msg import Collision
from offload_nav.net.link_model import LinkConfig, effective_channel
from offload_nav.offload import mdp
from offload_nav.offload.costs import scan_computation
from offload_nav.ros.live_state import LiveState


class StepMeter:
    """What a decision step did, for a corrected step's reward (the env's, as far as the node sees it):
    the scans processed on ``scan_local`` and ``cloud/scan`` (range x beams), the collisions on
    ``collision``, the cloud maps merged (map_features' stamp of the newest one), the link's capacity
    against the access point's (the default LinkConfig with the world's network)."""

    def __init__(self, world):
        self.lock = threading.Lock()
        self.computation, self.beams, self.collision_count = 0.0, 720, 0
        self.reward_config, self.state_config = mdp.RewardConfig().resolved(), mdp.StateConfig()
        net = world.network
        self.capacity_at_ap = effective_channel(LinkConfig(), net).capacity(0.0) if net is not None else 0.0
        self.cloud_scan_pose = None
        self.t0, self.inputs0, self.computation0, self.collisions0 = 0.0, None, 0.0, 0
        self.capacity_ratio, self.cloud_stamp = 0.0, None
        rospy.Subscriber("scan_local", LaserScan, self.on_scan, queue_size=5)
        rospy.Subscriber("cloud/scan", LaserScan, self.on_scan, queue_size=5)
        rospy.Subscriber("collision", Collision, self.on_collision, queue_size=10)

    def on_scan(self, msg) -> None:
        if math.isfinite(msg.range_max) and msg.ranges:
            with self.lock:
                self.computation += scan_computation(msg.range_max, len(msg.ranges))
                self.beams = len(msg.ranges)

    def on_collision(self, _msg) -> None:
        with self.lock:
            self.collision_count += 1

    def start(self, t: float, inputs, pose, live: LiveState) -> None:
        """A step starts at sim time ``t`` from ``inputs`` (mdp.StateInputs) at ``pose``."""
        with self.lock:
            self.t0, self.inputs0, self.computation0, self.collisions0 = t, inputs, self.computation, \
                self.collision_count
        link = live.link
        self.capacity_ratio = link.capacity_bps / self.capacity_at_ap if link is not None and self.capacity_at_ap > 0 \
            else 0.0
        stamp = live.cloud_stamp
        if stamp is not None and stamp != self.cloud_stamp:
            self.cloud_scan_pose = pose         # a cloud map merged during the last step: scanned about here
        self.cloud_stamp = stamp

    def collisions(self) -> int:
        """Collisions since the step started."""
        with self.lock:
            return self.collision_count - self.collisions0

    def reward(self, plan, inputs, pose, t: float, goal_tolerance: float, cloud_stamp: Optional[float]
               ) -> tuple[Optional[float], bool]:
        """The step's reward (None before any step started) and whether it reached the goal; ``inputs``,
        ``pose``, ``cloud_stamp``: at the step's end."""
        if self.inputs0 is None:
            return None, False
        with self.lock:
            computation = self.computation - self.computation0
            collided = self.collision_count > self.collisions0
        reached = inputs.goal_distance <= goal_tolerance
        merged = cloud_stamp is not None and cloud_stamp != self.cloud_stamp     # a cloud map came in
        from_cloud = 0.0 if merged else math.inf if self.cloud_scan_pose is None else \
            math.hypot(pose[0] - self.cloud_scan_pose[0], pose[1] - self.cloud_scan_pose[1])
        outcome = mdp.StepOutcome(
            action=plan.kind, dt=t - self.t0, collided=collided, goal_distance_before=self.inputs0.goal_distance,
            goal_distance_after=inputs.goal_distance, scan_computation=computation, beams=self.beams,
            cloud_result_gain_m2=inputs.information_gain_m2 if merged else 0.0,
            capacity_ratio=self.capacity_ratio, temperature=inputs.temperature,
            optimal_temperature=inputs.optimal_temperature, cloud_staleness=inputs.cloud_staleness,
            distance_from_cloud_scan=from_cloud, reached_goal=reached)
        reward, _ = mdp.compute_reward(outcome, self.reward_config, self.state_config.max_laser_range)
        return (reward if np.isfinite(reward) else None), reached
