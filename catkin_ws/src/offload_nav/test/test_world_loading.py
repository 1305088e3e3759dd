"""World loading: the shipped worlds, YAML and SDF parsing, error messages and the geometry helpers.

The shipped worlds are also checked for what they are meant to show: a start-goal path exists for
the robot (a grid BFS over obstacles inflated by the robot's radius) and each world's case holds.
"""
import collections
import dataclasses
import math
import os

import numpy as np
import pytest

from offload_nav.core.geometry import planar_yaw
from offload_nav.world import load_world
from offload_nav.world.model import (DEFAULT_OBSTACLE_HEIGHT, DEFAULT_WALL_THICKNESS, Box, Cylinder,
                                     NetworkSpec, Sphere, TemperatureSpec, TemperatureZone, WorldError,
                                     footprint_contains, obstacle_extent_2d, quat_to_matrix)
from offload_nav.world.sdf_loader import load_world_sdf, parse_sdf
from offload_nav.world.yaml_loader import MAX_FILE_BYTES, load_world_yaml, parse_world_dict

from support.reliability_log import FIELDS, module_tally

pytestmark = pytest.mark.reliability
COUNTS = dict.fromkeys(FIELDS, 0)
_tally = module_tally("bad_world_files", COUNTS)

HERE = os.path.dirname(os.path.abspath(__file__))
WORLDS = os.path.join(HERE, "..", "worlds")
YAML_WORLDS = ["open_room", "dead_end", "office", "cylinders", "out_of_range"]
ROBOT_RADIUS = 0.35          # disc around the ~0.51 x 0.43 m footprint
SHORT_LASER, LONG_LASER = 1.2, 12.0
GRID = 0.05


def world_path(name):
    return os.path.join(WORLDS, name)


def yaw_of(q):
    return planar_yaw(q)


def by_name(world, name):
    matches = [o for o in world.obstacles if o.name == name]
    assert len(matches) == 1, f"no single obstacle named {name}"
    return matches[0]


# --- Independent 2D geometry for the reachability checks (upright obstacles only) ----------------

def distance_field(obstacles, x, y):
    """Distance from the points (x, y) (arrays) to the nearest obstacle footprint."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    d = np.full(x.shape, np.inf)
    for ob in obstacles:
        cx, cy = ob.center[0], ob.center[1]
        if isinstance(ob, Box):
            c, s = math.cos(yaw_of(ob.orientation)), math.sin(yaw_of(ob.orientation))
            lx, ly = c * (x - cx) + s * (y - cy), -s * (x - cx) + c * (y - cy)
            dist = np.hypot(np.maximum(np.abs(lx) - ob.size[0] / 2, 0),
                            np.maximum(np.abs(ly) - ob.size[1] / 2, 0))
        else:
            dist = np.maximum(np.hypot(x - cx, y - cy) - ob.radius, 0)
        d = np.minimum(d, dist)
    return d


def bfs_path_length(world, radius, res=GRID):
    """Length (m) of the shortest 4-connected grid path from start to goal for a disc of
    ``radius``, or None if the goal cannot be reached."""
    xmin, ymin, xmax, ymax = world.bounds
    xs, ys = np.arange(xmin + res / 2, xmax, res), np.arange(ymin + res / 2, ymax, res)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    free = distance_field(world.obstacles, gx, gy) > radius

    def cell(p):
        return (int((p[0] - xmin) / res), int((p[1] - ymin) / res))

    start, goal = cell(world.start), cell(world.goal)
    if not (free[start] and free[goal]):
        return None
    dist = np.full(free.shape, -1, dtype=np.int64)
    dist[start] = 0
    queue = collections.deque([start])
    while queue:
        i, j = queue.popleft()
        if (i, j) == goal:
            return dist[i, j] * res
        for ni, nj in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            if 0 <= ni < free.shape[0] and 0 <= nj < free.shape[1] and free[ni, nj] \
                    and dist[ni, nj] < 0:
                dist[ni, nj] = dist[i, j] + 1
                queue.append((ni, nj))
    return None


def ray_hit(world, x, y, angle, max_range=50.0, step=0.01):
    """Distance along the ray to the first obstacle footprint (inf if none within max_range)."""
    t = np.arange(0.0, max_range, step)
    d = distance_field(world.obstacles, x + t * math.cos(angle), y + t * math.sin(angle))
    hits = np.nonzero(d <= 0)[0]
    return t[hits[0]] if len(hits) else math.inf


# --- Shipped worlds --------------------------------------------------------------------------------

EXPECTED_COUNTS = {  # (walls, boxes, cylinders) in the file; 4 boundary walls come on top
    "open_room": (0, 4, 5), "dead_end": (5, 2, 2), "office": (8, 7, 3),
    "cylinders": (0, 0, 39), "out_of_range": (4, 4, 5)}


@pytest.mark.parametrize("name", YAML_WORLDS)
def test_shipped_world_loads(name):
    path = world_path(name + ".yaml")
    w = load_world(path)
    assert w.name == name and w.source == path
    walls, boxes, cylinders = EXPECTED_COUNTS[name]
    kinds = collections.Counter(o.name.split("[")[0] for o in w.obstacles)
    assert kinds["walls"] == walls and kinds["boxes"] == boxes and kinds["cylinders"] == cylinders
    assert len(w.obstacles) == walls + boxes + cylinders + 4
    assert w.network is not None and w.network.range > 0
    xmin, ymin, xmax, ymax = w.bounds
    assert xmin < w.network.access_point[0] < xmax and ymin < w.network.access_point[1] < ymax
    assert isinstance(w.temperature, TemperatureSpec)
    with open(path) as fh:
        assert fh.readline().startswith(f"# {name}:"), "world lacks its comment header"


@pytest.mark.parametrize("name", YAML_WORLDS)
def test_shipped_world_start_goal_connected(name):
    w = load_world(world_path(name + ".yaml"))
    length = bfs_path_length(w, ROBOT_RADIUS)
    assert length is not None, f"{name}: no free path for a {ROBOT_RADIUS} m disc"
    assert length >= math.dist(w.start[:2], w.goal) - 2 * GRID


def test_bfs_detects_a_blocked_world():
    """The connectivity check itself must be able to fail."""
    w = load_world_yaml(world_path("open_room.yaml"))
    wall = Box((7.0, 5.0, 0.5), (0.1, 10.2, 1.0), name="blocker")
    blocked = dataclasses.replace(w, obstacles=w.obstacles + (wall,))
    assert bfs_path_length(blocked, ROBOT_RADIUS) is None


def test_dead_end_case():
    w = load_world(world_path("dead_end.yaml"))
    sx, sy, _ = w.start
    toward_goal = math.atan2(w.goal[1] - sy, w.goal[0] - sx)
    back_wall = ray_hit(w, sx, sy, toward_goal)
    # The straight line is blocked by the dead end, out of the short laser's reach but in the long's.
    assert SHORT_LASER + 6.0 < back_wall < LONG_LASER
    assert back_wall < math.dist((sx, sy), w.goal)
    # The corridor is the way the straight line goes: walls on both sides, ~2 m apart.
    mid_x = sx + back_wall / 2
    left, right = ray_hit(w, mid_x, sy, math.pi / 2), ray_hit(w, mid_x, sy, -math.pi / 2)
    assert 1.6 <= left + right <= 2.2
    # The real route goes around: much longer than the straight line.
    assert bfs_path_length(w, ROBOT_RADIUS) > 1.8 * math.dist((sx, sy), w.goal)
    assert w.network.distance_to_edge(sx, sy) > 15.0


def test_office_case():
    w = load_world(world_path("office.yaml"))
    sx, sy, _ = w.start
    assert ray_hit(w, sx, sy, math.atan2(w.goal[1] - sy, w.goal[0] - sx)) < \
        math.dist((sx, sy), w.goal), "start and goal should be in different rooms"
    assert 20.0 * 14.0 * 0.9 <= (w.bounds[2] - w.bounds[0]) * (w.bounds[3] - w.bounds[1])


def test_cylinders_case():
    w = load_world(world_path("cylinders.yaml"))
    cyl = [o for o in w.obstacles if isinstance(o, Cylinder)]
    assert 30 <= len(cyl) <= 40
    assert all(0.15 <= c.radius <= 0.4 for c in cyl)
    # A route with gaps of at least 1.2 m between cylinders exists.
    assert bfs_path_length(w, 0.6) is not None
    sx, sy, _ = w.start
    assert ray_hit(w, sx, sy, math.atan2(w.goal[1] - sy, w.goal[0] - sx)) < \
        math.dist((sx, sy), w.goal), "the straight diagonal should be cluttered"


def test_out_of_range_case():
    w = load_world(world_path("out_of_range.yaml"))
    net = w.network
    assert net.distance_to_edge(*w.start[:2]) > 0 > net.distance_to_edge(*w.goal)
    assert w.bounds[2] - w.bounds[0] >= 35.0
    assert sum(1 for o in w.obstacles if not o.name.startswith("boundary")) >= 5


# --- YAML geometry ---------------------------------------------------------------------------------

def test_boundary_walls_inner_faces_on_bounds():
    w = load_world(world_path("office.yaml"))
    xmin, ymin, xmax, ymax = w.bounds
    t = DEFAULT_WALL_THICKNESS
    walls = {n: by_name(w, "boundary_" + n) for n in ("north", "south", "east", "west")}
    assert walls["north"].center[1] - walls["north"].size[1] / 2 == pytest.approx(ymax)
    assert walls["south"].center[1] + walls["south"].size[1] / 2 == pytest.approx(ymin)
    assert walls["east"].center[0] - walls["east"].size[0] / 2 == pytest.approx(xmax)
    assert walls["west"].center[0] + walls["west"].size[0] / 2 == pytest.approx(xmin)
    for wall in walls.values():
        assert min(wall.size[:2]) == pytest.approx(t)
        assert wall.size[2] == DEFAULT_OBSTACLE_HEIGHT
    # Corners are closed: the north wall spans past both side walls' inner faces.
    north = walls["north"]
    assert north.center[0] - north.size[0] / 2 <= xmin - t + 1e-9
    assert north.center[0] + north.size[0] / 2 >= xmax + t - 1e-9
    for x, y in [(xmin - t / 2, ymax + t / 2), (xmax + t / 2, ymin - t / 2)]:
        assert any(footprint_contains(b, x, y) for b in walls.values())


def test_wall_box_geometry(tmp_path):
    p = tmp_path / "w.yaml"
    p.write_text("bounds: [0, 0, 10, 10]\nwalls: [[1, 1, 4, 5], [6, 2, 6, 8, 0.3]]\n"
                 "start: [8, 1, 0]\ngoal: [9, 9]\n")
    w = load_world_yaml(p)
    wall = by_name(w, "walls[0]")
    assert wall.center == pytest.approx((2.5, 3.0, DEFAULT_OBSTACLE_HEIGHT / 2))
    assert wall.size == pytest.approx((5.0 + DEFAULT_WALL_THICKNESS, DEFAULT_WALL_THICKNESS,
                                       DEFAULT_OBSTACLE_HEIGHT))
    assert yaw_of(wall.orientation) == pytest.approx(math.atan2(4, 3))
    thick = by_name(w, "walls[1]")
    assert thick.size == pytest.approx((6.3, 0.3, 1.0))
    assert yaw_of(thick.orientation) == pytest.approx(math.pi / 2)
    # The end points lie inside the box (lengthened by half the thickness at each end).
    assert footprint_contains(wall, 1.0, 1.0) and footprint_contains(wall, 4.0, 5.0)
    assert not footprint_contains(wall, 2.5, 3.2)


def test_boxes_and_cylinders_geometry(tmp_path):
    p = tmp_path / "w.yaml"
    p.write_text("bounds: [0, 0, 10, 10]\nboxes: [[3, 3, 2, 1, 0.5], [7, 7, 1, 1]]\n"
                 "cylinders: [[5, 8, 0.4]]\nstart: [1, 1]\ngoal: [9, 1]\n")
    w = load_world_yaml(p)
    b = by_name(w, "boxes[0]")
    assert b.center == pytest.approx((3, 3, 0.5)) and b.size == pytest.approx((2, 1, 1.0))
    assert yaw_of(b.orientation) == pytest.approx(0.5)
    assert yaw_of(by_name(w, "boxes[1]").orientation) == 0.0
    c = by_name(w, "cylinders[0]")
    assert c.center == pytest.approx((5, 8, 0.5)) and c.radius == 0.4 and c.length == 1.0
    assert w.start == (1.0, 1.0, 0.0) and w.name == "w"


# --- YAML errors -----------------------------------------------------------------------------------

GOOD = ("bounds: [0, 0, 10, 10]\nwalls: [[2, 2, 2, 8]]\nboxes: [[5, 5, 1, 1, 0.3]]\n"
        "cylinders: [[8, 8, 0.3]]\nstart: [1, 1, 0]\ngoal: [9, 1]\n")


def write(tmp_path, text, name="bad.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def expect_error(path, *fragments, **overrides):
    with pytest.raises(WorldError) as info:
        load_world(path, **overrides)
    msg = str(info.value)
    assert msg.startswith(path), msg
    for f in fragments:
        assert f in msg, f"{f!r} not in {msg!r}"
    return msg


def test_good_fixture_loads(tmp_path):
    assert len(load_world(write(tmp_path, GOOD)).obstacles) == 3 + 4


@pytest.mark.parametrize("text, fragments", [
    (GOOD.replace("start: [1, 1, 0]\n", ""), ["field 'start'", "missing"]),
    (GOOD.replace("goal: [9, 1]\n", ""), ["field 'goal'", "missing"]),
    (GOOD.replace("bounds: [0, 0, 10, 10]\n", ""), ["field 'bounds'", "missing"]),
    (GOOD.replace("walls: [[2, 2, 2, 8]]", "walls: [[2, 2, 2, 8], [1, 2, 3]]"),
     ["field 'walls[1]'", "expected 4 or 5 numbers, got 3"]),
    (GOOD.replace("walls: [[2, 2, 2, 8]]", "walls: [[2, 2, 2, 2]]"), ["walls[0]", "zero-length"]),
    (GOOD.replace("walls: [[2, 2, 2, 8]]", "walls: [[2, 2, 2, 8, 0]]"),
     ["field 'walls[0][4]' (thickness)", "must be > 0"]),
    (GOOD.replace("walls: [[2, 2, 2, 8]]", "walls: 3"), ["field 'walls'", "expected a list"]),
    (GOOD.replace("[5, 5, 1, 1, 0.3]", "[5, .nan, 1, 1, 0.3]"),
     ["field 'boxes[0][1]' (cy)", "finite"]),
    (GOOD.replace("[5, 5, 1, 1, 0.3]", "[5, 5, -.inf, 1, 0.3]"), ["boxes[0][2]", "finite"]),
    (GOOD.replace("[0, 0, 10, 10]", "[-1.0e+300, 0, 1.0e+300, 10]"), ["bounds[0]", "out of range"]),
    (GOOD.replace("[0, 0, 10, 10]", "[0, 0, 1%s, 10]" % ("0" * 400)), ["bounds[2]", "out of range"]),
    (GOOD.replace("[5, 5, 1, 1, 0.3]", "[5, 5, 1, 0, 0.3]"),
     ["field 'boxes[0][3]' (size_y)", "must be > 0"]),
    (GOOD.replace("start: [1, 1, 0]", "start: [1, true, 0]"),
     ["field 'start[1]' (y)", "expected a number, got bool"]),
    (GOOD.replace("start: [1, 1, 0]", "start: [1, '1', 0]"), ["start[1]", "got str"]),
    (GOOD.replace("[8, 8, 0.3]", "[8, 8, -0.3]"), ["field 'cylinders[0][2]' (radius)", "> 0"]),
    (GOOD + "robots: 3\nzzz: 1\n", ["unknown top-level key(s) robots, zzz"]),
    (GOOD.replace("start: [1, 1, 0]", "start: [5.2, 5.2, 0]"),
     ["field 'start'", "inside obstacle 'boxes[0]'"]),
    (GOOD.replace("goal: [9, 1]", "goal: [8.1, 7.9]"), ["field 'goal'", "'cylinders[0]'"]),
    (GOOD.replace("goal: [9, 1]", "goal: [2.03, 5]"), ["field 'goal'", "'walls[0]'"]),
    (GOOD.replace("goal: [9, 1]", "goal: [11, 1]"), ["field 'goal'", "outside the bounds"]),
    (GOOD.replace("[0, 0, 10, 10]", "[10, 0, 0, 10]"), ["field 'bounds'", "xmin < xmax"]),
    (GOOD.replace("[0, 0, 10, 10]", "[0, 10, 10, 10]"), ["field 'bounds'", "ymin < ymax"]),
    (GOOD + "network: {access_point: [1, 1], range: 0}\n", ["field 'network.range'", "> 0"]),
    (GOOD + "network: {access_point: [1, 1], range: -3}\n", ["field 'network.range'", "> 0"]),
    (GOOD + "network: {access_point: [1, 1]}\n", ["field 'network.range'", "missing"]),
    (GOOD + "network: {access_point: [1, 1], range: 5, power: 3}\n",
     ["field 'network'", "unknown key(s) power"]),
    (GOOD + "network: {access_point: [1, 1], range: 5, bandwidth: 0}\n",
     ["field 'network.bandwidth'", "> 0"]),
    (GOOD + "temperature: {zones: [{center: [1, 1], radius: -2, celsius: 40}]}\n",
     ["field 'temperature.zones[0].radius'", "> 0"]),
    (GOOD + "temperature: {zones: [{center: [1, 1], radius: 2}]}\n",
     ["field 'temperature.zones[0].celsius'", "missing"]),
    (GOOD + "temperature: {ambient: -300}\n", ["field 'temperature.ambient'", "absolute zero"]),
    (GOOD + "name: [a]\n", ["field 'name'"]),
    ("- 1\n- 2\n", ["expected a mapping", "list"]),
    ("just a string\n", ["expected a mapping"]),
    ("", ["expected a mapping"]),
    ("bounds: [0, 0\n", ["not valid YAML"]),
    ("!!python/object/apply:os.system ['true']\n", ["not valid YAML"]),
])
def test_yaml_errors_name_the_field(tmp_path, text, fragments):
    COUNTS["inputs"] += 1
    expect_error(write(tmp_path, text), *fragments)


def test_too_large_file(tmp_path):
    COUNTS["inputs"] += 1
    path = str(tmp_path / "huge.yaml")
    with open(path, "w") as fh:
        fh.write(GOOD)
        fh.write("#" * (MAX_FILE_BYTES + 1) + "\n")
    expect_error(path, "too large")


def test_missing_file(tmp_path):
    COUNTS["inputs"] += 1
    expect_error(str(tmp_path / "nope.yaml"), "cannot read")


def test_not_utf8(tmp_path):
    COUNTS["inputs"] += 1
    p = tmp_path / "bin.yaml"
    p.write_bytes(b"name: \xff\xfe\n")
    expect_error(str(p), "UTF-8")


def test_parse_world_dict_directly():
    w = parse_world_dict({"bounds": [0, 0, 4, 4], "start": [1, 1], "goal": [3, 3]}, "mem")
    assert w.source == "mem" and len(w.obstacles) == 4 and w.network is None
    with pytest.raises(WorldError, match="^mem: expected a mapping"):
        parse_world_dict([1, 2], "mem")


# --- YAML overrides --------------------------------------------------------------------------------

def test_overrides_replace_file_values(tmp_path):
    path = write(tmp_path, GOOD + "network: {access_point: [1, 1], range: 5}\n")
    net = NetworkSpec((2.0, 2.0), 7.0, bandwidth=1e6)
    temp = TemperatureSpec(20.0, 22.0, (TemperatureZone((3.0, 3.0), 1.0, 50.0),))
    w = load_world(path, start=(9, 9, 1.0), goal=(1, 9), network=net, temperature=temp,
                   bounds=(-1, -1, 12, 12))
    assert w.start == (9.0, 9.0, 1.0) and w.goal == (1.0, 9.0)
    assert w.network == net and w.temperature == temp and w.bounds == (-1, -1, 12, 12)
    assert by_name(w, "boundary_north").center[1] == pytest.approx(12.05)
    assert load_world(path, network=None).network is None
    assert load_world(path, start=None).start == (1.0, 1.0, 0.0)   # None: keep the file's


def test_overrides_are_validated(tmp_path):
    COUNTS["inputs"] += 1
    path = write(tmp_path, GOOD)
    expect_error(path, "(override)", "field 'start'", "inside obstacle 'boxes[0]'",
                 start=(5, 5, 0))
    expect_error(path, "(override)", "field 'goal'", "expected 2 numbers", goal=(1, 2, 3))
    expect_error(path, "(override)", "field 'network.range'", "> 0",
                 network=NetworkSpec((1.0, 1.0), -1.0))
    expect_error(path, "(override)", "field 'bounds'", bounds=(5, 5, 1, 1))
    expect_error(path, "field 'goal'", "outside the bounds", bounds=(0, 0, 5, 5))
    with pytest.raises(TypeError, match="strat"):
        load_world(path, strat=(1, 1, 0))


# --- SDF -------------------------------------------------------------------------------------------

def rpy_matrix(roll, pitch, yaw):
    """Independent reference: SDF's R = Rz(yaw) Ry(pitch) Rx(roll) as a numpy matrix."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def homogeneous(pose):
    m = np.eye(4)
    m[:3, :3] = rpy_matrix(*pose[3:])
    m[:3, 3] = pose[:3]
    return m


def sdf_doc(models, includes=""):
    return f'<?xml version="1.0"?><sdf version="1.6"><world name="t">{includes}{models}</world></sdf>'


def sdf_model(name, body, static="true", pose="0 0 0 0 0 0"):
    return f'<model name="{name}"><static>{static}</static><pose>{pose}</pose>{body}</model>'


BOX_LINK = ('<link name="l"><collision name="c"><geometry><box><size>1 1 1</size></box>'
            '</geometry></collision></link>')


def write_sdf(tmp_path, text, name="t.sdf", sidecar="start: [5, 5]\ngoal: [6, 6]\n"):
    p = tmp_path / name
    p.write_text(text)
    if sidecar is not None:
        (tmp_path / (os.path.splitext(name)[0] + ".yaml")).write_text(sidecar)
    return str(p)


def test_sdf_example_loads():
    path = world_path("sdf_example.sdf")
    w = load_world(path)
    assert w.name == "sdf_example_room" and w.source == path
    kinds = collections.Counter(type(o).__name__ for o in w.obstacles)
    assert kinds == {"Box": 6, "Cylinder": 1}          # 4 walls + 2 shelf parts; planes skipped
    assert not any(o.name.startswith("boundary") for o in w.obstacles)
    # Sidecar values.
    assert w.start == (-3.0, 2.0, 0.0) and w.goal == (3.0, -2.0)
    assert w.network.access_point == (0.0, 0.0) and w.network.range == 10.0
    assert w.temperature.at(2.5, 2.0) == 38.0 and w.temperature.at(0, 0) == 24.0
    # Bounds derived from the obstacles (walls reach +-4.1 by +-3.1) padded by 0.5 m.
    assert w.bounds == pytest.approx((-4.6, -3.6, 4.6, 3.6))
    east = by_name(w, "wall_east::link::collision")
    assert obstacle_extent_2d(east) == pytest.approx((4.0, -3.1, 4.1, 3.1))
    pillar = by_name(w, "pillar::link::collision")
    assert pillar.center == pytest.approx((1.5, 1.0, 0.5)) and pillar.radius == 0.25
    assert bfs_path_length(w, ROBOT_RADIUS) is not None


def test_sdf_example_composed_poses():
    w = load_world(world_path("sdf_example.sdf"))
    model = homogeneous([-1.0, -1.0, 0, 0, 0, math.radians(30)])
    base = model @ homogeneous([0.5, 0, 0.25, 0, 0, 0])
    top = model @ homogeneous([0, 0.8, 0.4, 0, 0, math.radians(45)]) @ homogeneous([0.2, 0, 0, 0, 0, 0])
    for name, ref, yaw in (("shelf::base::collision", base, 30), ("shelf::top::collision", top, 75)):
        ob = by_name(w, name)
        assert ob.center == pytest.approx(tuple(ref[:3, 3]), abs=1e-9)
        assert np.allclose(quat_to_matrix(ob.orientation), ref[:3, :3], atol=1e-9)
        assert math.degrees(yaw_of(ob.orientation)) == pytest.approx(yaw)
    # By hand: the link's 0.8 m along the model's y, then 0.2 m along the 75 degree direction.
    top_box = by_name(w, "shelf::top::collision")
    assert top_box.center[0] == pytest.approx(-1 - 0.8 * math.sin(math.radians(30))
                                              + 0.2 * math.cos(math.radians(75)))
    assert top_box.center[1] == pytest.approx(-1 + 0.8 * math.cos(math.radians(30))
                                              + 0.2 * math.sin(math.radians(75)))


def test_sdf_full_3d_composition(tmp_path):
    model_pose, link_pose, col_pose = [1, 2, 0.5, 0.3, -0.2, 1.1], [0.4, -0.3, 0.2, 1.2, 0.5, -0.7], \
        [0.1, 0.6, -0.2, -0.4, 0.9, 0.25]
    body = (f'<link name="l"><pose>{" ".join(map(str, link_pose))}</pose>'
            f'<collision name="c"><pose>{" ".join(map(str, col_pose))}</pose>'
            f'<geometry><cylinder><radius>0.2</radius><length>0.5</length></cylinder></geometry>'
            f'</collision><collision name="s"><pose>{" ".join(map(str, col_pose))}</pose>'
            f'<geometry><sphere><radius>0.3</radius></sphere></geometry></collision></link>')
    text = sdf_doc(sdf_model("m", body, pose=" ".join(map(str, model_pose))))
    _, obstacles = parse_sdf(text, "mem.sdf")
    ref = homogeneous(model_pose) @ homogeneous(link_pose) @ homogeneous(col_pose)
    cyl, sph = obstacles
    assert isinstance(cyl, Cylinder) and isinstance(sph, Sphere)
    assert cyl.center == pytest.approx(tuple(ref[:3, 3]))
    assert np.allclose(quat_to_matrix(cyl.orientation), ref[:3, :3])
    assert sph.center == pytest.approx(tuple(ref[:3, 3])) and sph.radius == 0.3


def test_sdf_pose_degrees_and_quaternion(tmp_path):
    body = BOX_LINK
    _, (deg,) = parse_sdf(sdf_doc(sdf_model("m", body).replace(
        "<pose>0 0 0 0 0 0</pose>", '<pose degrees="true">1 2 3 0 0 90</pose>')), "mem")
    assert math.degrees(yaw_of(deg.orientation)) == pytest.approx(90)
    _, (quat,) = parse_sdf(sdf_doc(sdf_model("m", body).replace(
        "<pose>0 0 0 0 0 0</pose>", '<pose rotation_format="quat_xyzw">1 2 3 0 0 2 2</pose>')), "mem")
    assert math.degrees(yaw_of(quat.orientation)) == pytest.approx(90)


def test_sdf_sidecar_name_bounds_and_explicit_sidecar(tmp_path):
    text = sdf_doc(sdf_model("m", BOX_LINK, pose="3 3 0.5 0 0 0"))
    path = write_sdf(tmp_path, text, sidecar="name: room\nbounds: [0, 0, 10, 10]\n"
                                             "start: [1, 1, 0.5]\ngoal: [8, 8]\n")
    w = load_world(path)
    assert w.name == "room" and w.bounds == (0, 0, 10, 10) and w.start == (1, 1, 0.5)
    other = tmp_path / "other.yaml"
    other.write_text("start: [9, 1]\ngoal: [1, 9]\n")
    w2 = load_world_sdf(path, sidecar=str(other))
    assert w2.start == (9, 1, 0) and w2.name == "t"
    # Derived bounds include the start and goal.
    assert w2.bounds == pytest.approx((0.5, 0.5, 9.5, 9.5))


def test_sdf_start_override_and_missing_start(tmp_path):
    path = write_sdf(tmp_path, sdf_doc(sdf_model("m", BOX_LINK)), sidecar=None)
    # Missing start: the error names both places it could come from.
    expect_error(path, "field 'start'", "missing", "sidecar", "t.yaml", "override start=")
    expect_error(path, "field 'goal'", "missing", "t.yaml", "override goal=", start=(2, 0, 0))
    w = load_world(path, start=(2, 0, 0.0), goal=(-2, 0))
    assert w.start == (2.0, 0.0, 0.0) and w.goal == (-2.0, 0.0) and w.network is None
    expect_error(path, "field 'start' (override)", "inside obstacle 'm::l::c'",
                 start=(0.1, 0.1, 0), goal=(-2, 0))
    # An override beats the sidecar.
    sided = write_sdf(tmp_path, sdf_doc(sdf_model("m", BOX_LINK)), name="s.sdf")
    assert load_world(sided).start == (5.0, 5.0, 0.0)
    assert load_world(sided, start=(-3, -3, 1.0)).start == (-3.0, -3.0, 1.0)
    (tmp_path / "s.yaml").write_text("start: [0.2, 0.2]\ngoal: [6, 6]\n")
    expect_error(sided, "field 'start' (from ", "s.yaml)", "inside obstacle 'm::l::c'")


@pytest.mark.parametrize("text, fragments", [
    (sdf_doc(sdf_model("mover", BOX_LINK, static="false")), ["model 'mover'", "not static"]),
    (sdf_doc(sdf_model("mover", BOX_LINK).replace("<static>true</static>", "")),
     ["model 'mover'", "not static"]),
    (sdf_doc(sdf_model("statue", '<link name="body"><collision name="c"><geometry><mesh><uri>'
                                 'model://x/a.dae</uri></mesh></geometry></collision></link>')),
     ["model 'statue'", "link 'body'", "<mesh>"]),
    (sdf_doc(sdf_model("m", BOX_LINK.replace("<size>1 1 1</size>", "<size>1 1</size>"))),
     ["model 'm'", "size"]),
    (sdf_doc(sdf_model("m", BOX_LINK.replace("<size>1 1 1</size>", "<size>1 -1 1</size>"))),
     ["model 'm'", "> 0"]),
    (sdf_doc(sdf_model("m", BOX_LINK.replace("<size>1 1 1</size>", "<size>1 nan 1</size>"))),
     ["model 'm'", "finite"]),
    (sdf_doc(sdf_model("m", BOX_LINK, pose="0 0 0 0 0")), ["model 'm'", "<pose>"]),
    (sdf_doc(sdf_model("m", BOX_LINK, pose="1e300 0 0 0 0 0")), ["model 'm'", "out of range"]),
    (sdf_doc(sdf_model("m", BOX_LINK, pose="0 0 0 0 zero 0")), ["model 'm'", "non-number"]),
    (sdf_doc("", includes="<include><uri>model://ground_plane</uri></include>"
                          "<include><uri>model://cafe_table</uri></include>"),
     ["model://cafe_table"]),
    (sdf_doc(sdf_model("m", BOX_LINK + sdf_model("inner", BOX_LINK))), ["model 'm'", "nested"]),
    ("<sdf version='1.6'></sdf>", ["exactly one <world>"]),
    ("<robot/>", ["<sdf>"]),
    ("<sdf><world>", ["not valid XML"]),
])
def test_sdf_errors(tmp_path, text, fragments):
    COUNTS["inputs"] += 1
    expect_error(write_sdf(tmp_path, text), *fragments)


BILLION_LAUGHS = """<?xml version="1.0"?>
<!DOCTYPE lolz [
 <!ENTITY lol "lol">
 <!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
 <!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">
 <!ENTITY lol4 "&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;">
]>
<sdf><world name="&lol4;"></world></sdf>
"""

EXTERNAL_ENTITY = """<?xml version="1.0"?>
<!DOCTYPE sdf [<!ENTITY xxe SYSTEM "file:///etc/passwd">]>
<sdf><world name="&xxe;"></world></sdf>
"""


@pytest.mark.parametrize("text", [BILLION_LAUGHS, EXTERNAL_ENTITY,
                                  '<!DOCTYPE sdf><sdf><world name="w"/></sdf>'])
def test_sdf_unsafe_xml_refused(tmp_path, text):
    COUNTS["inputs"] += 1
    expect_error(write_sdf(tmp_path, text), "unsafe XML")


def test_sdf_sidecar_with_geometry_rejected(tmp_path):
    COUNTS["inputs"] += 1
    path = write_sdf(tmp_path, sdf_doc(sdf_model("m", BOX_LINK)),
                     sidecar="start: [5, 5]\ngoal: [6, 6]\nboxes: [[1, 1, 1, 1]]\n")
    with pytest.raises(WorldError, match=r"t\.yaml: field 'boxes': geometry is not allowed"):
        load_world(path)


def test_sdf_sidecar_errors(tmp_path):
    COUNTS["inputs"] += 1
    path = write_sdf(tmp_path, sdf_doc(sdf_model("m", BOX_LINK)),
                     sidecar="start: [5, 5]\ngoal: [6, 6]\nnetwork: {access_point: [0, 0], range: 0}\n")
    with pytest.raises(WorldError, match=r"t\.yaml: field 'network.range': must be > 0"):
        load_world(path)
    (tmp_path / "t.yaml").write_text("start: [5, 5]\ngoal: [6, 6]\nfoo: 1\n")
    with pytest.raises(WorldError, match=r"t\.yaml: unknown top-level key\(s\) foo"):
        load_world(path)
    with pytest.raises(WorldError, match="cannot read"):
        load_world_sdf(path, sidecar=str(tmp_path / "missing.yaml"))


def test_sdf_too_large_and_missing(tmp_path):
    COUNTS["inputs"] += 1
    path = str(tmp_path / "big.sdf")
    with open(path, "w") as fh:
        fh.write(sdf_doc("") + " " * MAX_FILE_BYTES)
    expect_error(path, "too large")
    expect_error(str(tmp_path / "none.sdf"), "cannot read")


def test_sdf_ignored_elements_and_plane_only_model(tmp_path):
    plane = ('<link name="g"><collision name="c"><geometry><plane><normal>0 0 1</normal></plane>'
             '</geometry></collision></link>')
    text = sdf_doc(sdf_model("ground", plane) + sdf_model("m", BOX_LINK, pose="0 0 0.5 0 0 0"),
                   includes="<include><uri>model://sun</uri></include><light name='x'/><gui/>"
                            "<physics/><scene/>")
    name, obstacles = parse_sdf(text, "mem")
    assert name == "t" and [o.name for o in obstacles] == ["m::l::c"]


# --- Helpers: footprints, temperature, network, dispatch -------------------------------------------

def test_footprint_of_rotated_solids():
    lying = Cylinder((0, 0, 0.3), 0.3, 2.0, orientation=(math.sin(math.pi / 4), 0, 0,
                                                            math.cos(math.pi / 4)))   # axis along y
    assert footprint_contains(lying, 0.0, 0.95) and footprint_contains(lying, 0.29, -0.9)
    assert not footprint_contains(lying, 0.35, 0.0) and not footprint_contains(lying, 0, 1.05)
    assert obstacle_extent_2d(lying) == pytest.approx((-0.3, -1.0, 0.3, 1.0))
    upright = Cylinder((1, 1, 0.5), 0.5, 1.0)
    assert footprint_contains(upright, 1.3, 1.3) and not footprint_contains(upright, 1.4, 1.4)
    assert obstacle_extent_2d(upright) == pytest.approx((0.5, 0.5, 1.5, 1.5))
    tilted = Box((0, 0, 1), (2, 1, 1), orientation=(0, math.sin(math.pi / 8), 0,
                                                    math.cos(math.pi / 8)))   # pitched 45 degrees
    half = (math.cos(math.pi / 4) * 2 + math.sin(math.pi / 4) * 1) / 2
    assert obstacle_extent_2d(tilted) == pytest.approx((-half, -0.5, half, 0.5))
    assert footprint_contains(tilted, half - 0.01, 0) and not footprint_contains(tilted, half + 0.01, 0)
    ball = Sphere((2, 2, 3), 0.5)
    assert footprint_contains(ball, 2.4, 2) and not footprint_contains(ball, 2.6, 2)


def test_temperature_at():
    spec = TemperatureSpec(ambient=22.0, optimal=25.0, zones=(
        TemperatureZone((0, 0), 2.0, 45.0), TemperatureZone((1, 0), 2.0, 30.0),
        TemperatureZone((10, 0), 1.0, 5.0)))
    assert spec.at(100, 100) == 22.0
    assert spec.at(0.5, 0) == 45.0          # overlap: the zone furthest from optimal wins
    assert spec.at(2.5, 0) == 30.0
    assert spec.at(10, 0.5) == 5.0
    assert TemperatureSpec().at(0, 0) == 25.0


def test_network_distance_to_edge():
    net = NetworkSpec((1.0, 1.0), 10.0)
    assert net.distance_to_edge(1, 1) == 10.0
    assert net.distance_to_edge(4, 5) == pytest.approx(5.0)
    assert net.distance_to_edge(1, 13) == pytest.approx(-2.0)


def test_load_world_dispatch(tmp_path):
    yml = write(tmp_path, GOOD, name="a.yml")
    assert load_world(yml).name == "a"
    sdf = write_sdf(tmp_path, sdf_doc(sdf_model("m", BOX_LINK)), name="b.world")
    assert load_world(sdf).obstacles[0].name == "m::l::c"
    with pytest.raises(WorldError, match=r"c\.txt: unknown world file type '\.txt'"):
        load_world(str(tmp_path / "c.txt"))
