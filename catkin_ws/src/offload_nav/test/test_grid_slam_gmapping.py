"""grid_slam as a gmapping drop-in, without a master: gmapping's parameter names translated onto ours,
the defaults a gmapping user gets, gmapping's trinary map, the keyframe overrides of linearUpdate /
angularUpdate reaching the core, and the ROS_HOME paths. The graph side: test/graph/grid_slam_standalone.test."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from offload_nav.core import paths
from offload_nav.core.params import ConfigError, from_mapping
from offload_nav.slam import gmapping_params as gp
from offload_nav.slam.grid_slam import OccupancyGridData, SlamConfig, threshold_occupancy
from offload_nav.slam.node_config import GridSlamNodeConfig


def split(params):
    """What the node does with its ~params (grid_slam_node.split_params, without importing rospy)."""
    import dataclasses
    slam_keys = {f.name for f in dataclasses.fields(SlamConfig)}
    t = gp.translate(params, "/slam ~params")
    node = from_mapping(GridSlamNodeConfig, {k: v for k, v in t.params.items() if k not in slam_keys}, "test")
    slam = from_mapping(SlamConfig, {k: v for k, v in t.params.items() if k in slam_keys}, "test")
    return node, slam, t


def test_defaults_are_gmappings_behaviour():
    c = GridSlamNodeConfig()
    assert c.private_topics is False and c.publish_tf is True
    assert c.map_encoding == "trinary" and c.occ_thresh == 0.25
    assert (c.map_frame, c.odom_frame, c.base_frame) == ("map", "odom", "base_link")
    assert c.process_all is False and c.max_usable_range == 0.0


def test_gmapping_names_map_onto_ours():
    node, slam, t = split({"delta": 0.1, "maxUrange": 8.0, "linearUpdate": 0.5, "angularUpdate": math.pi / 4,
                           "particles": 30, "map_update_interval": 5.0, "occ_thresh": 0.3,
                           "base_frame": "base_footprint", "odom_frame": "odom_combined", "map_frame": "world",
                           "xmin": -50.0, "ymin": -40.0, "xmax": 30.0, "ymax": 45.0})
    assert slam.resolution == 0.1 and slam.particles == 30
    assert slam.keyframe_distance == 0.5 and slam.keyframe_angle_deg == pytest.approx(45.0)
    assert slam.map_size == 100.0                     # covers gmapping's box around the origin
    assert node.max_usable_range == 8.0 and node.map_update_interval == 5.0 and node.occ_thresh == 0.3
    assert (node.base_frame, node.odom_frame, node.map_frame) == ("base_footprint", "odom_combined", "world")
    # the translated names are each named once in the log lines (the same-name ones need no line)
    for name in ("delta", "maxUrange", "linearUpdate", "angularUpdate"):
        assert sum(line.startswith(name + " -> ") for line in t.mapped) == 1, t.mapped
    assert any(line.startswith("xmin/ymin/xmax/ymax -> map_size") for line in t.mapped)
    assert t.ignored == []


def test_unhonoured_gmapping_names_warn_and_unknown_names_stay_fatal():
    node, slam, t = split({"maxRange": 30.0, "srr": 0.1, "temporalUpdate": -1.0, "throttle_scans": 1})
    assert [line.split(":")[0] for line in t.ignored] == ["maxRange", "srr", "temporalUpdate", "throttle_scans"]
    assert all("not honoured" in line for line in t.ignored)
    assert node == GridSlamNodeConfig() and slam == SlamConfig()
    with pytest.raises(ConfigError, match=r"unknown parameter\(s\) \['maxUrangee'\]"):
        split({"maxUrangee": 8.0})


def test_a_gmapping_name_and_ours_for_the_same_thing_is_an_error():
    with pytest.raises(ConfigError, match="'delta' and parameter 'resolution'"):
        gp.translate({"delta": 0.1, "resolution": 0.05}, "/slam ~params")
    with pytest.raises(ConfigError, match="map_size"):
        gp.translate({"xmin": -10.0, "map_size": 30.0}, "/slam ~params")
    with pytest.raises(ConfigError, match="angularUpdate"):
        gp.translate({"angularUpdate": "fast"}, "/slam ~params")


def test_every_translation_target_is_a_parameter_of_ours():
    import dataclasses
    ours = {f.name for cls in (GridSlamNodeConfig, SlamConfig) for f in dataclasses.fields(cls)}
    assert {t.ours for t in gp.MAPPING.values()} <= ours
    assert not set(gp.NOT_HONOURED) & ours and not set(gp.MAPPING) & set(gp.NOT_HONOURED)


def test_trinary_is_gmappings_threshold():
    prob = np.array([[0.5, 0.9, 0.1], [0.25, 0.26, 0.5]], np.float32)
    known = np.array([[False, True, True], [True, True, True]])
    grid = OccupancyGridData(prob, known, 0.05, -1.0, -2.0)
    # unknown -1; occupied only above occ_thresh (0.25 itself is free, as gmapping's `occ > occ_thresh`)
    assert threshold_occupancy(grid).tolist() == [-1, 100, 0, 0, 100, 100]
    assert threshold_occupancy(grid, 0.6).tolist() == [-1, 100, 0, 0, 0, 0]
    assert threshold_occupancy(grid).dtype == np.int8
    with pytest.raises(ValueError):
        threshold_occupancy(grid, 1.5)


def test_keyframe_overrides_reach_the_core():
    pytest.importorskip("offload_nav._slam_core")
    from offload_nav.slam.grid_slam import GridSlam
    n, inc = 360, math.radians(1.0)
    ang = -math.pi + inc * np.arange(n)
    c, s_ = np.cos(ang), np.sin(ang)

    def room_scan(x):
        """A square room 8 m wide around the origin, seen from (x, 0) facing +x."""
        with np.errstate(divide="ignore"):
            tx = np.where(c > 0, (4.0 - x) / c, np.where(c < 0, (-4.0 - x) / c, np.inf))
            ty = np.where(s_ != 0, 4.0 / np.abs(s_), np.inf)
        return np.minimum(tx, ty).astype(np.float32)

    def keyframes(**kw):
        s = GridSlam(SlamConfig(method="icp", **kw))
        for k in range(40):         # 2 m forward in 5 cm steps
            s.process(room_scan(0.05 * k - 1.0), -math.pi, inc, 0.1, 30.0, (0.05 * k, 0.0, 0.0), 0.1 * k)
        return s.n_keyframes

    # the ini derives the spacing from the ranges (0.15 x ~4 m); 0.1 m gives a keyframe every other scan
    default, dense = keyframes(), keyframes(keyframe_distance=0.1)
    sparse = keyframes(keyframe_distance=1.5, keyframe_angle_deg=90.0)
    assert sparse <= 2 and default <= 5 and dense >= 15, (sparse, default, dense)


def test_ros_home_paths(monkeypatch, tmp_path):
    monkeypatch.setenv("ROS_HOME", str(tmp_path / "rh"))
    assert paths.ros_home() == tmp_path / "rh"
    assert paths.under_ros_home("maps/office") == tmp_path / "rh" / "maps" / "office"
    assert paths.under_ros_home("/abs/map") == Path("/abs/map")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert paths.under_ros_home("~/m") == tmp_path / "home" / "m"
    for unset in (True, False):
        if unset:
            monkeypatch.delenv("ROS_HOME")
        else:
            monkeypatch.setenv("ROS_HOME", "")
        assert paths.ros_home() == tmp_path / "home" / ".ros"


def test_a_bag_is_read_in_single_robot_mode_only():
    assert GridSlamNodeConfig(bag="/tmp/x.bag").bag == "/tmp/x.bag"
    with pytest.raises(ConfigError, match="'bag'.*'clients'"):
        GridSlamNodeConfig(bag="/tmp/x.bag", clients=["robot1"])
