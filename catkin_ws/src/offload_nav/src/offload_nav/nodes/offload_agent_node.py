"""The offload agent: runs any offloading policy on the live state and drives the cloud link.

At ``~decision_rate`` (sim time) it builds the state with :class:`LiveState` (the training env's own
:func:`offload_nav.offload.mdp.build_state`), asks the policy, publishes ``scan_plan`` (offload_nav/ScanPlan,
latched: the robot's range and whether and at which range the scan is offloaded, one message that the
robot's clipper and cloud_link follow), ``~decision`` (offload_nav/OffloadDecision: action, state, scores, reason) and
``~markers`` (visualization_msgs/MarkerArray: the trajectory coloured by action, the access point and
its range, a text panel with the state and scores: white on a plate tinted by the action, beside the
robot (up and right), sized to the world unless ``~panel_text_size`` says). A policy file that is missing, corrupt or made for
another state size or another number of actions than ``~ranges`` stops the node at start with a
message saying which. The actions are the thesis' two, or one per range of ``~ranges`` (or of the
policy file); ``oracle-range`` picks a range of its own each step.

Faults: while the link is down, ``link_state`` is older than ``~link_timeout`` or cloud_link reports the
cloud unavailable (``cloud_available`` false: no live cloud SLAM server), the policy is still asked but
the robot action is taken; the decision's reason starts with "link down: ..." or "cloud unavailable:
..." and a throttled warning says so; offloading decisions resume when the cloud is back. Restarted
mid-episode (respawn), the node picks the goal back up from the navigator's latched ``current_goal``,
the last action from ``link_state.offloading``, and the rest of the state from the live topics.

Each decision is explained (:func:`offload_nav.offload.explain.explain_decision`): the reason names the
state features that pushed the policy's choice most, ``~decision`` carries the score margin and those
features' names, values and attributions (gradient x input; a rule-based policy gives its rule, margin
NaN), and the text panel shows them.

The operator (:mod:`offload_nav.offload.operator`): an ``offload_nav/OperatorCommand`` on ``~operator``
or a call of the service ``~set_operator`` (offload_nav/SetOperator, same fields, answers ``accepted``
and ``message``) forces robot (the robot's own scan) or cloud (the longest range) for ``duration`` s of
sim time (0: until released), or releases the override. A bad command (unknown action, a negative,
non-finite or above ``~max_override`` duration, an overlong reason) is refused with the reason (a
warning for the topic, the service's answer) and changes nothing. From the next decision on, while the
override holds, the agent takes the operator's action and the decision's reason starts with
"operator:" (the policy is still asked: its choice is in ``policy_choice`` and the reason); faults
still win (a forced cloud with the link down or the cloud unavailable is the robot action, the reason
says so). Expired or released, the policy decides again (logged). Every decision on which the override
disagreed with the policy is appended to ``~corrections_log`` (JSONL, :mod:`offload_nav.offload.corrections`:
the state, the policy's action and scores, the operator's action, sim time, world, an episode key that
changes with the goal) and, at the next decision, its outcome: the step's reward (the env's
:func:`offload_nav.offload.mdp.compute_reward` with the default reward and link configs, from what the
node sees: the goal distance, the scans processed on ``scan_local`` and ``cloud/scan``, the cloud maps
merged, the link's capacity), the collisions during it (``collision``) and the next state; a new goal
or the node's shutdown ends a pending correction's step with its reward unknown.
"""
from __future__ import annotations

import math
import os
import threading
import time
from typing import Optional

import rospy
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from offload_nav.agents.errors import PolicyFileError
from offload_nav.core.params import ConfigError, from_mapping
from offload_nav.core.paths import resolve, under_ros_home
from offload_nav.msg import OffloadDecision, OperatorCommand as OperatorCommandMsg
from offload_nav.offload import mdp
from offload_nav.offload.actions import ActionSet, ScanRange
from offload_nav.offload.agent_config import OffloadAgentConfig
from offload_nav.offload.baselines import LearnedPolicy, make_policy
from offload_nav.offload.corrections import CorrectionLog
from offload_nav.offload.explain import explain_decision
from offload_nav.offload.operator import (CorrectionRecorder, OperatorCommand, OperatorCommandError,
                                          OperatorOverride, action_index)
from offload_nav.ros import convert
from offload_nav.ros.live_state import LiveState
from offload_nav.ros.markers import text_panel
from offload_nav.ros.scan_plan import ScanPlanPublisher
from offload_nav.ros.startup import run_node, shutdown_safe
from offload_nav.ros.step_meter import StepMeter
from offload_nav.srv import SetOperator, SetOperatorResponse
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
        self.plan_pub = ScanPlanPublisher()
        self.decision_pub = rospy.Publisher("~decision", OffloadDecision, queue_size=10)
        self.marker_pub = rospy.Publisher("~markers", MarkerArray, queue_size=1)
        self.last_plan = self.actions.plan(self.actions.on_board())
        self.trajectory: list[tuple[float, float, int]] = []
        self.decisions = {mdp.ROBOT: 0, mdp.CLOUD: 0}
        self.adopted = False        # the last action taken over from link_state.offloading (a restart)
        self.blocked = ""           # why the cloud cannot be queried, at the last decision
        self.waiting = ""           # the inputs missing at the last decision (logged when they change)
        self.logged_override = None  # the override whose corrections were announced (later ones: DEBUG)
        if hasattr(self.policy, "state_config"):
            self.policy.state_config = self.state.config     # the explanations' units
        self.override = OperatorOverride(c.max_override)
        self.operator_lock = threading.Lock()      # the topic and service threads vs the decision timer
        self.log_path = self.corrections_path(c.corrections_log)
        try:
            log = CorrectionLog(self.log_path) if self.log_path else None
        except OSError as exc:      # its folder cannot be made: say which param
            raise ConfigError(f"{name} ~corrections_log = {self.log_path}: {exc}") from None
        self.recorder = CorrectionRecorder(log, world=self.world.name, source="ros", state_names=mdp.STATE_NAMES)
        self.meter = StepMeter(self.world) if self.log_path else None
        self.goal: Optional[tuple[float, float]] = None
        self.episode = ""
        self.episodes = 0
        rospy.Subscriber("~operator", OperatorCommandMsg, self.on_operator, queue_size=10)
        rospy.Service("~set_operator", SetOperator, self.on_set_operator)
        rospy.on_shutdown(self.on_shutdown)
        rospy.Timer(rospy.Duration(1.0 / c.decision_rate), shutdown_safe(self.decide))
        rospy.loginfo("%s: policy %s at %.2f Hz; actions %s; operator corrections to %s", name, self.policy.name,
                      c.decision_rate, ", ".join(self.actions.names()), self.log_path or "nowhere (not recorded)")

    @staticmethod
    def corrections_path(value: str) -> str:
        """~corrections_log as an absolute path: a relative one under ROS_HOME (~/.ros); '' stays ''."""
        if not value.strip():
            return ""
        return str(under_ros_home(value))

    # --- the operator ------------------------------------------------------------------------
    def take_command(self, action: str, duration: float, reason: str) -> str:
        """The override takes the command (OperatorCommandError: refused, nothing changed); logged."""
        with self.operator_lock:
            text = self.override.command(OperatorCommand(action, duration, reason), rospy.Time.now().to_sec())
        rospy.loginfo("%s: operator %s", rospy.get_name(), text)
        return text

    def on_operator(self, msg) -> None:
        try:
            self.take_command(msg.action, msg.duration, msg.reason)
        except OperatorCommandError as exc:
            rospy.logwarn("%s: operator command on %s refused: %s", rospy.get_name(),
                          rospy.resolve_name("~operator"), exc)

    def on_set_operator(self, req):
        try:
            return SetOperatorResponse(True, self.take_command(req.action, req.duration, req.reason))
        except OperatorCommandError as exc:
            rospy.logwarn("%s: operator command refused: %s", rospy.get_name(), exc)
            return SetOperatorResponse(False, str(exc))

    def on_shutdown(self) -> None:
        # a correction whose step the shutdown cut short: its outcome is what is known of it
        with self.operator_lock:
            if self.recorder.pending is not None and self.meter is not None:
                self.recorder.outcome(None, self.meter.collisions(), None, done=False)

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
        the offloading state instead of switching it off), and scan_plan says it (latched)."""
        link = self.state.link
        if self.adopted or link is None:
            return
        self.adopted = True
        self.last_plan = self.actions.plan(self.actions.n - 1 if link.offloading else self.actions.on_board())
        self.plan_pub.publish(self.last_plan)
        if link.offloading:
            rospy.loginfo("%s: cloud_link is offloading: continuing from the cloud action", rospy.get_name())

    def decide(self, _event) -> None:
        self.adopt_link_state()
        missing = ", ".join(self.state.missing())
        if missing != self.waiting:
            if missing:
                rospy.loginfo("%s: waiting for %s", rospy.get_name(), missing)
            else:
                rospy.logdebug("%s: all inputs received: deciding", rospy.get_name())
            self.waiting = missing
        if missing:
            return
        now = rospy.Time.now()
        t = now.to_sec()
        state, info = self.state.take_state(self.last_plan, t)
        t0 = time.perf_counter()
        explanation = None
        try:
            choice = self.actions.check(self.policy.act(state, info))    # ValueError: not one of the actions
            plan = self.actions.plan(choice)
            try:
                explanation = explain_decision(self.policy, state, info, action_names=self.actions.names(),
                                               config=self.state.config)
                scores, reason = explanation.scores, explanation.text
                if getattr(getattr(self.policy, "model", None), "output", "") == "logits":
                    scores = [float(v) for v in self.policy.model.probabilities(state)]   # PPO: as documented
            except Exception as exc:  # an explanation that fails must not change the decision
                rospy.logwarn_throttle(self.config.warn_period, f"{rospy.get_name()}: no explanation ({exc})")
                explanation = None
                scores, reason = self.policy.explain(state, info)
        except Exception as exc:  # a policy must never take the node down: fall back to the robot
            rospy.logerr_throttle(self.config.warn_period, f"{rospy.get_name()}: policy failed ({exc}); "
                                  "using robot computation")
            choice, scores, reason = self.actions.on_board(), [], f"policy error: {exc}"
            plan = self.actions.plan(choice)
        ms = (time.perf_counter() - t0) * 1e3
        policy_choice = choice
        with self.operator_lock:
            self.close_step(state, info, t)         # the outcome of a corrected step that just ended
            choice, operator = self.override.apply(policy_choice, self.actions, t)
            ended = self.override.take_ended()
        if ended and not ended.startswith("released"):     # a release was logged as the command came
            rospy.loginfo("%s: operator override %s: back to the policy", rospy.get_name(), ended)
        policy_reason = reason
        if operator is not None:
            reason = f"{operator} ({policy_reason})"
            plan = self.actions.plan(choice)
        name = self.actions.name(choice)
        blocked = self.state.cloud_blocked(t, self.config.link_timeout)
        if blocked:
            if plan.offloading:
                if operator is not None:     # faults win over the operator too, and the reason says so
                    reason = f"{operator}, but {blocked}: robot computation ({policy_reason})"
                else:
                    reason = f"{blocked}; robot computation (the policy chose {name}: {reason})"
                choice = self.actions.on_board()
                plan, name = self.actions.plan(choice), self.actions.name(choice)
            elif operator is None:
                reason = f"{blocked}; robot computation ({reason})"
            rospy.logwarn_throttle(self.config.warn_period, f"{rospy.get_name()}: {blocked}: robot computation "
                                   "until the cloud is back")
        elif self.blocked:
            rospy.loginfo("%s: cloud reachable again (was: %s): the policy decides", rospy.get_name(), self.blocked)
        self.blocked = blocked
        self.last_plan = plan
        if operator is not None:
            # the action taken, not the one asked for: a forced cloud a fault made robot is no correction
            self.record_correction(state, policy_choice, scores, choice, t, reason)
        action = plan.kind
        self.decisions[action] += 1
        self.plan_pub.publish(plan)
        msg = OffloadDecision()
        msg.header.stamp, msg.header.frame_id = now, self.config.map_frame
        msg.action, msg.policy, msg.reason, msg.inference_ms = action, self.policy.name, reason, ms
        msg.scan_range, msg.choice_name = plan.scan_range, name
        msg.choice = -1 if isinstance(choice, ScanRange) else int(choice)
        msg.state_names, msg.state, msg.scores = list(mdp.STATE_NAMES), [float(v) for v in state], scores
        msg.policy_choice = -1 if isinstance(policy_choice, ScanRange) else int(policy_choice)
        msg.operator_override = operator is not None
        msg.margin = explanation.margin if explanation is not None else math.nan
        features = explanation.features if explanation is not None else []
        msg.top_features = [f.name for f in features]
        msg.top_values = [float(f.value) for f in features]
        msg.top_attributions = [float(f.attribution) for f in features]
        self.decision_pub.publish(msg)
        pose = info["pose"]
        self.trajectory.append((pose[0], pose[1], action))
        del self.trajectory[:-self.config.trajectory_points]
        self.marker_pub.publish(self.markers(now, pose, state, scores, reason, action, name, explanation))

    # --- corrections -------------------------------------------------------------------------
    def episode_key(self) -> str:
        """A key that changes with the goal: "<world>/<node>/<pid>-<n>" (a new goal, a new episode)."""
        goal = self.state.goal
        if goal != self.goal:
            self.goal, self.episodes = goal, self.episodes + 1
            self.episode = f"{self.world.name}{rospy.get_name()}/{os.getpid()}-{self.episodes}"
        return self.episode

    def close_step(self, state, info, t: float) -> None:
        """At a decision: the outcome of the corrected step that just ended (if one is pending), and the
        meter started on the new step. A new goal ends the pending step's episode (reward unknown)."""
        previous = self.episode
        episode = self.episode_key()
        if self.meter is None:
            return
        if self.recorder.pending is not None:
            if episode != previous:
                self.recorder.outcome(None, self.meter.collisions(), None, done=True)
            else:
                reward, done = self.meter.reward(self.last_plan, info["inputs"], info["pose"], t,
                                                 self.config.goal_tolerance, self.state.cloud_stamp)
                self.recorder.outcome(reward, self.meter.collisions(), state, done=done)
        self.meter.start(t, info["inputs"], info["pose"], self.state)

    def record_correction(self, state, policy_choice, scores, choice, t: float, reason: str) -> None:
        p, o = action_index(policy_choice, self.actions), action_index(choice, self.actions)
        if p is None or o is None:      # a range of its own: not an action a policy can learn
            return
        with self.operator_lock:
            try:
                cid = self.recorder.decision(state, self.policy.name, p, scores, o, self.actions.names(), t,
                                             reason, episode=self.episode)
            except OSError as exc:      # a full disk must not stop the robot deciding
                rospy.logerr_throttle(self.config.warn_period, f"{rospy.get_name()}: corrections log "
                                      f"{self.log_path}: {exc}")
                return
        if cid is not None:
            held = self.override.held
            if held is not self.logged_override:     # once per override; each one at DEBUG
                self.logged_override = held
                rospy.loginfo("%s: the override corrects the policy: corrections recorded to %s (%d so far)",
                              rospy.get_name(), self.log_path, self.recorder.corrections)
            else:
                rospy.logdebug("%s: correction %s recorded (%d so far)", rospy.get_name(), cid,
                               self.recorder.corrections)

    def markers(self, stamp, pose, state, scores, reason, action, name, explanation=None) -> MarkerArray:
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
        held = self.override.held
        if held is not None:
            left = self.override.remaining(stamp.to_sec())
            lines = [f"OPERATOR: {name.upper()} " + ("until released" if math.isinf(left) else f"{left:.0f} s more")
                     + (f" ({held.reason})" if held.reason else ""), f"{self.policy.name}: {reason}"]
        else:
            lines = [f"{self.policy.name}: {name.upper()}  ({reason})"]
        if scores:
            margin = explanation.margin if explanation is not None else math.nan
            lines.append("scores: " + "  ".join(f"{n}={s:.3f}" for n, s in zip(self.actions.names(), scores))
                         + (f"  margin {margin:.3f}" if math.isfinite(margin) else ""))
        if explanation is not None and explanation.features:
            lines.append("why: " + ", ".join(f"{f.name} {f.attribution:+.2f}" if math.isfinite(f.attribution)
                                             else f.name for f in explanation.features))
        lines += [f"{n} = {v:+.2f}" for n, v in zip(mdp.STATE_NAMES, state)]
        lines.append(f"decisions: robot {self.decisions[mdp.ROBOT]}, cloud {self.decisions[mdp.CLOUD]}")
        size = self.panel_size()
        # beside the robot, not over it nor on its left-right line: up and right of it
        out.markers += text_panel(lines, (pose[0] + 2 * size, pose[1] + 2 * size), frame, stamp, size, COLORS[action])
        return out

    def panel_size(self) -> float:
        if self.config.panel_text_size > 0:
            return self.config.panel_text_size
        xmin, ymin, xmax, ymax = self.world.bounds
        return max(xmax - xmin, ymax - ymin) / 60.0


def main() -> None:
    run_node("offload_agent", OffloadAgentNode, extra_errors=(PolicyFileError,))
