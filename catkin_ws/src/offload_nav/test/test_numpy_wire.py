"""Scans relayed as arrays (cloud_link): the bytes on the wire are plain rospy's."""
import math
from io import BytesIO

import numpy as np
import pytest

pytest.importorskip("sensor_msgs")
from sensor_msgs.msg import LaserScan  # noqa: E402

from offload_nav.core.scan_codec import scan_message_bytes  # noqa: E402
from offload_nav.nodes.cloud_link_node import prepare_scan  # noqa: E402
from offload_nav.ros.numpy_wire import NumpyLaserScan  # noqa: E402


def plain_scan(ranges, intensities=(), range_max=12.0):
    msg = LaserScan()
    msg.header.frame_id, msg.header.seq = "laser", 7
    msg.header.stamp.secs, msg.header.stamp.nsecs = 12, 345
    msg.angle_min, msg.angle_increment = -math.pi, 2 * math.pi / len(ranges)
    msg.range_min, msg.range_max = 0.15, range_max
    msg.ranges, msg.intensities = list(ranges), list(intensities)
    return msg


def wire(msg) -> bytes:
    buf = BytesIO()
    msg.serialize(buf)
    return buf.getvalue()


RANGES = [0.5, 1.1, 1.2, 3.0, float("inf"), float("nan"), float("-inf"), 11.9]


@pytest.mark.parametrize("intensities", [(), tuple(float(i) for i in range(len(RANGES)))])
def test_a_received_scan_relays_with_plain_rospys_bytes(intensities):
    sent = wire(plain_scan(RANGES, intensities))
    received = NumpyLaserScan().deserialize(sent)
    assert isinstance(received.ranges, np.ndarray) and not received.ranges.flags.writeable
    size = prepare_scan(received, math.inf)
    assert wire(received) == sent
    assert size == scan_message_bytes(RANGES, 12.0)


def test_a_scan_clipped_to_the_step_range_is_the_plain_clipped_scan():
    received = NumpyLaserScan().deserialize(wire(plain_scan(RANGES)))
    size = prepare_scan(received, 1.2)
    clipped = [r if not r >= 1.2 else float("inf") for r in RANGES]
    assert wire(received) == wire(plain_scan(clipped, range_max=1.2))
    assert size == scan_message_bytes(clipped, 1.2) < scan_message_bytes(RANGES, 12.0)
    # a longer step range leaves the scan's own
    again = NumpyLaserScan().deserialize(wire(plain_scan(RANGES)))
    prepare_scan(again, 30.0)
    assert again.range_max == pytest.approx(12.0)
    assert wire(again) == wire(plain_scan(RANGES))


def test_a_plain_scan_is_taken_too():
    msg = plain_scan(RANGES)
    prepare_scan(msg, math.inf)
    assert wire(msg) == wire(plain_scan(RANGES))
