"""The offload agent: runs any offloading policy on the live state and drives the cloud link.

At ``~decision_rate`` (sim time) it builds the state with :class:`LiveState` (the training env's own
:func:`offload_nav.offload.mdp.build_state`), asks the policy, publishes ``scan_range`` (std_msgs/Float32,
latched: the range of the scan this step processes, which the robot's clipper and cloud_link follow),
``offload_request`` (std_msgs/Bool, for cloud_link), ``~decision`` (offload_nav/OffloadDecision: action, state, scores, reason) and
``~markers`` (visualization_msgs/MarkerArray: the trajectory coloured by action, the access point and
its range, a text panel with the state and scores). A policy file that is missing, corrupt or made for
another state size or another number of actions than ``~ranges`` stops the node at start with a
message saying which. The actions are the thesis' two, or one per range of ``~ranges`` (or of the
policy file); ``oracle-range`` picks a range of its own each step.

Faults: while the link is down, ``link_state`` is older than ``~link_timeout`` or cloud_link reports the
cloud unavailable (``cloud_available`` false: no live cloud SLAM server), the policy is still asked but
the robot action is taken; the decision's reason starts with "link down: ..." or "cloud unavailable:
..." and a throttled warning says so; offloading decisions resume when the cloud is back. Restarted
mid-episode (respawn), the node picks the goal back up from the navigator's latched ``current_goal``,
the last action from ``link_state.offloading``, and the rest of the state from the live topics.
"""
from __future__ import annotations

import math
import time

import rospy
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from offload_nav.agents.policy_io import PolicyFileError
from offload_nav.core.params import ConfigError, from_mapping
from offload_nav.core.paths import resolve
from offload_nav.msg import OffloadDecision
from offload_nav.nodes import convert
from offload_nav.nodes.live_state import LiveState
from offload_nav.nodes.offload_request import OffloadRequest
from offload_nav.nodes.startup import run_node, shutdown_safe
from offload_nav.offload import mdp
from offload_nav.offload.actions import ActionSet, ScanRange
from offload_nav.offload.agent_config import OffloadAgentConfig
from offload_nav.offload.baselines import LearnedPolicy, make_policy
from offload_nav.world import load_world

COLORS = {mdp.ROBOT: ColorRGBA(0.2, 0.5, 1.0, 1.0), mdp.CLOUD: ColorRGBA(1.0, 0.55, 0.0, 1.0)}


class OffloadAgentNode:
    def __init__(self):
        name = rospy.get_name()
        self.config = c = from_mapping(OffloadAgentConfig, convert.private_params(), f"{name} ~params")
        self.world = load_world(resolve(c.world, "worlds"))
        self.policy = make_policy(c.policy, robot_range=c.robot_range, cloud_range=c.cloud_range,
                                  oracle_margin=c.oracle_margin)
        self.actions = self.action_set(c)
        self.state = LiveState(mdp.StateConfig(), optimal_temperature=self.world.temperature.optimal,
                               map_frame=c.map_frame, base_frame=c.base_frame, warn_period=c.warn_period)
        self.request = OffloadRequest()
        self.decision_pub = rospy.Publisher("~decision", OffloadDecision, queue_size=10)
        self.marker_pub = rospy.Publisher("~markers", MarkerArray, queue_size=1)
        self.last_plan = self.actions.plan(self.actions.on_board())
        self.trajectory: list[tuple[float, float, int]] = []
        self.decisions = {mdp.ROBOT: 0, mdp.CLOUD: 0}
        self.adopted = False        # the last action taken over from link_state.offloading (a restart)
        self.blocked = ""           # why the cloud cannot be queried, at the last decision
        rospy.Timer(rospy.Duration(1.0 / c.decision_rate), shutdown_safe(self.decide))
        rospy.loginfo("%s: policy %s at %.2f Hz; actions %s", name, self.policy.name, c.decision_rate,
                      ", ".join(self.actions.names()))

    def action_set(self, c: OffloadAgentConfig) -> ActionSet:
        """~ranges, else the policy file's, else the thesis' two; a policy trained on other ranges is refused."""
        source = f"{rospy.get_name()} ~ranges"
        actions = ActionSet(c.ranges or self.policy.ranges or (), c.robot_range, c.cloud_range, source=source)
        if isinstance(self.policy, LearnedPolicy):
            trained = ActionSet(self.policy.ranges or (), c.robot_range, c.cloud_range)
            if trained.ranges != actions.ranges:
                raise ConfigError(f"{source} = {list(actions.ranges)}: policy {self.policy.path} was trained on "
                                  f"{list(trained.ranges)}")
        return actions

    def adopt_link_state(self) -> None:
        """Once link_state is known: the last action is what cloud_link is doing (a restarted agent keeps
        the offloading state instead of switching it off), and offload_request says it (latched)."""
        link = self.state.link
        if self.adopted or link is None:
            return
        self.adopted = True
        self.last_plan = self.actions.plan(self.actions.n - 1 if link.offloading else self.actions.on_board())
        self.request.publish(self.last_plan)
        if link.offloading:
            rospy.loginfo("%s: cloud_link is offloading: continuing from the cloud action", rospy.get_name())

    def decide(self, _event) -> None:
        self.adopt_link_state()
        missing = self.state.missing()
        if missing:
            rospy.loginfo_throttle(self.config.warn_period, "%s: waiting for %s" % (rospy.get_name(),
                                                                                   ", ".join(missing)))
            return
        now = rospy.Time.now()
        state, info = self.state.take_state(self.last_plan, now.to_sec())
        t0 = time.perf_counter()
        try:
            choice = self.actions.check(self.policy.act(state, info))    # ValueError: not one of the actions
            plan = self.actions.plan(choice)
            scores, reason = self.policy.explain(state, info)
        except Exception as exc:  # a policy must never take the node down: fall back to the robot
            rospy.logerr_throttle(self.config.warn_period, f"{rospy.get_name()}: policy failed ({exc}); "
                                  "using robot computation")
            choice, scores, reason = self.actions.on_board(), [], f"policy error: {exc}"
            plan = self.actions.plan(choice)
        ms = (time.perf_counter() - t0) * 1e3
        name = self.actions.name(choice)
        blocked = self.state.cloud_blocked(now.to_sec(), self.config.link_timeout)
        if blocked:
            if plan.offloading:
                reason = f"{blocked}; robot computation (the policy chose {name}: {reason})"
                choice = self.actions.on_board()
                plan, name = self.actions.plan(choice), self.actions.name(choice)
            else:
                reason = f"{blocked}; robot computation ({reason})"
            rospy.logwarn_throttle(self.config.warn_period, f"{rospy.get_name()}: {blocked}: robot computation "
                                   "until the cloud is back")
        elif self.blocked:
            rospy.loginfo("%s: cloud reachable again (was: %s): the policy decides", rospy.get_name(), self.blocked)
        self.blocked = blocked
        self.last_plan = plan
        action = plan.kind
        self.decisions[action] += 1
        self.request.publish(plan)
        msg = OffloadDecision()
        msg.header.stamp, msg.header.frame_id = now, self.config.map_frame
        msg.action, msg.policy, msg.reason, msg.inference_ms = action, self.policy.name, reason, ms
        msg.scan_range, msg.choice_name = plan.scan_range, name
        msg.choice = -1 if isinstance(choice, ScanRange) else int(choice)
        msg.state_names, msg.state, msg.scores = list(mdp.STATE_NAMES), [float(v) for v in state], scores
        self.decision_pub.publish(msg)
        pose = info["pose"]
        self.trajectory.append((pose[0], pose[1], action))
        del self.trajectory[:-self.config.trajectory_points]
        self.marker_pub.publish(self.markers(now, pose, state, scores, reason, action, name))

    def markers(self, stamp, pose, state, scores, reason, action, name) -> MarkerArray:
        frame = self.config.map_frame
        out = MarkerArray()
        traj = Marker(type=Marker.LINE_STRIP, action=Marker.ADD, ns="trajectory", id=0)
        traj.header.frame_id, traj.header.stamp = frame, stamp
        traj.pose.orientation.w, traj.scale.x = 1.0, 0.06
        for x, y, a in self.trajectory:
            traj.points.append(Point(x, y, 0.05))
            traj.colors.append(COLORS[a])
        traj.color = COLORS[action]
        out.markers.append(traj)
        net = self.world.network
        if net is not None:
            # the access point lives in the world frame (jackal_sim publishes world -> map)
            ring = Marker(type=Marker.LINE_STRIP, action=Marker.ADD, ns="network_range", id=0)
            ring.header.frame_id, ring.header.stamp = "world", stamp
            ring.pose.orientation.w, ring.scale.x = 1.0, 0.04
            ring.color = ColorRGBA(0.9, 0.3, 0.9, 0.6)
            for k in range(73):
                a = 2 * math.pi * k / 72
                ring.points.append(Point(net.access_point[0] + net.range * math.cos(a),
                                         net.access_point[1] + net.range * math.sin(a), 0.03))
            out.markers.append(ring)
        text = Marker(type=Marker.TEXT_VIEW_FACING, action=Marker.ADD, ns="panel", id=0)
        text.header.frame_id, text.header.stamp = frame, stamp
        text.pose.position.x, text.pose.position.y, text.pose.position.z = pose[0], pose[1], 1.5
        text.pose.orientation.w, text.scale.z = 1.0, 0.25
        text.color = COLORS[action]
        lines = [f"{self.policy.name}: {name.upper()}  ({reason})"]
        if scores:
            lines.append("scores: " + "  ".join(f"{n}={s:.3f}" for n, s in zip(self.actions.names(), scores)))
        lines += [f"{n} = {v:+.2f}" for n, v in zip(mdp.STATE_NAMES, state)]
        lines.append(f"decisions: robot {self.decisions[mdp.ROBOT]}, cloud {self.decisions[mdp.CLOUD]}")
        text.text = "\n".join(lines)
        out.markers.append(text)
        return out


def main() -> None:
    run_node("offload_agent", OffloadAgentNode, extra_errors=(PolicyFileError,))
