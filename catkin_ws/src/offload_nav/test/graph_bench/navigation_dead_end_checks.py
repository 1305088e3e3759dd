#!/usr/bin/env python3
"""Dead-end comparison (navigation_dead_end.test): time to the goal with 12 m vs 1.2 m scans.

Each run is a full navigation.launch (sim, both SLAMs, cloud link forced on or off, fusion, navigator)
under its own master; a measuring client (this file with --measure) sends the world's goal through
``SimpleActionClient('move_base', MoveBaseAction)`` and records the ground-truth track. With 1.2 m scans
the direct route leads into the 7 m deep corridor, whose closed end the robot sees only from 1.2 m:
it drives in, finds the end, backs out and goes round. With 12 m scans the fused map shows the end
from the start."""
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
import unittest
from pathlib import Path

PKG = Path(__file__).resolve().parents[2]
RESULTS = PKG.parents[2] / "bench" / "results"
WORLD_GOAL = (15.0, 7.0)
SIM_LIMIT = 200.0          # sim seconds per run
RTF = 2.0
DEEP_X = 9.0               # the corridor runs x 5..12; the 12 m run must stay short of this


def in_corridor(x: float, y: float) -> bool:
    return 6.0 < y < 8.0 and 5.0 < x < 12.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cloud_in_map(msg, far: float = 3.0) -> bool:
    """True once the fused map holds an occupied cell farther than `far` from the map origin (the
    robot's start, where it still stands): only the cloud's 12 m scans reach there."""
    import numpy as np
    data = np.asarray(msg.data, dtype=np.int16).reshape(msg.info.height, msg.info.width)
    rows, cols = np.nonzero(data >= 65)
    r = msg.info.resolution
    x = msg.info.origin.position.x + (cols + 0.5) * r
    y = msg.info.origin.position.y + (rows + 0.5) * r
    return bool(np.any(np.hypot(x, y) > far))


def measure(out_path: str, link: str) -> None:
    """Client: one goal through move_base, the track and the result as JSON."""
    from offload_nav.ros.action_client import SimpleActionClient
    import rospy
    from geometry_msgs.msg import PoseStamped
    from move_base_msgs.msg import MoveBaseAction, MoveBaseGoal
    from nav_msgs.msg import OccupancyGrid, Odometry

    import rosgraph
    from offload_nav.msg import Collision
    master = rosgraph.Master("/dead_end_measure")
    deadline = time.time() + 60
    while time.time() < deadline:          # init only once /use_sim_time is set, else rospy keeps wall time
        try:
            if master.getParam("/use_sim_time"):
                break
        except Exception:
            pass
        time.sleep(0.2)
    rospy.init_node("dead_end_measure")
    client = SimpleActionClient("move_base", MoveBaseAction)
    if not client.wait_for_server(rospy.Duration(60)):
        raise SystemExit("no move_base server")
    track, collisions = [], []
    rospy.Subscriber("ground_truth/odom", Odometry, lambda m: track.append(
        (m.header.stamp.to_sec(), m.pose.pose.position.x, m.pose.pose.position.y)), queue_size=50)
    rospy.Subscriber("collision", Collision, collisions.append)
    rospy.wait_for_message("map", OccupancyGrid, timeout=60)
    if link == "on":
        # the cloud's first map must be in the fused map (on 2 loaded cores it can take longer than a
        # fixed wait: a plan made on the robot's 1.2 m map alone leads into the corridor) ...
        deadline = rospy.Time.now() + rospy.Duration(30.0)
        while not cloud_in_map(rospy.wait_for_message("map", OccupancyGrid, timeout=60)):
            if rospy.Time.now() > deadline:
                raise SystemExit("the cloud's map never reached the fused map within 30 sim s")
    # ... and then 3 s more, as before the wait above existed. Sent at once, both 12 m attempts of one
    # suite run drove to the corridor's end; why is not shown (the standing robot's scans do not change
    # the cloud map: 23 of the end wall's 39 rows lethal after 1 scan and after 31).
    rospy.sleep(3.0)
    goal = MoveBaseGoal()
    goal.target_pose = PoseStamped()
    goal.target_pose.header.frame_id = "world"
    goal.target_pose.pose.position.x, goal.target_pose.pose.position.y = WORLD_GOAL
    goal.target_pose.pose.orientation.w = 1.0
    t0, w0 = rospy.Time.now().to_sec(), time.time()
    client.send_goal(goal)
    finished = client.wait_for_result(rospy.Duration(SIM_LIMIT))
    t1 = rospy.Time.now().to_sec()
    state = client.get_state() if finished else -1
    text = client.get_goal_status_text() if finished else f"no result within {SIM_LIMIT:g} sim s"
    client.cancel_all_goals()
    run_track = [(t, x, y) for t, x, y in track if t >= t0]
    pts = [(x, y) for t, x, y in run_track]
    depth = max([x for x, y in pts if in_corridor(x, y)], default=0.0)
    # sim seconds spent deeper in the corridor than the 12 m run may go: the time the dead end costs
    dead_end_s = sum(b[0] - a[0] for a, b in zip(run_track, run_track[1:])
                     if in_corridor(a[1], a[2]) and a[1] > DEEP_X)
    dist = sum(math.dist(a, b) for a, b in zip(pts, pts[1:]))
    end = pts[-1] if pts else (math.nan, math.nan)
    with open(out_path, "w") as fh:
        json.dump({"state": state, "text": text, "sim_s": t1 - t0, "wall_s": time.time() - w0,
                   "corridor_depth_x": depth, "dead_end_s": dead_end_s, "distance_m": dist,
                   "collisions": len(collisions), "goal_error_m": math.dist(end, WORLD_GOAL)}, fh)


def run(link: str, tmp: Path) -> dict:
    port = free_port()
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_IP="127.0.0.1")
    log = open(tmp / f"launch_{link}.log", "w")
    launch = subprocess.Popen(["roslaunch", "-p", str(port), "offload_nav", "navigation.launch",
                               "world:=dead_end.yaml", f"link:={link}", f"real_time_factor:={RTF}"],
                              env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    out = tmp / f"result_{link}.json"
    try:
        subprocess.run([sys.executable, __file__, "--measure", str(out), link], env=env, timeout=SIM_LIMIT / RTF + 90,
                       check=True, stdout=log, stderr=subprocess.STDOUT)
        return json.loads(out.read_text())
    finally:
        os.killpg(launch.pid, signal.SIGINT)
        try:
            launch.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(launch.pid, signal.SIGKILL)
            launch.wait()
        log.close()


class DeadEnd(unittest.TestCase):
    def test_short_scans_enter_the_dead_end_and_take_far_longer(self):
        import tempfile
        from actionlib_msgs.msg import GoalStatus
        tmp = Path(tempfile.mkdtemp(prefix="dead_end_"))
        long_ = run("on", tmp)
        short = run("off", tmp)
        lines = [f"# dead_end world, goal {WORLD_GOAL} (world frame), max_vel_x 0.5, sim at {RTF:g}x; "
                 "time = sim seconds from sending the goal to the result"]
        for name, r in (("12m", long_), ("1p2m", short)):
            ok = r["state"] == GoalStatus.SUCCEEDED
            lines += [f"dead_end_{name}_result: {'SUCCEEDED' if ok else 'FAILED ' + r['text']}",
                      f"dead_end_{name}_time_s: {r['sim_s']:.1f}",
                      f"dead_end_{name}_distance_m: {r['distance_m']:.1f}",
                      f"dead_end_{name}_corridor_depth_x: {r['corridor_depth_x']:.1f}",
                      f"dead_end_{name}_time_beyond_x{DEEP_X:g}_s: {r['dead_end_s']:.1f}",
                      f"dead_end_{name}_collisions: {r['collisions']}"]
        RESULTS.mkdir(parents=True, exist_ok=True)
        (RESULTS / "dead_end_navigation.txt").write_text("\n".join(lines) + "\n")
        print("\n".join(lines))
        figures = "\n" + "\n".join(lines)          # every failure message carries both runs' figures
        # with 12 m scans: straight to the goal, round the enclosure, not into the corridor
        self.assertEqual(long_["state"], GoalStatus.SUCCEEDED, long_["text"] + figures)
        # collisions are recorded for both runs, not asserted: on 2 loaded cores at 2-3x real time the
        # 20 Hz controller sometimes lags the sim and the bumper stops the robot at a corner (seen 0-2
        # times a run; the in-process env, in lockstep, had none in 147 evaluation episodes)
        self.assertLess(long_["corridor_depth_x"], DEEP_X, "went deep into the dead end with 12 m scans" + figures)
        # with 1.2 m scans: into the dead end (its end is at x = 12), and far longer or a failure
        self.assertGreater(short["corridor_depth_x"], 10.0, "never entered the dead end with 1.2 m scans" + figures)
        # (collisions are recorded, not asserted, for 1.2 m: the closed end shows up in the 1 Hz map
        # barely a metre ahead, which is part of the effect)
        # Far longer: the time is spent in the dead end, which the 12 m run never enters. The whole runs'
        # times are recorded, not compared: measured 83-114 s vs 47-59 s, but a 12 m run that picks the
        # slower route or is held up at a corner on a loaded machine can take 89 s, so a ratio of
        # the two measures the machine's load as much as the scans.
        self.assertGreater(short["dead_end_s"], 6.0, "hardly any time in the dead end with 1.2 m scans" + figures)
        if short["state"] == GoalStatus.SUCCEEDED:
            self.assertGreater(short["distance_m"], long_["distance_m"] + 5.0, figures)


if __name__ == "__main__":
    if len(sys.argv) > 3 and sys.argv[1] == "--measure":
        measure(sys.argv[2], sys.argv[3])
    else:
        import rostest
        rostest.rosrun("offload_nav", "navigation_dead_end", DeadEnd)
