"""rviz markers: the world (obstacles, start, goal, the access point's range) and the navigator's current goal."""
from __future__ import annotations

import math

from geometry_msgs.msg import Point, Quaternion
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from offload_nav.ros import convert
from offload_nav.world.model import Box, Cylinder, Sphere, World

OBSTACLE = ColorRGBA(0.55, 0.55, 0.6, 0.9)
GOAL = ColorRGBA(0.1, 0.8, 0.2, 0.9)
START = ColorRGBA(0.2, 0.4, 1.0, 0.9)
ACCESS_POINT = ColorRGBA(0.9, 0.3, 0.9, 0.8)
USER_GOAL = ColorRGBA(1.0, 0.85, 0.1, 1.0)     # yellow: not the world's green goal


def _marker(frame: str, ns: str, mid: int, kind: int, color: ColorRGBA) -> Marker:
    m = Marker()
    m.header.frame_id = frame
    m.ns, m.id, m.type, m.action = ns, mid, kind, Marker.ADD
    m.color = color
    m.pose.orientation.w = 1.0
    return m


def world_markers(world: World, frame: str) -> MarkerArray:
    out = MarkerArray()
    for i, ob in enumerate(world.obstacles):
        if isinstance(ob, Box):
            m = _marker(frame, "obstacles", i, Marker.CUBE, OBSTACLE)
            m.scale.x, m.scale.y, m.scale.z = ob.size
            m.pose.orientation = Quaternion(*ob.orientation)
        elif isinstance(ob, Cylinder):
            m = _marker(frame, "obstacles", i, Marker.CYLINDER, OBSTACLE)
            m.scale.x = m.scale.y = 2 * ob.radius
            m.scale.z = ob.length
            m.pose.orientation = Quaternion(*ob.orientation)
        elif isinstance(ob, Sphere):
            m = _marker(frame, "obstacles", i, Marker.SPHERE, OBSTACLE)
            m.scale.x = m.scale.y = m.scale.z = 2 * ob.radius
        else:
            continue
        m.pose.position.x, m.pose.position.y, m.pose.position.z = ob.center
        out.markers.append(m)
    goal = _marker(frame, "goal", 0, Marker.CYLINDER, GOAL)
    goal.pose.position.x, goal.pose.position.y, goal.pose.position.z = world.goal[0], world.goal[1], 0.05
    goal.scale.x, goal.scale.y, goal.scale.z = 0.4, 0.4, 0.1
    start = _marker(frame, "start", 0, Marker.ARROW, START)
    start.pose.position.x, start.pose.position.y = world.start[0], world.start[1]
    start.pose.orientation = Quaternion(0.0, 0.0, math.sin(world.start[2] / 2), math.cos(world.start[2] / 2))
    start.scale.x, start.scale.y, start.scale.z = 0.6, 0.1, 0.1
    out.markers += [goal, start]
    if world.network is not None:
        ap = world.network.access_point
        circle = _marker(frame, "access_point_range", 0, Marker.LINE_STRIP, ACCESS_POINT)
        circle.scale.x = 0.05
        for k in range(73):
            a = 2 * math.pi * k / 72
            circle.points.append(Point(ap[0] + world.network.range * math.cos(a),
                                       ap[1] + world.network.range * math.sin(a), 0.02))
        dot = _marker(frame, "access_point", 0, Marker.SPHERE, ACCESS_POINT)
        dot.pose.position.x, dot.pose.position.y, dot.pose.position.z = ap[0], ap[1], 0.5
        dot.scale.x = dot.scale.y = dot.scale.z = 0.3
        out.markers += [circle, dot]
    return out


def goal_markers(x: float, y: float, yaw: float, frame: str, stamp, text_size: float) -> MarkerArray:
    """The navigator's current goal: an arrow at (x, y) pointing along ``yaw`` and a label
    "goal (x, y)" above it, in ``frame``; the arrow is scaled with the label."""
    arrow = _marker(frame, "goal", 0, Marker.ARROW, USER_GOAL)
    arrow.pose.position.x, arrow.pose.position.y, arrow.pose.position.z = x, y, 0.1
    arrow.pose.orientation = convert.yaw_to_quaternion(yaw)
    arrow.scale.x, arrow.scale.y, arrow.scale.z = 2.0 * text_size, 0.3 * text_size, 0.3 * text_size
    label = _marker(frame, "goal", 1, Marker.TEXT_VIEW_FACING, USER_GOAL)
    label.pose.position.x, label.pose.position.y, label.pose.position.z = x, y + 1.2 * text_size, 0.5
    label.scale.z = text_size
    label.text = f"goal ({x:.2f}, {y:.2f})"
    out = MarkerArray(markers=[arrow, label])
    for m in out.markers:
        m.header.stamp = stamp
    return out


def goal_cleared(frame: str, stamp) -> MarkerArray:
    """Deletes the goal's markers (the goal ended)."""
    out = MarkerArray()
    for mid in (0, 1):
        m = _marker(frame, "goal", mid, Marker.ARROW, USER_GOAL)
        m.action, m.header.stamp = Marker.DELETE, stamp
        out.markers.append(m)
    return out


# rviz's text: a line is about this many text heights apart, a character about this wide (DejaVu Sans)
LINE_PITCH = 1.05
CHAR_WIDTH = 0.45


def text_panel(lines: list[str], corner: tuple[float, float], frame: str, stamp, size: float,
               tint: ColorRGBA, ns: str = "panel", z: float = 1.5) -> list[Marker]:
    """White text of ``size`` m on a dark plate tinted with ``tint``, its bottom-left corner at ``corner``
    (x, y in ``frame``): legible over any map (rviz draws marker text without a background)."""
    width = CHAR_WIDTH * size * max((len(line) for line in lines), default=1) + size
    height = LINE_PITCH * size * max(1, len(lines)) + size
    cx, cy = corner[0] + width / 2, corner[1] + height / 2
    plate = _marker(frame, ns, 1, Marker.CUBE, ColorRGBA(0.15 * tint.r, 0.15 * tint.g, 0.15 * tint.b, 0.85))
    plate.pose.position.x, plate.pose.position.y, plate.pose.position.z = cx, cy, z - 0.05
    plate.scale.x, plate.scale.y, plate.scale.z = width, height, 0.01
    text = _marker(frame, ns, 0, Marker.TEXT_VIEW_FACING, ColorRGBA(1.0, 1.0, 1.0, 1.0))
    text.pose.position.x, text.pose.position.y, text.pose.position.z = cx, cy, z
    text.scale.z = size
    text.text = "\n".join(lines)
    for m in (plate, text):
        m.header.stamp = stamp
    return [text, plate]
