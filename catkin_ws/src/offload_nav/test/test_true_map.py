"""The true-map reference: the navigator on the world's exact grid from the true pose, with no SLAM
and nothing offloaded; evaluate lists it apart from the offloading policies."""
import csv
import math

import numpy as np
import pytest

from offload_nav.cli.evaluate import main
from offload_nav.core.episode import run_episode
from offload_nav.core.grid import Grid
from offload_nav.core.paths import resolve
from offload_nav.offload.baselines import make_policy
from offload_nav.offload.evaluation import make_eval_env
from offload_nav.world import load_world
from offload_nav.world.raster import grid_in_frame, true_grid


def test_a_frame_without_yaw_moves_the_origin_only():
    g = true_grid(load_world(resolve("dead_end.yaml", "worlds")))
    m = grid_in_frame(g, (2.5, 7.0, 0.0))
    assert np.array_equal(m.data, g.data)
    assert (m.origin_x, m.origin_y) == pytest.approx((g.origin_x - 2.5, g.origin_y - 7.0))


@pytest.mark.parametrize("yaw", [0.3, math.pi / 2, -2.0])
def test_a_turned_frame_keeps_every_occupied_cell_where_it_is(yaw):
    data = np.zeros((40, 60), dtype=np.int8)
    data[10:12, 5:50] = 100            # a thin wall
    data[30, 30] = 100                 # a post of one cell
    g = Grid(data, 0.05, -1.0, 2.0)
    frame = (0.4, 2.6, yaw)
    m = grid_in_frame(g, frame)
    rows, cols = np.nonzero(data == 100)
    wx, wy = g.origin_x + (cols + 0.5) * 0.05, g.origin_y + (rows + 0.5) * 0.05
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = wx - frame[0], wy - frame[1]
    mx, my = c * dx + s * dy, -s * dx + c * dy          # the cells' centres in the frame
    mc = np.floor((mx - m.origin_x) / 0.05).astype(int)
    mr = np.floor((my - m.origin_y) / 0.05).astype(int)
    assert (m.data[mr, mc] == 100).all()
    # the world's free area stays free away from the walls, and what lies beyond it is unknown
    assert (m.data == 0).sum() > 0.8 * (data == 0).sum() and (m.data == -1).any()
    assert (m.data == 100).sum() < 3 * (data == 100).sum()


def test_the_reference_runs_no_slam_and_offloads_nothing():
    policy = make_policy("true-map")
    assert policy.map_source == "true"
    env = make_eval_env("dead_end.yaml", 0.0, map_source=policy.map_source)
    try:
        ep = run_episode(env, policy, 0).summary
        g = env.graph
        assert ep["success"] and ep["collisions"] == 0
        assert ep["scan_computation"] == 0 and ep["cloud_queries"] == 0 and ep["bytes_offloaded"] == 0
        assert g.robot_slam.n_updates == 0 and g.cloud_slam.n_updates == 0
        # the map pose is the true pose in the map frame (the start pose is its origin), as of the last
        # scan: odometry since then (its noise included) moves it by less than a millimetre
        x, y, yaw = g.map_pose()
        sx, sy, _ = env.start
        assert (x + sx, y + sy) == pytest.approx((g.sim.x, g.sim.y), abs=1e-3)
        # the dead end's corridor is known from the start: the reference drives round it at once,
        # not slower than any offloading policy there
        cloud = run_episode(make_eval_env("dead_end.yaml", 0.0), make_policy("all-cloud"), 0).summary
        assert ep["time_to_goal"] <= cloud["time_to_goal"]
    finally:
        env.close()


def test_evaluate_lists_the_reference_apart(tmp_path):
    out = tmp_path / "eval"
    assert main(["--policies", "heuristic", "true-map", "--worlds", "open_room.yaml", "--seeds", "1",
                 "--out", str(out), "--quiet"]) == 0
    rows = {r["policy"]: r for r in csv.DictReader(open(out / "summary.csv"))}
    assert float(rows["true-map"]["scan_computation"]) == 0.0 and float(rows["heuristic"]["scan_computation"]) > 0
    md = (out / "summary.md").read_text()
    policies, reference = md.split("Reference, not an offloading policy")
    assert "| heuristic |" in policies and "true-map" not in policies.split("\n\n")[0]
    assert "| true-map |" in reference
    assert "heuristic: time to goal / true-map = " in md


def test_the_reference_is_refused_with_ros():
    with pytest.raises(SystemExit):
        main(["--policies", "true-map", "--ros", "--out", "/tmp/never"])
