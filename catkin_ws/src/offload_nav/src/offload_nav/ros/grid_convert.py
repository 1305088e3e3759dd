"""nav_msgs/OccupancyGrid <-> :class:`offload_nav.core.grid.Grid` at the node boundary."""
from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import Pose
from nav_msgs.msg import MapMetaData, OccupancyGrid

from offload_nav.core.grid import Grid
from offload_nav.ros.numpy_wire import NumpyOccupancyGrid, wire_array

_ROTATION_TOL = 1e-6


def cells(data) -> np.ndarray:
    """``data`` (any shape, or a received message's read-only array) as flat int8 cells for a
    :data:`NumpyOccupancyGrid` to publish; not copied when already contiguous int8."""
    return wire_array(data, np.int8)


def _check_unrotated(q) -> None:
    """Raises ValueError unless ``q`` is the identity rotation. An all-zero quaternion (a default-
    constructed message) is taken as the identity, as rviz does."""
    values = (q.x, q.y, q.z, q.w)
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"origin orientation {values} is not finite")
    if all(v == 0.0 for v in values):
        return
    norm = math.sqrt(sum(v * v for v in values))
    if abs(q.x) > _ROTATION_TOL * norm or abs(q.y) > _ROTATION_TOL * norm or abs(q.z) > _ROTATION_TOL * norm:
        raise ValueError(f"origin is rotated (orientation x={q.x:g} y={q.y:g} z={q.z:g} w={q.w:g}); "
                         "only axis-aligned grids are supported")


def grid_from_msg(msg: OccupancyGrid) -> Grid:
    """The grid of ``msg``; ValueError when the message is malformed (data length != width * height,
    resolution not > 0, rotated origin, values outside -1 and 0..100). ``msg.data`` may be a tuple/list
    (plain rospy) or an int8 array (``rospy.numpy_msg``); the array is not copied."""
    info = msg.info
    w, h, res = int(info.width), int(info.height), float(info.resolution)
    n = len(msg.data)
    if n != w * h:
        raise ValueError(f"data has {n} cells but width * height = {w} * {h} = {w * h}")
    if not (math.isfinite(res) and res > 0.0):
        raise ValueError(f"resolution is {res}: must be > 0")
    p = info.origin.position
    if not (math.isfinite(p.x) and math.isfinite(p.y)):
        raise ValueError(f"origin position ({p.x}, {p.y}) is not finite")
    _check_unrotated(info.origin.orientation)
    data = msg.data
    if isinstance(data, np.ndarray):
        arr = data.astype(np.int8, copy=False)
    elif isinstance(data, (bytes, bytearray)):
        arr = np.frombuffer(data, dtype=np.int8)
    else:
        arr = np.asarray(data, dtype=np.int16)
        if arr.size and (arr.min() < -128 or arr.max() > 127):
            raise ValueError("data has values outside int8")
        arr = arr.astype(np.int8)
    return Grid(arr.reshape(h, w), res, float(p.x), float(p.y))


def _origin_pose(grid: Grid) -> Pose:
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = grid.origin_x, grid.origin_y, 0.0
    pose.orientation.w = 1.0
    return pose


def metadata(grid: Grid, stamp) -> MapMetaData:
    """nav_msgs/MapMetaData of ``grid``; ``map_load_time`` = ``stamp``."""
    info = MapMetaData()
    info.map_load_time = stamp
    info.resolution = grid.resolution
    info.width, info.height = grid.width, grid.height
    info.origin = _origin_pose(grid)
    return info


def grid_to_msg(grid: Grid, stamp, frame: str) -> OccupancyGrid:
    """nav_msgs/OccupancyGrid of ``grid`` with ``header.stamp`` = ``stamp``, ``header.frame_id`` = ``frame``,
    as a :data:`NumpyOccupancyGrid` (publish it on a publisher of that class; the cells are a copy)."""
    msg = NumpyOccupancyGrid()
    msg.header.stamp = stamp
    msg.header.frame_id = frame
    msg.info = metadata(grid, stamp)
    msg.data = cells(np.array(grid.data, dtype=np.int8))
    return msg
