"""Shared by the graph checks (the fault, load, two-robot, bad-input, agent and scan-range ones):
recorders of the live topics on sim time, waits on sim time with a wall-clock guard, the goal, node
liveness and process ids."""
import math
import time
import xmlrpc.client

import rosgraph
import rosnode
import rospy


from offload_nav.core.geometry import compose, inverse

FULL_SYSTEM = ("/jackal_sim", "/scan_clipper_local", "/scan_clipper_cloud", "/robot_slam", "/cloud_slam",
               "/cloud_link", "/map_fusion", "/navigator", "/offload_agent")


def now() -> float:
    return rospy.Time.now().to_sec()


class Recorder:
    """Appends (sim time of arrival, message) of a topic."""

    def __init__(self, topic, kind, queue_size=100):
        self.items = []
        self.sub = rospy.Subscriber(topic, kind, lambda m: self.items.append((now(), m)), queue_size=queue_size)

    def since(self, t0, t1=math.inf):
        return [m for t, m in list(self.items) if t0 <= t <= t1]

    def count(self, t0, t1=math.inf):
        return sum(1 for t, _ in list(self.items) if t0 <= t <= t1)

    def last(self):
        return self.items[-1][1] if self.items else None


def wait_until(pred, sim_timeout, wall_timeout=None, poll=0.05):
    """Waits until pred() is truthy or sim_timeout sim seconds (or wall_timeout wall seconds, default
    3 x sim_timeout + 20) pass; returns pred()'s last value."""
    t_end, w_end = now() + sim_timeout, time.monotonic() + (wall_timeout or 3 * sim_timeout + 20)
    while not rospy.is_shutdown():
        value = pred()
        if value or now() >= t_end or time.monotonic() >= w_end:
            return value
        time.sleep(poll)
    return pred()


def wait_for_subscribers(publisher, count: int = 1, timeout: float = 30.0) -> int:
    """Waits (wall clock) until ``publisher`` has ``count`` subscribers connected; returns how many it has."""
    deadline = time.monotonic() + timeout
    while publisher.get_num_connections() < count and time.monotonic() < deadline and not rospy.is_shutdown():
        time.sleep(0.05)
    return publisher.get_num_connections()


def send_simple_goal(x: float, y: float = 0.0, listeners: int = 2, timeout: float = 60.0):
    """Publishes a map-frame goal on move_base_simple/goal (latched) once ``listeners`` nodes subscribe
    (the navigator and the offload agent both take it from there); returns the publisher (keep it)."""
    from geometry_msgs.msg import PoseStamped
    pub = rospy.Publisher("move_base_simple/goal", PoseStamped, queue_size=1, latch=True)
    wait_for_subscribers(pub, listeners, timeout)
    g = PoseStamped()
    g.header.frame_id, g.header.stamp = "map", rospy.Time.now()
    g.pose.position.x, g.pose.position.y, g.pose.orientation.w = x, y, 1.0
    pub.publish(g)
    return pub


def sim_sleep(seconds):
    wait_until(lambda: False, seconds)


def path_length(truth, t0, t1):
    pts = [(m.pose.pose.position.x, m.pose.pose.position.y) for m in truth.since(t0, t1)]
    return sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(pts, pts[1:]))


def process_running(pid) -> bool:
    """Process ``pid`` exists on this host and is not a zombie (the graph tests run beside their nodes)."""
    try:
        with open(f"/proc/{int(pid)}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except (OSError, IndexError, TypeError, ValueError):
        return False


class NodeProcesses:
    """The process of every node of ``names``, to count crashes by process, not by ping: a node crashed
    when the process it had is gone (or it came back with another PID: respawned). A node that is slow
    to answer one ping under load, or a graph being torn down after the checks, is no crash."""

    def __init__(self, names=FULL_SYSTEM, startup_timeout: float = 30.0):
        # a node launched beside the others may register seconds after the topics the test waited on
        # are up (the agent loads its policy first): wait for it, do not call it missing at once
        deadline = time.monotonic() + startup_timeout
        self.pids = {n: self.pid(n) for n in names}
        while any(p is None for p in self.pids.values()) and time.monotonic() < deadline \
                and not rospy.is_shutdown():
            self.pids.update({n: self.pid(n, attempts=1) for n, p in self.pids.items() if p is None})
            time.sleep(0.5)
        missing = [n for n, p in self.pids.items() if p is None]
        assert not missing, f"nodes not running {startup_timeout:.0f} s after the start: {missing}"

    @staticmethod
    def pid(name, attempts: int = 3):
        for i in range(attempts):
            pid = pid_of(name)
            if pid is not None:
                return pid
            time.sleep(0.5)
        return None

    def respawned(self, name) -> None:
        """A deliberate kill: the node's new process is the one watched from now on."""
        self.pids[name] = self.pid(name)

    def crashed(self) -> list:
        out = []
        for name, pid in self.pids.items():
            if pid is None or not process_running(pid):
                out.append(name)
        return out


def check_all_alive(test, record_as: str, procs: NodeProcesses, faults: int = 0) -> None:
    """The end of a fault test: records the run for the reliability figures (a node whose process died
    counts as a crash, see :class:`NodeProcesses`), then fails ``test`` if any node's process died."""
    from .reliability_log import record
    dead = procs.crashed()
    record(record_as, faults=faults, runs=1, crashes=len(dead), lost=0)
    test.assertEqual(dead, [], "nodes died (their processes are gone)")


def pid_of(name):
    """The process id of node ``name`` (its XMLRPC getPid), or None when it does not answer."""
    try:
        api = rosnode.get_api_uri(rosgraph.Master(rospy.get_name()), name, skip_cache=True)
        if not api:
            return None
        code, _, pid = xmlrpc.client.ServerProxy(api).getPid(rospy.get_name())
        return pid if code == 1 else None
    except (OSError, xmlrpc.client.Error, rosnode.ROSNodeIOException):
        return None


def world_goal_in_map(world):
    """The world's goal in the map frame (jackal_sim puts map at the start pose)."""
    return compose(inverse(world.start), (world.goal[0], world.goal[1], 0.0))[:2]
