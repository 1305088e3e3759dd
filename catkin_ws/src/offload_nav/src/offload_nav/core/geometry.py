"""Poses, angles and quaternions: the package's one copy of this maths, with no ROS.

2D poses are (x, y, yaw) tuples; 3D poses are (position, quaternion) with quaternions as (x, y, z, w),
the order of ROS messages and pybullet. :mod:`offload_nav.ros.convert` wraps these for
geometry_msgs.
"""
from __future__ import annotations

import math
from typing import Optional

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Pose3 = tuple[Vec3, Quat]
IDENTITY: Quat = (0.0, 0.0, 0.0, 1.0)


# --- 2D ------------------------------------------------------------------------------------------

def wrap_angle(a: float) -> float:
    """``a`` in (-pi, pi]."""
    return math.atan2(math.sin(a), math.cos(a))


def compose(a, b) -> tuple[float, float, float]:
    """a (+) b for 2D poses (x, y, yaw): pose b given in frame a, expressed in a's parent frame."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], wrap_angle(a[2] + b[2]))


def inverse(a) -> tuple[float, float, float]:
    """The 2D pose p with compose(a, p) = identity."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], -a[2])


# --- quaternions ---------------------------------------------------------------------------------

def yaw_to_quat(yaw: float) -> Quat:
    """The rotation by ``yaw`` about z."""
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def quat_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """The yaw (rotation about z) of a quaternion; for a tilted one, the yaw of its ZYX angles."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def planar_yaw(q: Quat, tolerance: float = 1e-9) -> Optional[float]:
    """The yaw of a unit quaternion that rotates about z only (x and y within ``tolerance`` of 0),
    else None."""
    x, y, z, w = q
    if abs(x) > tolerance or abs(y) > tolerance:
        return None
    return 2.0 * math.atan2(z, w)


def rpy_to_quat(roll: float, pitch: float, yaw: float) -> Quat:
    """Fixed-axis roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll), as SDF and URDF) as (x, y, z, w)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def quat_mul(a: Quat, b: Quat) -> Quat:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def quat_rotate(q: Quat, v: Vec3) -> Vec3:
    """v rotated by q, i.e. q v q*."""
    x, y, z, w = q
    # v + 2w (u x v) + 2 u x (u x v), with u the vector part of q.
    tx, ty, tz = 2 * (y * v[2] - z * v[1]), 2 * (z * v[0] - x * v[2]), 2 * (x * v[1] - y * v[0])
    return (v[0] + w * tx + y * tz - z * ty,
            v[1] + w * ty + z * tx - x * tz,
            v[2] + w * tz + x * ty - y * tx)


def quat_to_matrix(q: Quat) -> tuple[Vec3, Vec3, Vec3]:
    """Rotation matrix (rows) of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
            (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
            (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)))


# --- 3D ------------------------------------------------------------------------------------------

def compose_3d(parent: Pose3, child: Pose3) -> Pose3:
    """The child pose (given in the parent's frame) in the parent's parent frame."""
    (p, q), (cp, cq) = parent, child
    r = quat_rotate(q, cp)
    m = quat_mul(q, cq)
    n = math.sqrt(sum(c * c for c in m))   # keep unit length against rounding drift
    return ((p[0] + r[0], p[1] + r[1], p[2] + r[2]), (m[0] / n, m[1] / n, m[2] / n, m[3] / n))
