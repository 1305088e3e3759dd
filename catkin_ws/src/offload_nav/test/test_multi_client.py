"""The grid_slam node's multi-client parameters and its skipped-scan counter, without a master;
jackal_sim's follow mode and scan-rate parameters. The graph behaviour: test/graph/two_robots.test
and test/graph/load.test."""
from __future__ import annotations

import pytest

from offload_nav.core.params import ConfigError, from_mapping
from offload_nav.sim.jackal_sim import JackalSim, SimConfig
from offload_nav.slam.node_config import GridSlamNodeConfig

from support.helpers import wall_world


def test_clients_default_to_single_robot_mode():
    c = GridSlamNodeConfig()
    assert c.clients == [] and c.client_names() == []
    assert c.client_scan_topic == "cloud/scan" and c.client_namespace == "cloud_slam"


def test_client_names_are_normalised_and_checked():
    c = from_mapping(GridSlamNodeConfig, {"clients": ["robot1", "/robot2/", "fleet/robot3"]}, "test")
    assert c.client_names() == ["robot1", "robot2", "fleet/robot3"]
    assert c.client_frame_prefix.format(client="robot1") == "robot1/"
    for bad in (["robot1", "/robot1"], [""], ["1robot"], ["robot one"], [3]):
        with pytest.raises(ConfigError, match="clients"):
            from_mapping(GridSlamNodeConfig, {"clients": bad}, "test")
    with pytest.raises(ConfigError, match="client_frame_prefix"):
        from_mapping(GridSlamNodeConfig, {"client_frame_prefix": "{robot}/"}, "test")
    with pytest.raises(ConfigError, match="clients"):
        from_mapping(GridSlamNodeConfig, {"clients": "robot1"}, "test")


def test_seq_tracker_counts_gaps_per_publisher():
    pytest.importorskip("rospy")
    from offload_nav.nodes.grid_slam_node import SeqTracker
    t = SeqTracker()
    assert t.update("/a", 5) == 0          # the first message from a publisher: nothing known before it
    assert t.update("/a", 6) == 0
    assert t.update("/a", 10) == 3         # 7, 8, 9 never reached the callback
    assert t.update("/b", 100) == 0        # another publisher: its own count
    assert t.update("/a", 11) == 0
    assert t.update("/a", 1) == 0          # the publisher restarted: a new count
    assert t.update("/a", 3) == 1


def test_publish_clock_defaults_on_and_sim_unchanged():
    assert SimConfig().publish_clock is True
    a, b = JackalSim(wall_world(), SimConfig()), JackalSim(wall_world(), SimConfig(publish_clock=False))
    try:
        for _ in range(30):
            ra, rb = a.step(), b.step()
            assert ra.time == rb.time and (ra.scan is None) == (rb.scan is None)
    finally:
        a.close()
        b.close()


@pytest.mark.parametrize("update_rate, scan_rate, expected", [(50.0, 10.0, 10.0), (200.0, 40.0, 40.0),
                                                              (50.0, 40.0, 50.0), (40.0, 40.0, 40.0)])
def test_effective_scan_rate(update_rate, scan_rate, expected):
    s = JackalSim(wall_world(), SimConfig(update_rate=update_rate, scan_rate=scan_rate))
    try:
        assert s.effective_scan_rate == pytest.approx(expected)
        n = sum(s.step().scan is not None for _ in range(int(update_rate)))   # one sim second
        assert n == round(expected)
    finally:
        s.close()
