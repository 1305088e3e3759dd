"""LiveState.cloud_blocked: why the offload agent must take the robot action (link down, stale
link_state, no live cloud server); checked without a master."""
from types import SimpleNamespace

import pytest

pytest.importorskip("rospy")
pytest.importorskip("tf2_ros")
LinkState = pytest.importorskip("offload_nav.msg").LinkState
from offload_nav.ros.live_state import LiveState  # noqa: E402


def blocked(link, received=10.0, now=11.0, timeout=3.0):
    return LiveState.cloud_blocked(SimpleNamespace(link=link, link_received=received), now, timeout)


def link(**fields):
    msg = LinkState(up=True, cloud_available=True, distance=5.0, distance_to_edge=10.0)
    for k, v in fields.items():
        setattr(msg, k, v)
    return msg


def test_nothing_blocks_a_healthy_link():
    assert blocked(link()) == ""


def test_reasons_name_the_fault():
    assert blocked(None, None).startswith("link down: no link_state")
    assert blocked(link(), received=10.0, now=14.0).startswith("link down: no link_state for 4.0 s")
    assert blocked(link(up=False, distance_to_edge=-2.5)) == "link down: 2.5 m beyond the access point's range"
    assert "a link fault" in blocked(link(up=False))
    assert blocked(link(cloud_available=False)).startswith("cloud unavailable: ")
    # the link being down says more than the cloud being unreachable through it
    assert blocked(link(up=False, cloud_available=False)).startswith("link down")


def test_a_new_episode_ignores_the_previous_episodes_link_features_and_pose():
    """NavigationEnvROS resets the graph, then calls new_episode(start): link_state, map_features and a
    map -> base_link tf stamped before ``start`` are the previous episode's (the robot was at its goal)
    and must not make the first state."""
    import rospy

    saved = rospy.rostime.is_rostime_initialized(), rospy.rostime._rostime_current
    rospy.rostime.set_rostime_initialized(True)
    rospy.rostime._set_rostime(rospy.Time.from_sec(100.5))      # sim time, as under /clock
    try:
        _check_new_episode(rospy, LiveState)
    finally:
        rospy.rostime.set_rostime_initialized(saved[0])
        rospy.rostime._rostime_current = saved[1]


def _check_new_episode(rospy, LiveState):
    import threading

    from geometry_msgs.msg import TransformStamped
    from offload_nav.msg import MapFeatures

    tf = TransformStamped()
    tf.transform.rotation.w = 1.0
    live = LiveState.__new__(LiveState)
    live.lock, live.goal, live.cloud_stamp, live.gain_m2, live.known_fraction_near = threading.Lock(), None, None, 0, 0
    live.map_frame, live.base_frame = "map", "base_link"
    live.tf_buffer = SimpleNamespace(lookup_transform=lambda *a: tf)
    live.episode_start, live.link, live.link_received = -float("inf"), link(), 90.0
    live.new_episode(start=100.0)
    assert live.link is None and live.link_received is None and not live.features_seen

    def stamped(msg, t):
        msg.header.stamp = rospy.Time.from_sec(t)
        return msg

    live.on_link(stamped(link(distance_to_edge=-3.0), 99.9))
    assert live.link is None
    live.on_features(stamped(MapFeatures(known_fraction_near=0.9, information_gain=5.0, cloud_map_age=1.0), 99.8))
    assert (live.features_seen, live.gain_m2, live.known_fraction_near, live.cloud_stamp) == (False, 0, 0, None)
    tf.header.stamp = rospy.Time.from_sec(99.7)
    tf.transform.translation.x = 12.0
    assert live.robot_pose() is None
    fresh = link()
    live.on_link(stamped(fresh, 100.1))
    assert live.link is fresh and live.link_received == 100.5
    live.on_features(stamped(MapFeatures(known_fraction_near=0.2, information_gain=1.5, cloud_map_age=float("inf")),
                             100.2))
    assert (live.features_seen, live.gain_m2, live.known_fraction_near) == (True, 1.5, pytest.approx(0.2))
    live.discard_gain()
    assert live.gain_m2 == 0.0
    tf.header.stamp = rospy.Time.from_sec(100.3)
    tf.transform.translation.x = 0.0
    assert live.robot_pose() == (0.0, 0.0, 0.0)
