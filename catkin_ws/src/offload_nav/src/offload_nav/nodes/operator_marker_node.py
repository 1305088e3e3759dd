"""operator_marker: an interactive marker on the robot in rviz, whose menu overrides the offload agent.

Right-click the ring over the robot (rviz's Interact tool, the "Operator" InteractiveMarkers display on
``operator_marker/update``): force cloud / force robot, each for 10 s, 30 s or until released, or
release. Each entry calls the agent's ``~set_operator`` (offload_nav/SetOperator) and logs its answer;
the marker's label follows the agent's ``~decision`` (who decides, and the action).

Separate from the agent so the agent's decisions never wait on rviz's feedback and only this node needs
interactive_markers; the marker lives in ``~base_frame`` with a zero stamp, so rviz keeps it on the
robot through tf (no tf listener here). Params (:class:`OperatorMarkerConfig`): ``agent``
(offload_agent), ``base_frame``, ``reason``, ``service_timeout``.
"""
from __future__ import annotations

import functools

import rospy
from interactive_markers.interactive_marker_server import InteractiveMarkerServer
from interactive_markers.menu_handler import MenuHandler
from visualization_msgs.msg import InteractiveMarker, InteractiveMarkerControl, Marker

from offload_nav.core.params import from_mapping
from offload_nav.msg import OffloadDecision
from offload_nav.offload.agent_config import OperatorMarkerConfig
from offload_nav.ros import convert
from offload_nav.ros.startup import run_node
from offload_nav.srv import SetOperator

SERVER = "operator_marker"      # the topics operator_marker/update, /feedback, /update_full
MARKER = "operator"
DURATIONS = (("10 s", 10.0), ("30 s", 30.0), ("until released", 0.0))


class OperatorMarkerNode:
    def __init__(self):
        self.config = c = from_mapping(OperatorMarkerConfig, convert.private_params(), f"{rospy.get_name()} ~params")
        self.service_name = rospy.resolve_name(f"{c.agent}/set_operator")
        self.set_operator = rospy.ServiceProxy(self.service_name, SetOperator)
        self.server = InteractiveMarkerServer(SERVER)
        self.menu = MenuHandler()
        for action in ("cloud", "robot"):
            top = self.menu.insert(f"force {action}")
            for label, duration in DURATIONS:
                self.menu.insert(label, parent=top, callback=functools.partial(self.send, action, duration))
        self.menu.insert("release", callback=functools.partial(self.send, "release", 0.0))
        self.label = ""
        self.show("operator: right-click")
        rospy.Subscriber(f"{c.agent}/decision", OffloadDecision, self.on_decision, queue_size=1)
        rospy.loginfo("%s: menu on %s/update, commands to %s", rospy.get_name(), rospy.resolve_name(SERVER),
                      self.service_name)

    def marker(self, label: str) -> InteractiveMarker:
        m = InteractiveMarker()
        # a zero stamp makes rviz re-read base_frame's pose every frame: the marker follows the robot
        m.header.frame_id, m.header.stamp = self.config.base_frame, rospy.Time(0)
        m.name, m.description, m.scale = MARKER, label, 2.0     # the scale sizes the label
        m.pose.orientation.w = 1.0
        ring = Marker(type=Marker.CYLINDER)
        ring.pose.position.z, ring.pose.orientation.w = 0.6, 1.0
        ring.scale.x = ring.scale.y = 0.7
        ring.scale.z = 0.05
        ring.color.r, ring.color.g, ring.color.b, ring.color.a = 0.9, 0.3, 0.9, 0.6
        control = InteractiveMarkerControl(name="menu", interaction_mode=InteractiveMarkerControl.MENU,
                                           always_visible=True, description="operator")
        control.markers.append(ring)
        m.controls.append(control)
        return m

    def show(self, label: str) -> None:
        if label == self.label:
            return
        self.label = label
        self.server.insert(self.marker(label))
        self.menu.apply(self.server, MARKER)
        self.server.applyChanges()

    def on_decision(self, msg) -> None:
        who = "OPERATOR" if msg.operator_override else "policy"
        self.show(f"{who}: {msg.choice_name} (right-click)")

    def send(self, action: str, duration: float, _feedback) -> None:
        try:
            self.set_operator.wait_for_service(timeout=self.config.service_timeout)
            res = self.set_operator(action, duration, self.config.reason)
        except (rospy.ROSException, rospy.ServiceException) as exc:
            rospy.logwarn("%s: %s %s not sent: %s unreachable (%s)", rospy.get_name(), action,
                          f"{duration:g} s" if duration else "", self.service_name, exc)
            return
        (rospy.loginfo if res.accepted else rospy.logwarn)("%s: %s", rospy.get_name(), res.message)


def main() -> None:
    run_node("operator_marker", OperatorMarkerNode)
