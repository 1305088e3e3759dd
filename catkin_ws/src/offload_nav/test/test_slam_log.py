"""slam_log: a recorded log mapped offline (offload_nav.slam.offline, the command offload_nav.cli.slam_log).

The command runs on ACES' first 300 scans (the log as shipped, and the bag log2bag makes of it): every
output is written, the printed score is the relations metric of the SLAM run on those scans, the bag
gives the log's map. The bag reader's odometry interpolation and mount chain run on small written bags;
bad inputs on hand-made files. Needs the built extension; the bag tests need rosbag (source env.sh).
"""
from __future__ import annotations

import dataclasses
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from offload_nav.core.map_io import load_map
from offload_nav.core.png import decode_png, encode_png
from offload_nav.slam.carmen import read_log
from offload_nav.slam.grid_slam import GridSlam, SlamConfig
from offload_nav.slam.metric import read_relations, score
from offload_nav.cli.slam_log import open_source
from offload_nav.slam.offline import BagSource, LogSource, OdometryTrack, SourceError, map_image, run_slam
from support.carmen_logs import HEADER, POSE, flaser, write_log
from support.datasets import slam_datasets

PKG = Path(__file__).resolve().parents[1]
SLAM_LOG = [sys.executable, str(PKG / "scripts" / "slam_log")]
LOG2BAG = [sys.executable, str(PKG / "scripts" / "log2bag")]
N = 300


def slam_log(*args, timeout=300):
    return subprocess.run([*SLAM_LOG, *map(str, args)], capture_output=True, text=True, timeout=timeout)


def figure(text: str, key: str) -> float:
    m = re.search(rf"^{key}: (\S+)$", text, re.M)
    assert m, f"no '{key}: X' line in:\n{text}"
    return float(m.group(1))


@pytest.fixture(scope="module")
def aces():
    return slam_datasets() / "aces" / "aces.clf.bz2"


@pytest.fixture(scope="module")
def relations():
    return slam_datasets() / "aces" / "aces.relations"


@pytest.fixture(scope="module")
def log_run(aces, relations, tmp_path_factory):
    out = tmp_path_factory.mktemp("log") / "out"
    proc = slam_log(aces, "--method", "graph", "--out", out, "--relations", relations, "--max-scans", N)
    assert proc.returncode == 0, proc.stderr
    return out, proc


@pytest.fixture(scope="module")
def aces_bag(aces, tmp_path_factory):
    pytest.importorskip("rosbag")
    bag = tmp_path_factory.mktemp("bag") / "aces.bag"
    proc = subprocess.run([*LOG2BAG, str(aces), str(bag), "--max-scans", str(N)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    return bag


# --- the command on a log ------------------------------------------------------------------------------
def test_every_output_is_written(log_run):
    out, proc = log_run
    assert sorted(p.name for p in out.iterdir()) == ["map.pgm", "map.png", "map.yaml", "summary.txt",
                                                    "trajectory.txt"]
    grid = load_map(out / "map.yaml")
    assert (grid.data == 100).sum() > 500 and (grid.data == 0).sum() > 5000     # walls and free floor
    rows = np.loadtxt(out / "trajectory.txt")
    assert rows.shape == (N, 4) and np.all(np.diff(rows[:, 0]) > 0)
    img = decode_png((out / "map.png").read_bytes())
    assert img.ndim == 3 and (img == (255, 0, 0)).all(axis=2).sum() > 50        # the trajectory, red
    summary = dict(line.split(": ", 1) for line in (out / "summary.txt").read_text().splitlines())
    assert int(summary["scans"]) == N and summary["method"] == "graph"
    assert f"{N} scans (graph)" in proc.stdout
    assert not list(out.glob(".*"))                                             # no temp file left


def test_the_printed_score_is_the_metric_of_the_run(aces, relations, log_run):
    _, proc = log_run
    log = read_log(aces, max_scans=N)
    lx, ly, lyaw = log.laser_in_base
    slam = GridSlam(SlamConfig(method="graph", laser_x=lx, laser_y=ly, laser_yaw=lyaw))
    for s in log.scans:
        slam.process(s.ranges, s.angle_min, s.angle_increment, s.range_min, s.range_max, s.odom, s.stamp)
    traj = slam.trajectory()
    ref = score({float(r[0]): tuple(map(float, r[1:])) for r in traj}, read_relations(relations))
    assert ref.n > 20
    assert figure(proc.stdout, "trans_error_m") == round(ref.trans_mean, 4)
    assert figure(proc.stdout, "rot_error_deg") == round(ref.rot_mean_deg, 3)
    assert f"relations_scored: {ref.n}" in proc.stdout


def test_the_written_trajectory_scores_as_printed(relations, log_run):
    out, proc = log_run
    rows = np.loadtxt(out / "trajectory.txt")
    sc = score({float(r[0]): tuple(map(float, r[1:])) for r in rows}, read_relations(relations))
    assert abs(sc.trans_mean - figure(proc.stdout, "trans_error_m")) < 1e-4


def test_progress_lines_and_quiet(aces, tmp_path):
    proc = slam_log(aces, "--out", tmp_path / "a", "--max-scans", 100, "--method", "icp")
    assert proc.returncode == 0, proc.stderr
    lines = re.findall(r"^slam_log: +(\d+)% (\d+)/100 scans, \d+ scans/s, ETA \d+ s$", proc.stderr, re.M)
    assert [int(p) for p, _ in lines] == list(range(5, 100, 5))
    quiet = slam_log(aces, "--out", tmp_path / "b", "--max-scans", 100, "--method", "icp", "--quiet")
    assert quiet.returncode == 0 and quiet.stderr == ""
    assert (tmp_path / "b" / "map.yaml").is_file()


# --- a bag -----------------------------------------------------------------------------------------------
class Records:
    """A source of given ScanRecords (what run_slam takes from a LogSource or a BagSource)."""

    def __init__(self, records, laser_in_base):
        self.records, self.laser_in_base = records, laser_in_base
        self.path, self.skipped, self.skip_notes = "records", 0, []

    def __len__(self):
        return len(self.records)

    def __iter__(self):
        return iter(self.records)


def test_the_bag_gives_the_logs_scans_at_laserscans_precision(aces, aces_bag):
    """The bag's scans are the log's with the angles a LaserScan holds (float32) and nothing else changed:
    the same map to the cell and the same trajectory."""
    log, bag = LogSource.read(aces, max_scans=N), open_source(aces_bag)
    assert isinstance(bag, BagSource) and bag.laser_in_base == log.laser_in_base
    f32 = [dataclasses.replace(r, angle_min=float(np.float32(r.angle_min)),
                               angle_increment=float(np.float32(r.angle_increment)),
                               angle_max=float(np.float32(r.angle_min + (len(r.ranges) - 1) * r.angle_increment)))
           for r in log]
    from_bag = list(bag)
    assert len(from_bag) == N and bag.skipped == 0
    for a, b in zip(f32, from_bag):
        assert (a.stamp, a.range_min, a.range_max) == (b.stamp, b.range_min, b.range_max)
        assert (a.angle_min, a.angle_increment) == (b.angle_min, b.angle_increment)
        assert a.angle_max == pytest.approx(b.angle_max, abs=1e-6)
        np.testing.assert_array_equal(a.ranges, b.ranges)
        np.testing.assert_allclose(a.odom, b.odom, rtol=0, atol=1e-12)
    config = SlamConfig(method="graph")
    ra, rb = run_slam(Records(f32, log.laser_in_base), config), run_slam(bag, config)
    assert ra.occupancy() == rb.occupancy()
    np.testing.assert_allclose(ra.trajectory, rb.trajectory, rtol=0, atol=1e-9)


def test_the_bag_gives_the_logs_map(aces_bag, log_run, tmp_path):
    """Through the command: the float32 angles (above) move a few cells and the poses by under a mm."""
    log_out, _ = log_run
    proc = slam_log(aces_bag, "--method", "graph", "--out", tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "topic /scan" in proc.stderr
    a, b = load_map(tmp_path / "map.yaml"), load_map(log_out / "map.yaml")
    assert (a.resolution, a.origin_x, a.origin_y, a.data.shape) == (b.resolution, b.origin_x, b.origin_y,
                                                                    b.data.shape)
    known = (a.data >= 0) | (b.data >= 0)
    assert (a.data != b.data).sum() <= 0.002 * known.sum()
    ta, tb = np.loadtxt(tmp_path / "trajectory.txt"), np.loadtxt(log_out / "trajectory.txt")
    np.testing.assert_array_equal(ta[:, 0], tb[:, 0])
    assert np.abs(ta[:, 1:3] - tb[:, 1:3]).max() < 0.002 and np.abs(ta[:, 3] - tb[:, 3]).max() < 0.002


def write_bag(path, scans, odometry, statics, scan_topic="/scan", laser_frame="laser"):
    """A bag of LaserScans (stamp, ranges) on ``scan_topic``, odom -> base_link samples (stamp, pose) on
    /tf and static transforms (parent, child, pose) on /tf_static."""
    import rosbag
    import rospy
    from sensor_msgs.msg import LaserScan
    from tf2_msgs.msg import TFMessage
    from offload_nav.ros import convert

    t0 = rospy.Time.from_sec(min([s for s, _ in scans] + [s for s, _ in odometry]))
    with rosbag.Bag(str(path), "w") as bag:
        bag.write("/tf_static", TFMessage([convert.transform(t0, p, c, x, y, 0.0, yaw)
                                           for p, c, (x, y, yaw) in statics]), t0)
        for stamp, (x, y, yaw) in odometry:
            t = rospy.Time.from_sec(stamp)
            bag.write("/tf", TFMessage([convert.transform(t, "odom", "base_link", x, y, 0.0, yaw)]), t)
        for seq, (stamp, ranges) in enumerate(scans):
            msg = LaserScan()
            msg.header.seq, msg.header.stamp, msg.header.frame_id = seq, rospy.Time.from_sec(stamp), laser_frame
            msg.angle_min, msg.angle_increment = -math.pi / 2, math.pi / (len(ranges) - 1)
            msg.angle_max = msg.angle_min + (len(ranges) - 1) * msg.angle_increment
            msg.range_min, msg.range_max = 0.0, 8.0
            msg.ranges = list(ranges)
            bag.write(scan_topic, msg, msg.header.stamp)
    return path


def test_bag_odometry_is_interpolated_and_the_mount_chained(tmp_path):
    pytest.importorskip("rosbag")
    ranges = [2.0] * 181
    bag = write_bag(tmp_path / "b.bag", scans=[(0.5, ranges), (1.25, ranges), (2.0, ranges), (3.5, ranges)],
                    odometry=[(1.0, (0.0, 0.0, 3.0)), (1.5, (1.0, 2.0, -3.0)), (2.0, (1.0, 2.0, -3.0))],
                    statics=[("base_link", "plate", (0.5, 0.0, math.pi / 2)), ("plate", "laser", (0.1, 0.0, 0.2))])
    src = open_source(bag)
    assert isinstance(src, BagSource) and len(src) == 4
    assert src.laser_in_base == pytest.approx((0.5, 0.1, math.pi / 2 + 0.2))
    records = list(src)
    assert [r.stamp for r in records] == [1.25, 2.0]             # 0.5 and 3.5 lie outside the odometry
    assert src.skipped == 2 and all("no odom -> base_link tf" in n for n in src.skip_notes)
    # halfway from yaw 3.0 to -3.0 the short way round (through pi), not through 0
    x, y, yaw = records[0].odom
    assert (x, y) == pytest.approx((0.5, 1.0)) and abs(abs(yaw) - math.pi) < 1e-9
    assert records[1].odom == pytest.approx((1.0, 2.0, -3.0))
    assert records[0].angle_max == pytest.approx(math.pi / 2, abs=1e-6)


def test_odometry_track():
    track = OdometryTrack({1.0: (0.0, 0.0, 0.0), 2.0: (2.0, -2.0, 1.0)})
    assert track.at(1.0) == (0.0, 0.0, 0.0) and track.at(2.0) == (2.0, -2.0, 1.0)
    assert track.at(1.25) == pytest.approx((0.5, -0.5, 0.25))
    assert track.at(0.999) is None and track.at(2.001) is None


# --- bad inputs ------------------------------------------------------------------------------------------
def test_bad_inputs_name_the_file(tmp_path, aces, relations):
    out = tmp_path / "out"
    cases = {}
    cases["missing"] = (slam_log(tmp_path / "nope.clf", "--out", out), f"{tmp_path / 'nope.clf'}: no such file")
    cases["folder"] = (slam_log(tmp_path, "--out", out), f"{tmp_path}: is a folder")
    empty = write_log(tmp_path, HEADER + ["ODOM 0 0 0 0 0 0 1.0 nohost 1.0"], name="empty.clf")
    cases["no scans"] = (slam_log(empty, "--out", out), f"{empty}: no laser scans")
    bad_rel = tmp_path / "bad.relations"
    bad_rel.write_text("1.0 2.0 0.1\n")
    cases["bad relations"] = (slam_log(aces, "--out", out, "--relations", bad_rel), f"{bad_rel}:1: bad relation")
    cases["missing relations"] = (slam_log(aces, "--out", out, "--relations", tmp_path / "x.relations"),
                                  f"{tmp_path / 'x.relations'}: cannot read the relations")
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    cases["out is a file"] = (slam_log(aces, "--out", blocker / "sub"), f"{blocker / 'sub'}: cannot create")
    cases["missing ini"] = (slam_log(aces, "--out", out, "--ini", tmp_path / "no.ini"),
                            f"{tmp_path / 'no.ini'}: no such ini file")
    for name, (proc, message) in cases.items():
        assert proc.returncode == 1, f"{name}: exit {proc.returncode}\n{proc.stderr}"
        assert f"slam_log: error: {message}" in proc.stderr, f"{name}:\n{proc.stderr}"
        assert "Traceback" not in proc.stderr, name
    assert not out.exists() or not any(out.iterdir())


def test_relations_of_another_log_are_an_error_after_the_map_is_written(aces, tmp_path):
    other = slam_datasets() / "fr079" / "fr079.relations"
    proc = slam_log(aces, "--out", tmp_path, "--max-scans", 50, "--method", "icp", "--relations", other)
    assert proc.returncode == 1
    assert f"slam_log: error: {other}: no relation could be scored" in proc.stderr
    assert (tmp_path / "map.yaml").is_file() and "trans_error_m" not in proc.stdout


def test_bad_bag_topics_and_frames_are_named(tmp_path):
    pytest.importorskip("rosbag")
    ranges = [2.0] * 181
    bag = write_bag(tmp_path / "b.bag", scans=[(1.0, ranges)], odometry=[(1.0, POSE)],
                    statics=[("base_link", "laser", (0.0, 0.0, 0.0))], scan_topic="/front/scan")
    with pytest.raises(SourceError, match=r"no topic /scan in the bag; its LaserScan topics: /front/scan"):
        open_source(bag, scan_topic="/scan")
    with pytest.raises(SourceError, match=r"topic /tf is tf2_msgs/TFMessage, not sensor_msgs/LaserScan"):
        open_source(bag, scan_topic="/tf")
    with pytest.raises(SourceError, match=r"no tf wheel_odom -> base_link"):
        open_source(bag, odom_frame="wheel_odom")
    lost = write_bag(tmp_path / "c.bag", scans=[(1.0, ranges)], odometry=[(1.0, POSE)],
                     statics=[("base_link", "laser", (0.0, 0.0, 0.0))], laser_frame="lidar")
    with pytest.raises(SourceError, match=r"c.bag: no static tf from base_link to the scans' frame lidar"):
        open_source(lost)
    assert open_source(bag).scan_topic == "/front/scan"                 # the only LaserScan topic
    proc = slam_log(bag, "--out", tmp_path / "o", "--scan-topic", "/scan")
    assert proc.returncode == 1 and f"slam_log: error: {bag}: no topic /scan" in proc.stderr
    import rosbag
    with rosbag.Bag(str(bag), "a") as b:                                   # a second LaserScan topic
        _, msg, t = next(b.read_messages(topics=["/front/scan"]))
        b.write("/rear/scan", msg, t)
    with pytest.raises(SourceError, match=r"2 sensor_msgs/LaserScan topics \(/front/scan, /rear/scan\): name the "
                                          r"one to map with --scan-topic"):
        open_source(bag)
    assert open_source(bag, scan_topic="rear/scan").scan_topic == "/rear/scan"
    garbage = tmp_path / "g.bag"
    garbage.write_bytes(b"#ROSBAG V2.0\nnot really")
    with pytest.raises(SourceError, match=r"g.bag: not a readable bag"):
        open_source(garbage)


def test_malformed_lines_are_reported_and_the_rest_mapped(tmp_path):
    scans = [flaser([1.0 + 0.01 * (i % 7)] * 180, POSE, POSE, 1.0 + 0.1 * i) for i in range(20)]
    bad = [line.rsplit(" ", 30)[0] for line in scans[:7]]             # truncated
    path = write_log(tmp_path, HEADER + bad + scans[7:])
    proc = slam_log(path, "--out", tmp_path / "out", "--method", "icp")
    assert proc.returncode == 0, proc.stderr
    warned = re.findall(r"^slam_log: warning: (.*)$", proc.stderr, re.M)
    assert warned[:5] == [f"{path}:{n}: skipped malformed FLASER line (truncated: 180 beams announced, 161 fields)"
                          for n in range(3, 8)]
    assert warned[5] == "... and 2 more" and len(warned) == 6
    assert len(np.loadtxt(tmp_path / "out" / "trajectory.txt")) == 13


def test_a_gzipped_log(tmp_path):
    import gzip
    lines = HEADER + [flaser([1.0 + 0.01 * (i % 7)] * 180, POSE, POSE, 1.0 + 0.1 * i) for i in range(10)]
    path = tmp_path / "log.clf.gz"
    path.write_bytes(gzip.compress(("\n".join(lines) + "\n").encode()))
    proc = slam_log(path, "--out", tmp_path / "out", "--method", "icp", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert len(np.loadtxt(tmp_path / "out" / "trajectory.txt")) == 10


def test_a_log_source_is_read_in_log_order(tmp_path):
    path = write_log(tmp_path, HEADER + [flaser([1.0] * 180, POSE, POSE, t) for t in (1.0, 1.2, 1.1)])
    src = open_source(path)
    assert isinstance(src, LogSource) and [r.stamp for r in src] == [1.0, 1.2, 1.1]
    assert all(r.odom == POSE and r.range_max == 8.0 for r in src)


def test_help_texts():
    proc = subprocess.run([*SLAM_LOG, "--help"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "LOG_OR_BAG" in proc.stdout and "trans_error_m" in proc.stdout
    from offload_nav.cli.slam_log import build_parser
    flags = [a for a in build_parser()._actions if a.dest != "help"]
    assert len(flags) >= 11
    assert all(a.help and a.help.strip() for a in flags), [a.dest for a in flags if not a.help]


# --- the picture -----------------------------------------------------------------------------------------
def test_png_round_trip_and_a_standard_reader():
    rng = np.random.default_rng(0)
    for img in (rng.integers(0, 256, (7, 5), dtype=np.uint8), rng.integers(0, 256, (4, 9, 3), dtype=np.uint8)):
        data = encode_png(img)
        np.testing.assert_array_equal(decode_png(data), img)
        cv2 = pytest.importorskip("cv2")
        back = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        np.testing.assert_array_equal(back if img.ndim == 2 else back[:, :, ::-1], img)
    with pytest.raises(ValueError, match="uint8"):
        encode_png(np.zeros((2, 2), dtype=np.float32))


def test_map_image_is_y_up_and_cropped():
    from offload_nav.slam.grid_slam import OccupancyGridData
    p = np.full((40, 30), 0.5, dtype=np.float32)
    known = np.zeros(p.shape, dtype=bool)
    known[10:20, 5:15], p[10:20, 5:15] = True, 0.0        # free block
    known[19, 5:15], p[19, 5:15] = True, 1.0              # its top row (max y) a wall
    grid = OccupancyGridData(probability=p, known=known, resolution=0.1, origin_x=-1.0, origin_y=-2.0)
    traj = np.array([[0.0, -0.45, -0.95, 0.0], [1.0, 0.45, -0.95, 0.0]])    # cells (row 10, cols 5..14)
    img = map_image(grid, traj, margin=2)
    assert img.shape == (10 + 4, 10 + 4, 3)
    assert (img[2, 2:12] == 0).all()                       # the wall at the top
    assert (img[11, 2:12] == (255, 0, 0)).all()            # the trajectory along the bottom row of the block
    assert (img[5, 5] == 255).all() and (img[0, 0] == 128).all()
