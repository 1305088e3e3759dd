"""Messages with their arrays as numpy arrays (``rospy.numpy_msg``): one buffer (de)serialised where plain
rospy handles a Python number per element (a 20 000-beam scan or a 200 000-cell map costs ms to tens of
ms per pass). Same type and md5 on the wire, so every subscriber takes them."""
from __future__ import annotations

import numpy as np
from nav_msgs.msg import OccupancyGrid
from rospy.numpy_msg import numpy_msg
from sensor_msgs.msg import LaserScan

NumpyOccupancyGrid = numpy_msg(OccupancyGrid)
"""nav_msgs/OccupancyGrid with ``data`` an int8 array; publish it as :func:`wire_array` (``grid_convert.cells``)."""

NumpyLaserScan = numpy_msg(LaserScan)
"""sensor_msgs/LaserScan with ``ranges`` and ``intensities`` float32 arrays; publish them as :func:`wire_array`."""


class WireArray(np.ndarray):
    """A flat array genpy's numpy serialiser can write: it calls ``tostring``, which numpy 2 removed
    (ROS Noetic's generated code predates it)."""

    def tostring(self) -> bytes:
        return self.tobytes()


def wire_array(data, dtype) -> np.ndarray:
    """``data`` (any shape, a list, or a received message's read-only array) flat as ``dtype`` for a
    numpy message to publish; not copied when already contiguous of that dtype."""
    return np.ascontiguousarray(data, dtype=dtype).reshape(-1).view(WireArray)
