"""CARMEN log reading (offload_nav.slam.carmen) and the relations metric (offload_nav.slam.metric), on tiny
hand-written logs and relations whose answers are worked out by hand."""
import bz2
import math
import re

import numpy as np
import pytest

from offload_nav.slam.carmen import CarmenLogError, flaser_angles, read_log
from offload_nav.slam.metric import Relation, read_relations, relation_errors, score

from support.carmen_logs import HEADER, POSE, flaser, odom_line, robotlaser, write_log

DEG = math.pi / 180.0


# --- angles -------------------------------------------------------------------------------------------
def test_flaser_180_beams_are_one_degree_apart_from_minus_90():
    a0, inc = flaser_angles(180)
    assert a0 == pytest.approx(-90 * DEG) and inc == pytest.approx(1 * DEG)


def test_flaser_angle_conventions_on_a_log(tmp_path):
    path = write_log(tmp_path, HEADER + [flaser([1.0] * 180, POSE, POSE, 10.0), flaser([1.0] * 181, POSE, POSE, 10.1)])
    s180, s181 = read_log(path).scans
    # 180 beams: even, fov / n apart from -90, so the last beam is at +89 degrees
    assert s180.angle_min == pytest.approx(-90 * DEG)
    assert s180.angle_increment == pytest.approx(1 * DEG)
    assert s180.angle_max == pytest.approx(89 * DEG)
    # 181 beams: odd, both ends included, -90 .. +90
    assert s181.angle_min == pytest.approx(-90 * DEG)
    assert s181.angle_increment == pytest.approx(1 * DEG)
    assert s181.angle_max == pytest.approx(90 * DEG)
    assert len(s180.ranges) == 180 and len(s181.ranges) == 181
    assert s180.ranges.dtype == np.float32


def test_robotlaser1_angles_range_max_and_mount(tmp_path):
    robot = (2.0, 1.0, math.pi / 2)
    laser = (2.0, 1.25, math.pi / 2)         # 0.25 m ahead of the base (it faces +y)
    line = robotlaser(-1.5, 3.0, 0.5, 30.0, [1.0, 2.0, 30.0, 0.0, 4.0, 5.0, 6.0], laser, robot, 42.5)
    (scan,) = read_log(write_log(tmp_path, [line])).scans
    assert scan.angle_min == pytest.approx(-1.5)
    assert scan.angle_increment == pytest.approx(0.5)
    assert scan.angle_max == pytest.approx(1.5)
    assert scan.range_max == 30.0
    assert scan.stamp == pytest.approx(42.5)
    assert scan.odom == pytest.approx(robot)
    assert scan.laser_in_base == pytest.approx((0.25, 0.0, 0.0), abs=1e-9)
    # its own max range (30 m) and 0 are no return
    assert np.isinf(scan.ranges[[2, 3]]).all() and np.isfinite(scan.ranges[[0, 1, 4, 5, 6]]).all()


def test_rear_laser_lines_only_when_asked(tmp_path):
    path = write_log(tmp_path, HEADER + [flaser([1.0] * 180, POSE, POSE, 1.0),
                                         flaser([2.0] * 90, POSE, POSE, 1.1, kind="RLASER")])
    assert [len(s.ranges) for s in read_log(path).scans] == [180]
    assert [len(s.ranges) for s in read_log(path, laser="rear").scans] == [90]
    with pytest.raises(ValueError, match="front"):
        read_log(path, laser="side")


# --- odometry, mount ----------------------------------------------------------------------------------
def test_odom_lines(tmp_path):
    path = write_log(tmp_path, HEADER + [odom_line((0.1, 0.2, 0.3), 5.0), flaser([1.0] * 180, POSE, POSE, 5.1),
                                         odom_line((0.4, 0.5, -0.6), 5.2)])
    log = read_log(path)
    assert [(o.stamp, o.pose, o.line) for o in log.odometry] == [(5.0, (0.1, 0.2, 0.3), 3), (5.2, (0.4, 0.5, -0.6), 5)]
    assert log.scans[0].line == 4


def test_laser_in_base_from_a_flaser_whose_laser_pose_differs_from_odometry(tmp_path):
    # the robot faces +y at (1, 2); the laser pose is 0.1 m further along +y, turned 0.2 rad more
    odom = (1.0, 2.0, math.pi / 2)
    laser = (1.0, 2.1, math.pi / 2 + 0.2)
    log = read_log(write_log(tmp_path, HEADER + [flaser([1.0] * 180, laser, odom, 3.0)]))
    (scan,) = log.scans
    assert scan.odom == odom                 # the scan's odometry is the robot's, not the laser's
    assert scan.laser_in_base == pytest.approx((0.1, 0.0, 0.2), abs=1e-9)
    assert log.laser_in_base == pytest.approx((0.1, 0.0, 0.2), abs=1e-9)


# --- no return ----------------------------------------------------------------------------------------
def test_max_range_and_zero_readings_are_no_return(tmp_path):
    ranges = [1.0, 8.0, 0.0, 9.5, 7.99, "nan"] + [2.0] * 174
    (scan,) = read_log(write_log(tmp_path, HEADER + [flaser(ranges, POSE, POSE, 1.0)])).scans
    assert scan.range_max == 8.0              # the log's PARAM robot_front_laser_max
    assert np.isposinf(scan.ranges[[1, 2, 3]]).all()
    assert scan.ranges[0] == 1.0 and scan.ranges[4] == pytest.approx(7.99)
    assert np.isnan(scan.ranges[5])          # invalid stays invalid


def test_without_the_param_the_largest_reading_is_the_max_range(tmp_path):
    lines = [flaser([1.0, 81.9] + [3.0] * 178, POSE, POSE, 1.0), flaser([81.9, 2.0] + [4.0] * 178, POSE, POSE, 1.1)]
    log = read_log(write_log(tmp_path, lines))
    assert [s.range_max for s in log.scans] == pytest.approx([81.9, 81.9])
    assert np.isposinf(log.scans[0].ranges[1]) and np.isposinf(log.scans[1].ranges[0])
    # an explicit range_max wins: readings at or beyond it become no return
    s = read_log(write_log(tmp_path, lines), range_max=3.5).scans[1]
    assert s.range_max == 3.5 and s.ranges[1] == 2.0 and np.isposinf(np.delete(s.ranges, 1)).all()


# --- bad lines, compressed logs, no laser ---------------------------------------------------------------
def test_truncated_line_and_malformed_number_are_reported_with_their_line_and_skipped(tmp_path):
    good = flaser([1.0] * 180, POSE, POSE, 1.0)
    truncated = " ".join(flaser([1.0] * 180, POSE, POSE, 1.1).split()[:100])
    bad_number = flaser([1.0] * 180, POSE, POSE, 1.2).replace("FLASER 180 1.0", "FLASER 180 1.x", 1)
    bad_odom = odom_line((0.1, "zero", 0.3), 1.25)
    path = write_log(tmp_path, HEADER + [good, truncated, bad_number, bad_odom, flaser([1.0] * 180, POSE, POSE, 1.3)])
    log = read_log(path)
    assert [s.stamp for s in log.scans] == [1.0, 1.3]
    assert [s.line for s in log.scans] == [3, 7]
    assert log.odometry == []
    assert len(log.warnings) == 3
    assert log.warnings[0].startswith(f"{path}:4:") and "truncated" in log.warnings[0]
    assert log.warnings[1].startswith(f"{path}:5:") and "FLASER" in log.warnings[1]
    assert log.warnings[2].startswith(f"{path}:6:") and "ODOM" in log.warnings[2]


def test_a_bz2_log_reads_like_the_plain_one(tmp_path):
    lines = HEADER + [odom_line(POSE, 1.0), flaser([1.0, 8.0] + [2.5] * 178, POSE, POSE, 1.05)]
    plain = write_log(tmp_path, lines)
    packed = tmp_path / "log.clf.bz2"
    packed.write_bytes(bz2.compress(plain.read_bytes()))
    a, b = read_log(plain), read_log(packed)
    assert len(b.scans) == 1 and len(b.odometry) == 1
    np.testing.assert_array_equal(a.scans[0].ranges, b.scans[0].ranges)
    assert (a.scans[0].stamp, a.scans[0].odom) == (b.scans[0].stamp, b.scans[0].odom)


def test_a_log_without_laser_lines_is_refused(tmp_path):
    path = write_log(tmp_path, HEADER + [odom_line(POSE, 1.0), odom_line(POSE, 1.1)])
    with pytest.raises(CarmenLogError, match="no laser scans") as info:
        read_log(path)
    assert str(path) in str(info.value)
    with pytest.raises(CarmenLogError, match="cannot open"):
        read_log(tmp_path / "missing.clf")


def test_max_scans_stops_early(tmp_path):
    path = write_log(tmp_path, HEADER + [flaser([1.0] * 180, POSE, POSE, 1.0 + 0.1 * i) for i in range(5)])
    assert len(read_log(path, max_scans=2).scans) == 2


# --- relations metric -----------------------------------------------------------------------------------
def relations_file(tmp_path, rows, name="x.relations"):
    path = tmp_path / name
    path.write_text("".join(" ".join(str(v) for v in row) + "\n" for row in rows))
    return path


TRAJ = {1.0: (0.0, 0.0, 0.0), 2.0: (1.0, 0.0, math.pi / 2), 3.0: (1.0, 1.0, math.pi)}


def test_a_perfect_trajectory_scores_zero(tmp_path):
    # relations of TRAJ itself: 1 -> 2 is (1, 0, 90 deg); 2 -> 3 is 1 m straight ahead, then a left turn
    path = relations_file(tmp_path, [(1.0, 2.0, 1.0, 0.0, 0.0, 0.0, 0.0, math.pi / 2),
                                     (2.0, 3.0, 1.0, 0.0, 0.0, 0.0, 0.0, math.pi / 2),
                                     (1.0, 3.0, 1.0, 1.0, 0.0, 0.0, 0.0, math.pi)])
    rels = read_relations(path)
    assert rels[0] == Relation(1.0, 2.0, (1.0, 0.0, math.pi / 2))
    s = score(TRAJ, rels)
    assert s.n == 3 and s.missing == 0
    assert s.trans_mean == pytest.approx(0.0, abs=1e-12) and s.rot_mean_deg == pytest.approx(0.0, abs=1e-9)


def test_a_known_error_on_one_relation():
    # truth 1 -> 2: (1, 0, 90 deg); the estimate puts pose 2 0.2 m too far along y of pose 1, and turned
    # 0.1 rad too far. The error delta* ^-1 (+) delta is that offset seen from the true pose 2, which
    # faces +y: (0.2, 0) in its frame, so 0.2 m; and 0.1 rad.
    est = {1.0: (0.0, 0.0, 0.0), 2.0: (1.0, 0.2, math.pi / 2 + 0.1)}
    rels = [Relation(1.0, 2.0, (1.0, 0.0, math.pi / 2)), Relation(1.0, 1.0, (0.0, 0.0, 0.0))]
    trans, rot, missing = relation_errors(est, rels)
    assert trans == pytest.approx([0.2, 0.0]) and rot == pytest.approx([0.1, 0.0]) and missing == 0
    s = score(est, rels)
    assert s.trans_mean == pytest.approx(0.1) and s.trans_std == pytest.approx(0.1)
    assert s.rot_mean_deg == pytest.approx(math.degrees(0.05))


def test_missing_stamps_are_counted_not_scored():
    rels = [Relation(1.0, 2.0, (1.0, 0.0, math.pi / 2)), Relation(2.0, 9.0, (0.0, 0.0, 0.0)),
            Relation(1.00005, 3.0, (1.0, 1.0, math.pi))]          # within the 1e-4 s stamp tolerance
    s = score(TRAJ, rels)
    assert (s.n, s.missing) == (2, 1)
    with pytest.raises(ValueError, match="no relation could be scored"):
        score(TRAJ, [Relation(7.0, 8.0, (0.0, 0.0, 0.0))])


def test_a_bad_relation_line_names_file_and_line(tmp_path):
    path = tmp_path / "bad.relations"
    path.write_text("# t1 t2 x y z roll pitch yaw\n1 2 0.1 0 0 0 0 0.01\n2 3 0.1 0 0 0 0\n")
    with pytest.raises(ValueError, match=re.escape(f"{path}:3: bad relation: 7 fields")):
        read_relations(path)
    path.write_text("1 2 0.1 0 0 0 0 abc\n")
    with pytest.raises(ValueError, match=re.escape(f"{path}:1: bad relation")):
        read_relations(path)
    path.write_text("# nothing\n")
    with pytest.raises(ValueError, match="no relations"):
        read_relations(path)
