"""LiveState.cloud_blocked: why the offload agent must take the robot action (link down, stale
link_state, no live cloud server); checked without a master."""
from types import SimpleNamespace

import pytest

pytest.importorskip("rospy")
pytest.importorskip("tf2_ros")
LinkState = pytest.importorskip("offload_nav.msg").LinkState
from offload_nav.nodes.live_state import LiveState  # noqa: E402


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
