"""SLAM on the real logs (ACES, fr079: test/support/datasets.py finds them), scored with the relations metric.

The first 4500 scans of ACES: the robot leaves the start, drives ~700 s of corridors and comes back near
the start, so the slice's 737 relations include long ones (scan ~160 to scan ~4100-4420) on which
odometry has drifted by metres, and the graph method closes its first loops there. A shorter slice does
not do: on ACES' first 1500 (210 relations, all under ~1 s apart) the odometry's translational error is
0.034 m, already at the level of the ground truth itself (Cartographer scores 0.0375 m on the whole log),
and graph's is 0.041 m (only its rotation is better there, 0.28 against 0.77 degrees).

Every method's process() is fed ACES' first 1500 scans (the 180-beam laser), fr079's first 200 scans are
read for the log's geometry. Needs the built extension.
No timing assertions (bench/slam_accuracy.py measures the whole logs and the ms per scan).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from offload_nav.slam.carmen import read_log
from offload_nav.slam.grid_slam import METHODS, GridSlam, SlamConfig
from offload_nav.slam.metric import read_relations, score

from support.datasets import slam_datasets

GRAPH_SCANS = 4500
METHOD_SCANS = 1500
# Measured on the graph method (seed 0, deterministic run to run): translation 0.038 m against odometry's
# 0.269 m (0.14x), rotation 0.38 against 1.53 degrees (0.25x), 17 loop edges; a core finding 6 loop edges
# gave 0.068 m (0.25x) and 0.71 degrees (0.46x): the bounds leave room for both.
MAX_TRANS_RATIO = 0.5
MAX_ROT_RATIO = 0.75
OCCUPIED, FREE = 0.65, 0.35
# rbpf runs with fewer particles than the ini's 30 to keep these tests short. Measured on the 4500 scans
# (seed 0): icp 0.040 m and 0.42 degrees, rbpf 0.038 m and 0.39 degrees (0.053 and 0.38 with 10
# particles, 0.064 and 0.41 with 6: without many particles the filter's loop closing is luck), odometry
# 0.269 m and 1.53.
RBPF_PARTICLES = 4


@pytest.fixture(scope="module")
def datasets():
    return slam_datasets()      # shipped in data/slam: absent is a failure, not a skip


@pytest.fixture(scope="module")
def aces_relations(datasets):
    return read_relations(datasets / "aces" / "aces.relations")


@pytest.fixture(scope="module")
def aces_graph_slice(datasets):
    return read_log(datasets / "aces" / "aces.clf.bz2", max_scans=GRAPH_SCANS)


@pytest.fixture(scope="module")
def aces_slice(aces_graph_slice):
    return aces_graph_slice.scans[:METHOD_SCANS]


def run(method: str, scans, laser=(0.0, 0.0, 0.0)) -> GridSlam:
    lx, ly, lyaw = laser
    kw = dict(particles=RBPF_PARTICLES) if method == "rbpf" else {}
    s = GridSlam(SlamConfig(method=method, laser_x=lx, laser_y=ly, laser_yaw=lyaw, **kw))
    for sc in scans:
        s.process(sc.ranges, sc.angle_min, sc.angle_increment, sc.range_min, sc.range_max, sc.odom, sc.stamp)
    return s


def inside(relations, scans):
    stamps = {s.stamp for s in scans}      # a relation's stamps are FLASER ipc stamps exactly (the README)
    return [r for r in relations if r.t1 in stamps and r.t2 in stamps]


def as_mapping(traj: np.ndarray) -> dict:
    return {float(r[0]): (float(r[1]), float(r[2]), float(r[3])) for r in traj}


@pytest.fixture(scope="module")
def aces_graph(aces_graph_slice):
    log = aces_graph_slice
    return run("graph", log.scans, log.laser_in_base)


# --- the graph method on ACES' first 4500 scans ---------------------------------------------------------
def test_graph_beats_odometry_on_aces_relations(aces_graph_slice, aces_relations, aces_graph):
    scans = aces_graph_slice.scans
    rel = inside(aces_relations, scans)
    assert len(rel) >= 500, f"only {len(rel)} relations inside the first {len(scans)} scans"
    odo = score({s.stamp: s.odom for s in scans}, rel)
    traj = aces_graph.trajectory()
    assert traj.shape == (len(scans), 4)
    got = score(as_mapping(traj), rel)
    assert got.n == len(rel) and got.missing == 0
    assert got.trans_mean <= MAX_TRANS_RATIO * odo.trans_mean, (
        f"graph {got.trans_mean:.4f} m vs odometry {odo.trans_mean:.4f} m over {got.n} relations "
        f"(bound {MAX_TRANS_RATIO}x)")
    assert got.rot_mean_deg <= MAX_ROT_RATIO * odo.rot_mean_deg, (
        f"graph {got.rot_mean_deg:.3f} deg vs odometry {odo.rot_mean_deg:.3f} deg (bound {MAX_ROT_RATIO}x)")


def test_graph_closes_a_loop_when_aces_returns_to_its_start(aces_graph):
    # relations from scan ~160 to scans ~4100-4420 exist because the robot is back where it started
    assert aces_graph.n_loop_edges >= 1


def test_graph_grid_has_walls_and_free_space(aces_graph):
    g = aces_graph.grid()
    occupied = int((g.known & (g.probability > OCCUPIED)).sum())
    free = int((g.known & (g.probability < FREE)).sum())
    assert occupied >= 300, f"{occupied} occupied cells (p > {OCCUPIED})"
    assert free >= 10 * occupied, f"{free} free cells against {occupied} occupied"
    assert np.all(g.probability[~g.known] == 0.5)


# --- icp and rbpf on the same slice: both beat odometry by far ------------------------------------------


@pytest.fixture(scope="module", params=["icp", "rbpf"])
def aces_matched(request, aces_graph_slice):
    log = aces_graph_slice
    lx, ly, lyaw = log.laser_in_base
    kw = dict(particles=RBPF_PARTICLES) if request.param == "rbpf" else {}
    s = GridSlam(SlamConfig(method=request.param, laser_x=lx, laser_y=ly, laser_yaw=lyaw, **kw))
    for sc in log.scans:
        s.process(sc.ranges, sc.angle_min, sc.angle_increment, sc.range_min, sc.range_max, sc.odom, sc.stamp)
    return request.param, s


def test_icp_and_rbpf_beat_odometry_on_aces_relations(aces_graph_slice, aces_relations, aces_matched):
    method, slam = aces_matched
    scans = aces_graph_slice.scans
    rel = inside(aces_relations, scans)
    odo = score({s.stamp: s.odom for s in scans}, rel)
    got = score(as_mapping(slam.trajectory()), rel)
    assert got.n == len(rel) and got.missing == 0
    assert got.trans_mean <= MAX_TRANS_RATIO * odo.trans_mean, (
        f"{method} {got.trans_mean:.4f} m vs odometry {odo.trans_mean:.4f} m over {got.n} relations "
        f"(bound {MAX_TRANS_RATIO}x)")
    assert got.rot_mean_deg <= MAX_ROT_RATIO * odo.rot_mean_deg, (
        f"{method} {got.rot_mean_deg:.3f} deg vs odometry {odo.rot_mean_deg:.3f} deg (bound {MAX_ROT_RATIO}x)")


def test_rbpf_is_seeded(aces_graph_slice):
    """The particle filter draws its proposal noise from SlamConfig.seed: the same seed, the same run."""
    scans = aces_graph_slice.scans[:400]
    runs = []
    for seed in (0, 0, 1):
        s = GridSlam(SlamConfig(method="rbpf", particles=4, seed=seed))
        for sc in scans:
            s.process(sc.ranges, sc.angle_min, sc.angle_increment, sc.range_min, sc.range_max, sc.odom, sc.stamp)
        runs.append(s.trajectory())
    assert np.array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


# --- every method on ACES' first 1500 scans -------------------------------------------------------------
@pytest.mark.parametrize("method", METHODS)
def test_every_method_takes_the_aces_scans(method, aces_slice):
    s = run(method, aces_slice)
    traj = s.trajectory()
    assert traj.shape == (len(aces_slice), 4)
    assert np.array_equal(traj[:, 0], np.array([sc.stamp for sc in aces_slice]))
    assert np.isfinite(traj).all()
    assert s.n_keyframes > 1
    g = s.grid()
    assert (g.known & (g.probability > OCCUPIED)).any() and (g.known & (g.probability < FREE)).any()


def test_icp_matches_the_180_beam_scans(aces_slice):
    """ICP's estimate departs from odometry: it matches the scans (it used not to with 180 beams, and
    then merely copied odometry)."""
    s = run("icp", aces_slice)
    traj = s.trajectory()
    odo = np.array([sc.odom for sc in aces_slice])
    xy = float(np.abs(traj[:, 1:3] - odo[:, :2]).max())
    yaw = float(np.abs(np.angle(np.exp(1j * (traj[:, 3] - odo[:, 2])))).max())
    assert xy > 0.05 or yaw > math.radians(0.5), f"icp = odometry within {xy:.4f} m, {math.degrees(yaw):.3f} deg"
    x, y, th = s.pose
    assert (x, y, th) != pytest.approx(aces_slice[-1].odom, abs=1e-6)


# --- reading fr079 -------------------------------------------------------------------------------------
def test_fr079_first_scans(datasets):
    log = read_log(datasets / "fr079" / "fr079.clf.bz2", max_scans=200)
    assert len(log.scans) == 200 and not log.warnings
    rmax = float(log.params["robot_front_laser_max"])
    assert rmax == pytest.approx(80.99)
    for s in log.scans:
        assert len(s.ranges) == 360
        assert s.range_max == rmax
        assert s.angle_min == pytest.approx(-math.pi / 2)
        assert s.angle_increment == pytest.approx(math.radians(0.5))
        finite = s.ranges[np.isfinite(s.ranges)]
        assert len(finite) > 0 and finite.max() < rmax
    assert log.laser_in_base == pytest.approx((-0.04, 0.0, 0.0), abs=1e-3)
    assert [s.stamp for s in log.scans] == sorted(s.stamp for s in log.scans)
