"""log2bag: what the conversion plans (offload_nav.slam.log_convert, no ROS) and the bag the command writes
(read back with the rosbag Python API), on ACES' first 200 scans and on tiny hand-written logs."""
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from support.datasets import slam_datasets
from offload_nav.core.geometry import quat_to_yaw
from offload_nav.slam.carmen import CarmenLogError, read_log
from offload_nav.slam.log_convert import build_plan, plan_log
from support.carmen_logs import HEADER, POSE, flaser, odom_line, write_log

PKG = Path(__file__).resolve().parents[1]
LOG2BAG = [sys.executable, str(PKG / "scripts" / "log2bag")]
N = 200


def run(*args):
    return subprocess.run([*LOG2BAG, *map(str, args)], capture_output=True, text=True, timeout=120)


def yaw_of(q):
    return quat_to_yaw(q.x, q.y, q.z, q.w)


# --- the plan (ROS-free) --------------------------------------------------------------------------------
def test_repeated_odometry_stamps_are_merged_the_scans_pose_first(tmp_path):
    other = (POSE[0] + 0.5, POSE[1], POSE[2])
    path = write_log(tmp_path, HEADER + [odom_line(POSE, 0.9),                    # before the first scan: out
                                         flaser([1.0] * 180, POSE, POSE, 1.0),
                                         odom_line(other, 1.0),                   # at the scan's stamp
                                         odom_line(POSE, 1.05), odom_line(other, 1.05),   # twice
                                         flaser([1.0] * 180, POSE, POSE, 1.1),
                                         odom_line(POSE, 1.2)])                   # after the last scan: out
    plan = plan_log(path)
    assert plan.odometry == [(1.0, POSE), (1.05, POSE), (1.1, POSE)]
    assert len(plan.notes) == 1 and "2 ODOM line(s)" in plan.notes[0] and "lines 5, 7" in plan.notes[0]
    assert plan.clock() == [1.0, 1.05, 1.1]


def test_events_static_first_then_clock_odometry_scan_per_stamp(tmp_path):
    path = write_log(tmp_path, HEADER + [flaser([1.0] * 180, POSE, POSE, 1.0), odom_line(POSE, 1.05),
                                         flaser([1.0] * 180, POSE, POSE, 1.1)])
    events = [(e.stamp, e.kind, e.seq) for e in plan_log(path).events()]
    assert events == [(1.0, "tf_static", 0), (1.0, "clock", 0), (1.0, "odom", 0), (1.0, "scan", 0),
                      (1.05, "clock", 0), (1.05, "odom", 0),
                      (1.1, "clock", 0), (1.1, "odom", 0), (1.1, "scan", 1)]


def test_scans_out_of_order_are_sorted_and_a_repeated_stamp_left_out(tmp_path):
    path = write_log(tmp_path, HEADER + [flaser([1.0] * 180, POSE, POSE, t) for t in (1.0, 1.2, 1.1, 1.2)])
    plan = plan_log(path)
    assert [s.stamp for s in plan.scans] == [1.0, 1.1, 1.2]
    assert any("go back" in n for n in plan.notes) and any("line 6" in n or "lines 6" in n for n in plan.notes)


def test_slice_bounds(tmp_path):
    log = read_log(write_log(tmp_path, HEADER + [flaser([1.0] * 180, POSE, POSE, 1.0 + 0.1 * i) for i in range(5)]))
    plan = build_plan(log, start_scan=3, max_scans=10)
    assert [s.stamp for s in plan.scans] == pytest.approx([1.3, 1.4]) and plan.first_scan == 3
    with pytest.raises(CarmenLogError, match="5 scans; start scan 5"):
        build_plan(log, start_scan=5)
    with pytest.raises(ValueError, match="max scans"):
        plan_log(log.path, max_scans=0)


# --- the bag of ACES' first 200 scans ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def aces():
    return slam_datasets() / "aces" / "aces.clf.bz2"


@pytest.fixture(scope="module")
def aces_bag(aces, tmp_path_factory):
    rosbag = pytest.importorskip("rosbag")
    out = tmp_path_factory.mktemp("bag") / "aces.bag"
    proc = run(aces, out, "--max-scans", N)
    assert proc.returncode == 0, proc.stderr
    with rosbag.Bag(str(out)) as bag:
        messages = list(bag.read_messages(return_connection_header=True))
    return out, proc, messages, read_log(aces, max_scans=N)


def by_topic(messages, topic):
    return [(m.message, m.timestamp) for m in messages if m.topic == topic]


def stamp_of(topic, msg):
    if topic == "/clock":
        return msg.clock
    if topic in ("/tf", "/tf_static"):
        return msg.transforms[0].header.stamp
    return msg.header.stamp


def test_aces_topics_counts_and_summary(aces_bag):
    out, proc, messages, log = aces_bag
    counts = {}
    for m in messages:
        counts[m.topic] = counts.get(m.topic, 0) + 1
    t0, t1 = log.scans[0].stamp, log.scans[-1].stamp
    odom_stamps = {s.stamp for s in log.scans} | {o.stamp for o in log.odometry if t0 <= o.stamp <= t1}
    assert counts == {"/scan": N, "/tf": len(odom_stamps), "/tf_static": 1, "/clock": len(odom_stamps)}
    assert f"{out}: {N} scans (front laser, 180 beams, range_max 50 m" in proc.stdout
    assert "laser mount x 0.000 y 0.000 yaw 0.000" in proc.stdout
    assert not list(out.parent.glob("*.tmp"))


def test_aces_bag_times_are_the_stamps_and_monotone(aces_bag):
    _, _, messages, _ = aces_bag
    times = [m.timestamp for m in messages]
    assert times == sorted(times)
    for m in messages:
        assert stamp_of(m.topic, m.message) == m.timestamp, m.topic
    odom = [t.header.stamp for msg, _ in by_topic(messages, "/tf") for t in msg.transforms]
    assert len(odom) == len(set(odom)), "two odom -> base_link transforms at one stamp (TF_REPEATED_DATA)"


def test_aces_scans_match_the_log(aces_bag):
    _, _, messages, log = aces_bag
    scans = by_topic(messages, "/scan")
    for i, ((msg, t), ref) in enumerate(zip(scans, log.scans)):
        assert msg.header.frame_id == "laser" and msg.header.seq == i
        assert abs(t.to_sec() - ref.stamp) < 1e-6
        ranges = np.asarray(msg.ranges, dtype=np.float32)
        np.testing.assert_array_equal(ranges, ref.ranges)            # +inf (no return) kept
        assert msg.angle_min == pytest.approx(-math.pi / 2) and msg.angle_increment == pytest.approx(math.pi / 180)
        assert msg.angle_max == pytest.approx(msg.angle_min + (len(msg.ranges) - 1) * msg.angle_increment)
        assert (msg.range_min, msg.range_max) == (0.0, 50.0)
    assert any(np.isinf(np.asarray(m.ranges)).any() for m, _ in scans)


def test_aces_odometry_tf_at_every_scan_and_the_static_mount(aces_bag):
    _, _, messages, log = aces_bag
    odom = {}
    for msg, _ in by_topic(messages, "/tf"):
        (t,) = msg.transforms
        assert (t.header.frame_id, t.child_frame_id) == ("odom", "base_link")
        odom[round(t.header.stamp.to_sec(), 6)] = (t.transform.translation.x, t.transform.translation.y,
                                                   yaw_of(t.transform.rotation))
    for s in log.scans:
        assert odom[round(s.stamp, 6)] == pytest.approx(s.odom, abs=1e-9)
    (static,) = [m for m in messages if m.topic == "/tf_static"]
    assert static.connection_header["latching"] == b"1"            # rosbag play publishes it latched
    (t,) = static.message.transforms
    assert (t.header.frame_id, t.child_frame_id) == ("base_link", "laser")
    assert static.timestamp == messages[0].timestamp and abs(static.timestamp.to_sec() - log.scans[0].stamp) < 1e-6
    assert (t.transform.translation.x, t.transform.translation.y, yaw_of(t.transform.rotation)) == \
        pytest.approx(log.laser_in_base, abs=1e-9)


def test_start_scan_skips_the_first_scans(aces, tmp_path):
    rosbag = pytest.importorskip("rosbag")
    proc = run(aces, tmp_path / "b.bag", "--start-scan", 50, "--max-scans", 10)
    assert proc.returncode == 0, proc.stderr
    with rosbag.Bag(str(tmp_path / "b.bag")) as bag:
        scans = [m for _, m, _ in bag.read_messages(topics=["/scan"])]
    ref = read_log(aces, max_scans=60).scans[50:]
    assert [m.header.stamp.to_sec() for m in scans] == pytest.approx([s.stamp for s in ref], abs=1e-6)
    assert [m.header.seq for m in scans] == list(range(10))


# --- bad logs ---------------------------------------------------------------------------------------------------
def test_a_truncated_log_converts_with_its_warnings(tmp_path):
    rosbag = pytest.importorskip("rosbag")
    good = [flaser([1.0] * 180, POSE, POSE, 1.0 + 0.1 * i) for i in range(3)]
    cut = " ".join(flaser([1.0] * 180, POSE, POSE, 1.3).split()[:90])       # the log ends mid-line
    path = write_log(tmp_path, HEADER + good + [cut])
    proc = run(path, tmp_path / "t.bag")
    assert proc.returncode == 0, proc.stderr
    assert f"{path}:6: skipped malformed FLASER line (truncated" in proc.stderr
    assert "3 scans" in proc.stdout
    with rosbag.Bag(str(tmp_path / "t.bag")) as bag:
        assert bag.get_message_count("/scan") == 3


def test_a_log_without_laser_lines_exits_1_and_leaves_the_old_bag(tmp_path):
    path = write_log(tmp_path, HEADER + [odom_line(POSE, 1.0)])
    out = tmp_path / "old.bag"
    out.write_bytes(b"previous")
    proc = run(path, out)
    assert proc.returncode == 1
    assert proc.stderr.strip() == f"log2bag: {path}: no laser scans (FLASER or ROBOTLASER1 lines) in the log"
    assert out.read_bytes() == b"previous" and not list(tmp_path.glob("*.tmp"))


def test_bad_arguments_exit_2_naming_them(tmp_path):
    path = write_log(tmp_path, HEADER + [flaser([1.0] * 180, POSE, POSE, 1.0)])
    proc = run(path, tmp_path / "x.bag", "--max-scans", 0)
    assert proc.returncode == 2 and "max scans must be >= 1" in proc.stderr
    proc = run(path, tmp_path / "x.bag", "--range-max", -1)
    assert proc.returncode == 2 and "range max" in proc.stderr
    proc = run(path, path)
    assert proc.returncode == 2 and "is the log itself" in proc.stderr
