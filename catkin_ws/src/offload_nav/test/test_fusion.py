"""Map fusion, the fused map's features, Grid validation and the OccupancyGrid conversion."""
import math

import numpy as np
import pytest

from offload_nav.core.grid import UNKNOWN, Grid, aligned_union
from offload_nav.core.params import ConfigError, from_mapping
from offload_nav.nav.fusion import FusionConfig, fuse
from offload_nav.offload.map_features import MapFeatureTracker, known_fraction_near


def grid(rows, resolution=1.0, x0=0.0, y0=0.0):
    """A Grid from rows listed bottom (row 0, y = y0) first."""
    return Grid(np.array(rows, dtype=np.int8), resolution, x0, y0)


def reference_fuse(robot, cloud):
    """Loop-based reference: the robot lattice over the union, each cell the robot's value or the cloud
    cell with the nearest centre (per axis) when the target cell overlaps the cloud's extent."""
    res = robot.resolution
    x0 = min(robot.origin_x, cloud.origin_x)
    y0 = min(robot.origin_y, cloud.origin_y)
    x1 = max(robot.extent()[2], cloud.extent()[2])
    y1 = max(robot.extent()[3], cloud.extent()[3])
    c0 = math.floor((x0 - robot.origin_x) / res + 1e-6)
    r0 = math.floor((y0 - robot.origin_y) / res + 1e-6)
    w = math.ceil((x1 - (robot.origin_x + c0 * res)) / res - 1e-6)
    h = math.ceil((y1 - (robot.origin_y + r0 * res)) / res - 1e-6)
    cx0, cy0, cx1, cy1 = cloud.extent()
    ccx = [cloud.origin_x + (j + 0.5) * cloud.resolution for j in range(cloud.width)]
    ccy = [cloud.origin_y + (i + 0.5) * cloud.resolution for i in range(cloud.height)]
    out = np.full((h, w), -1, dtype=np.int8)
    for i in range(h):
        for j in range(w):
            rv = -1
            ri, rj = i + r0, j + c0
            if 0 <= ri < robot.height and 0 <= rj < robot.width:
                rv = int(robot.data[ri, rj])
            xa = robot.origin_x + (c0 + j) * res
            ya = robot.origin_y + (r0 + i) * res
            cv = -1
            if xa + res > cx0 + 1e-9 and xa < cx1 - 1e-9 and ya + res > cy0 + 1e-9 and ya < cy1 - 1e-9:
                xc, yc = xa + res / 2, ya + res / 2
                # nearest centre; a centre on a cell boundary belongs to the upper cell ([lo, hi))
                cj = min(range(cloud.width), key=lambda k: (round(abs(ccx[k] - xc), 9), -k))
                ci = min(range(cloud.height), key=lambda k: (round(abs(ccy[k] - yc), 9), -k))
                cv = int(cloud.data[ci, cj])
            if rv < 0:
                out[i, j] = cv
            elif cv < 0 or abs(rv - 50) >= abs(cv - 50):
                out[i, j] = rv
            else:
                out[i, j] = cv
    return Grid(out, res, robot.origin_x + c0 * res, robot.origin_y + r0 * res)


# --- Grid ----------------------------------------------------------------------------------------------
def test_grid_geometry_helpers():
    g = Grid(np.full((3, 4), -1, dtype=np.int8), 0.5, -1.0, 2.0)
    assert (g.width, g.height) == (4, 3)
    assert g.extent() == (-1.0, 2.0, 1.0, 3.5)
    assert g.world_to_cell(-0.9, 2.1) == (0, 0)
    assert g.world_to_cell(0.99, 3.49) == (2, 3)
    assert g.world_to_cell(-1.1, 2.1) == (0, -1)          # outside: negative column
    rows, cols = g.world_to_cell(np.array([0.0, 0.6]), np.array([2.6, 3.1]))
    assert rows.tolist() == [1, 2] and cols.tolist() == [2, 3]
    xs, ys = g.cell_centers()
    assert xs.tolist() == [-0.75, -0.25, 0.25, 0.75] and ys.tolist() == [2.25, 2.75, 3.25]
    g.data[1, 2] = 0
    assert g.known_mask().sum() == 1 and g.known_mask()[1, 2]
    e = Grid.empty(0.1, 1.0, 2.0, 1.5, 2.25)
    assert (e.width, e.height) == (5, 3) and (e.origin_x, e.origin_y) == (1.0, 2.0)
    assert (e.data == -1).all() and e.data.dtype == np.int8


@pytest.mark.parametrize("kwargs, match", [
    (dict(data=np.zeros(4, dtype=np.int8)), "2-D"),
    (dict(data=np.zeros((2, 2), dtype=np.int16)), "int8"),
    (dict(data=np.zeros((2, 2), dtype=np.float32)), "int8"),
    (dict(data=np.array([[0, 101]], dtype=np.int8)), "outside"),
    (dict(data=np.array([[-2, 0]], dtype=np.int8)), "outside"),
    (dict(resolution=0.0), "resolution must be > 0"),
    (dict(resolution=-0.1), "resolution must be > 0"),
    (dict(resolution=float("nan")), "resolution must be finite"),
    (dict(resolution=float("inf")), "resolution must be finite"),
    (dict(origin_x=float("nan")), "origin_x must be finite"),
    (dict(data=[[0, 1]]), "numpy array"),
])
def test_grid_validation_errors(kwargs, match):
    args = dict(data=np.zeros((2, 2), dtype=np.int8), resolution=0.05, origin_x=0.0, origin_y=0.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        Grid(**args)
    if "outside" not in match:        # a trusted grid skips only the per-cell value check
        with pytest.raises(ValueError, match=match):
            Grid.trusted(**args)


def test_trusted_grid_is_the_checked_one():
    data = np.array([[-1, 0, 50, 100]], dtype=np.int8)
    a, b = Grid(data, 0.05, 1, -2), Grid.trusted(data, 0.05, 1, -2)
    assert a == b and isinstance(b.origin_x, float) and b.data is data


def test_grid_accepts_all_valid_values():
    Grid(np.array([[-1, 0, 50, 100]], dtype=np.int8), 0.05)


# --- fusion --------------------------------------------------------------------------------------------
def test_cloud_none_returns_robot_map_unchanged():
    robot = grid([[0, 100, -1], [-1, 30, 70]], 0.1, 1.0, -2.0)
    fused = fuse(robot, None)
    assert np.array_equal(fused.data, robot.data)
    assert (fused.resolution, fused.origin_x, fused.origin_y) == (0.1, 1.0, -2.0)
    assert not np.shares_memory(fused.data, robot.data)      # a copy, not the robot's array
    with pytest.raises(ValueError, match="read-only"):       # a new map is a new grid (the navigator relies on it)
        fused.data[0, 0] = 100


def test_unknown_and_known_cells():
    robot = grid([[-1, 0, -1, 100]])
    cloud = grid([[-1, -1, 100, 0]])
    assert fuse(robot, cloud).data.tolist() == [[-1, 0, 100, 100]]


def test_conflicting_confident_values_max_confidence_robot_wins_ties():
    robot = grid([[0, 60, 100, 20, 80, 50]])
    cloud = grid([[100, 95, 0, 10, 20, 50]])
    # 0 vs 100: tie (50 each) -> robot; 60 vs 95 -> cloud; 100 vs 0 tie -> robot;
    # 20 vs 10 -> cloud (40 > 30); 80 vs 20: tie (30) -> robot; 50 vs 50 -> robot
    assert fuse(robot, cloud).data.tolist() == [[0, 95, 100, 10, 80, 50]]


def test_union_extent_with_fractional_cell_shift():
    rng = np.random.default_rng(1)
    robot = Grid(rng.choice(np.array([-1, 0, 100, 40], dtype=np.int8), (10, 10)), 0.1, 0.0, 0.0)
    cloud = Grid(rng.choice(np.array([-1, 0, 100, 70], dtype=np.int8), (10, 10)), 0.1, -0.53, 0.27)
    fused = fuse(robot, cloud)
    # x: cloud starts 5.3 cells left -> 6 extra columns; right edge is the robot's (1.0)
    # y: cloud reaches 1.27 -> 13 rows from the robot origin
    assert fused.resolution == 0.1
    assert fused.origin_x == pytest.approx(-0.6) and fused.origin_y == pytest.approx(0.0)
    assert (fused.width, fused.height) == (16, 13)
    # the robot's cells sit unchanged (where the cloud is unknown or less confident) on its own lattice
    block = fused.data[0:10, 6:16]
    ref = reference_fuse(robot, cloud)
    assert (ref.width, ref.height) == (fused.width, fused.height)
    assert ref.origin_x == pytest.approx(fused.origin_x) and ref.origin_y == pytest.approx(fused.origin_y)
    assert np.array_equal(fused.data, ref.data)
    # hand-checked cells: row 12 (y 1.2..1.3) is above the robot: cloud row 9 (y 1.17..1.27), and
    # column 0 (x -0.6..-0.5) overlaps the cloud's column 0 (x -0.53..-0.43) only partly
    assert fused.data[12, 0] == cloud.data[9, 0]
    assert fused.data[12, 7] == cloud.data[9, 6]          # centre x 0.15 -> cloud col floor(0.68/0.1) = 6
    assert fused.data[12, 15] == -1                       # x 0.9..1.0 is beyond the cloud (ends 0.47)
    assert fused.data[0, 0] == -1                         # y 0..0.1 is below the cloud (starts 0.27)
    robot_only = block[:2]                                # rows 0-1 (y < 0.2): cloud does not reach
    assert np.array_equal(robot_only, robot.data[:2])


def test_union_with_cloud_only_to_the_upper_right():
    robot = grid([[0]], 1.0, 0.0, 0.0)
    cloud = grid([[100]], 1.0, 2.0, 3.0)
    fused = fuse(robot, cloud)
    assert (fused.origin_x, fused.origin_y, fused.width, fused.height) == (0.0, 0.0, 3, 4)
    expected = np.full((4, 3), -1)
    expected[0, 0], expected[3, 2] = 0, 100
    assert fused.data.tolist() == expected.tolist()


def test_different_resolutions_cloud_coarser():
    robot = Grid(np.full((4, 4), -1, dtype=np.int8), 0.05, 0.0, 0.0)
    robot.data[0, 0] = 0
    cloud = grid([[100, 0], [-1, 20]], 0.1, 0.0, 0.0)     # each cloud cell covers 2x2 robot cells
    fused = fuse(robot, cloud)
    assert fused.resolution == 0.05 and (fused.width, fused.height) == (4, 4)
    expected = np.array([[0, 100, 0, 0], [100, 100, 0, 0], [-1, -1, 20, 20], [-1, -1, 20, 20]])
    assert fused.data.tolist() == expected.tolist()   # robot's 0 beats 100 on the tie at (0, 0)


def test_different_resolutions_cloud_finer_and_larger():
    robot = grid([[-1, -1], [-1, 50]], 1.0, 0.0, 0.0)
    # cloud at 0.5 m covering -1..2 x 0..2; cell (row, col) value = 10 * row + col (all known)
    cloud = Grid((10 * np.arange(4)[:, None] + np.arange(6)[None, :]).astype(np.int8), 0.5, -1.0, 0.0)
    fused = fuse(robot, cloud)
    assert (fused.origin_x, fused.origin_y, fused.width, fused.height) == (-1.0, 0.0, 3, 2)
    # robot cell centres x = -0.5, 0.5, 1.5 -> cloud cols 1, 3, 5; y = 0.5, 1.5 -> cloud rows 1, 3
    assert fused.data.tolist() == [[11, 13, 15], [31, 33, 35]]   # 50 loses to every known cloud value
    ref = reference_fuse(robot, cloud)
    assert np.array_equal(ref.data, fused.data)


def test_random_geometries_match_reference():
    rng = np.random.default_rng(7)
    vals = np.array([-1, -1, 0, 10, 50, 90, 100], dtype=np.int8)
    for _ in range(25):
        rres = float(rng.choice([0.05, 0.1]))
        cres = float(rng.choice([0.05, 0.1, 0.2, 0.07]))
        robot = Grid(rng.choice(vals, tuple(rng.integers(1, 9, 2))), rres, *rng.uniform(-1, 1, 2))
        cloud = Grid(rng.choice(vals, tuple(rng.integers(1, 9, 2))), cres, *rng.uniform(-1, 1, 2))
        fused, ref = fuse(robot, cloud), reference_fuse(robot, cloud)
        assert fused.data.shape == ref.data.shape
        assert fused.origin_x == pytest.approx(ref.origin_x) and fused.origin_y == pytest.approx(ref.origin_y)
        assert np.array_equal(fused.data, ref.data)


def test_aligned_lattices_fused_in_one_block_match_reference():
    """The SLAMs' usual case, same resolution and origins a whole number of cells apart: fused by the
    C++ block pass, equal to the reference."""
    rng = np.random.default_rng(11)
    vals = np.array([-1, -1, 0, 10, 49, 50, 51, 90, 100], dtype=np.int8)
    for _ in range(40):
        res = float(rng.choice([0.05, 0.1]))
        robot = Grid(rng.choice(vals, tuple(rng.integers(1, 30, 2))), res, *(rng.integers(-20, 20, 2) * res))
        cloud = Grid(rng.choice(vals, tuple(rng.integers(1, 30, 2))), res, *(rng.integers(-20, 20, 2) * res))
        row0, col0, h, w = aligned_union(robot, [cloud])
        xs = robot.origin_x + (col0 + np.arange(w) + 0.5) * res
        ys = robot.origin_y + (row0 + np.arange(h) + 0.5) * res
        assert cloud.block_of(xs, ys, 0.5 * res, 0.5 * res) is not None
        fused, ref = fuse(robot, cloud), reference_fuse(robot, cloud)
        assert np.array_equal(fused.data, ref.data)


def test_fusion_config_defaults_and_validation():
    c = FusionConfig()
    assert (c.rate, c.max_cloud_age, c.feature_radius, c.base_frame, c.map_frame) == \
        (2.0, 30.0, 3.0, "base_link", "map")
    with pytest.raises(ConfigError, match="rate"):
        from_mapping(FusionConfig, {"rate": 0.0}, "test")
    with pytest.raises(ConfigError, match="unknown"):
        from_mapping(FusionConfig, {"robot_map_topic": "x"}, "test")


# --- features ------------------------------------------------------------------------------------------
def test_known_fraction_near_counts_cells_outside_as_unknown():
    g = Grid(np.full((5, 5), -1, dtype=np.int8), 1.0, 0.0, 0.0)
    g.data[2, 2] = 0
    g.data[2, 3] = 100
    # radius 1 around (2.5, 2.5): centres (2.5, 2.5) and its 4 neighbours -> 5 cells, 2 known
    assert known_fraction_near(g, 2.5, 2.5, 1.0) == pytest.approx(2 / 5)
    # at the corner (0.5, 0.5), radius 1.5: 3x3 centres within 1.5 (distance sqrt(2) ok) = 9 cells,
    # 4 inside the grid; make them known: 4 / 9
    g.data[:] = 0
    assert known_fraction_near(g, 0.5, 0.5, 1.5) == pytest.approx(4 / 9)
    # far away: nothing known
    assert known_fraction_near(g, 50.0, 50.0, 2.0) == 0.0
    # radius below half a cell: the cell under the robot
    assert known_fraction_near(g, 0.7, 0.7, 0.1) == 1.0


def test_known_fraction_near_equals_counting_every_cell():
    """Against a count over every cell of the grid, for windows inside, across and beyond its edges."""
    rng = np.random.default_rng(3)
    for _ in range(60):
        h, w, res = rng.integers(1, 40), rng.integers(1, 40), float(rng.choice([0.05, 0.1, 0.5]))
        g = Grid(rng.choice(np.array([-1, 0, 100], np.int8), size=(h, w)), res, rng.uniform(-2, 2), rng.uniform(-2, 2))
        x = g.origin_x + rng.uniform(-0.3, 1.3) * w * res
        y = g.origin_y + rng.uniform(-0.3, 1.3) * h * res
        radius = rng.uniform(0.6, 8.0) * res
        rows, cols = np.mgrid[0:h, 0:w]
        near = ((g.origin_x + (cols + 0.5) * res - x) ** 2 + (g.origin_y + (rows + 0.5) * res - y) ** 2
                <= radius * radius)
        lo_c, hi_c = math.floor((x - radius - g.origin_x) / res), math.floor((x + radius - g.origin_x) / res)
        lo_r, hi_r = math.floor((y - radius - g.origin_y) / res), math.floor((y + radius - g.origin_y) / res)
        cc, rr = np.arange(lo_c, hi_c + 1), np.arange(lo_r, hi_r + 1)
        total = int(((g.origin_y + (rr[:, None] + 0.5) * res - y) ** 2
                     + (g.origin_x + (cc[None, :] + 0.5) * res - x) ** 2 <= radius * radius).sum())
        if total == 0:
            continue
        expected = int((near & (g.data >= 0)).sum()) / total
        assert known_fraction_near(g, x, y, radius) == pytest.approx(expected, abs=1e-12)


def test_features_newly_known_with_extent_growth_and_cloud_age():
    t = MapFeatureTracker(radius=1.0)
    g1 = grid([[0, -1], [100, -1]], 0.5, 0.0, 0.0)           # 2 known
    f1 = t.update(g1, 0.25, 0.25, now=10.0, cloud_stamp=None)
    assert f1.newly_known_cells == 2 and f1.information_gain == pytest.approx(2 * 0.25)
    assert math.isinf(f1.cloud_map_age) and f1.radius == 1.0 and f1.stamp == 10.0
    # grown by one column on the left and one row below (origin -0.5, -0.5): old cells shift by (1, 1)
    g2 = Grid(np.array([[0, 0, -1],      # new row: (0, 0) and (0, 1) newly known
                        [-1, 0, 0],      # old row 0: (1, 1) = old (0, 0), known; (1, 2) = old (0, 1), new
                        [-1, 100, -1]],  # old row 1: (2, 1) = old (1, 0), known
                       dtype=np.int8), 0.5, -0.5, -0.5)
    f2 = t.update(g2, 0.25, 0.25, now=12.0, cloud_stamp=7.5)
    assert f2.newly_known_cells == 3                         # (0,0), (0,1) new row; (1,2) old unknown
    assert f2.information_gain == pytest.approx(3 * 0.25)
    assert f2.cloud_map_age == pytest.approx(4.5)
    # no change -> nothing new
    assert t.update(g2, 0.25, 0.25, now=13.0, cloud_stamp=7.5).newly_known_cells == 0
    # a known cell turning unknown is not negative gain; one turning known again counts
    g3 = g2.copy()
    g3.data[0, 0] = -1
    assert t.update(g3, 0.25, 0.25, 14.0, None).newly_known_cells == 0
    assert t.update(g2, 0.25, 0.25, 15.0, None).newly_known_cells == 1
    t.reset()
    assert t.update(g2, 0.25, 0.25, 16.0, None).newly_known_cells == int((g2.data >= 0).sum())


def test_features_known_fraction_in_update():
    t = MapFeatureTracker(radius=0.6)
    g = grid([[0, 0, -1], [-1, 100, -1], [-1, -1, -1]], 0.5, 0.0, 0.0)
    # robot at the centre (0.75, 0.75): centres within 0.6: itself + 4 neighbours (0.5 away) = 5
    # known among them: (1,1)=100, (0,1)=0 -> 2 / 5
    f = t.update(g, 0.75, 0.75, 0.0, None)
    assert f.known_fraction_near == pytest.approx(2 / 5)


# --- OccupancyGrid conversion --------------------------------------------------------------------------
def test_grid_convert_round_trip_and_malformed():
    pytest.importorskip("nav_msgs")
    genpy = pytest.importorskip("genpy")
    from offload_nav.ros.grid_convert import NumpyOccupancyGrid, cells, grid_from_msg, grid_to_msg, metadata

    g = Grid(np.array([[-1, 0, 100], [50, 3, -1]], dtype=np.int8), 0.05, -1.25, 2.5)
    stamp = genpy.Time(12, 500)
    msg = grid_to_msg(g, stamp, "map")
    assert msg.header.frame_id == "map" and msg.header.stamp == stamp
    assert (msg.info.width, msg.info.height) == (3, 2)
    assert msg.info.resolution == pytest.approx(0.05)
    assert list(msg.data) == [-1, 0, 100, 50, 3, -1]     # row-major from the origin row
    assert msg.info.origin.orientation.w == 1.0
    back = grid_from_msg(msg)
    assert np.array_equal(back.data, g.data) and (back.origin_x, back.origin_y) == (-1.25, 2.5)
    assert back.resolution == pytest.approx(0.05)
    meta = metadata(g, stamp)
    assert (meta.width, meta.height, meta.map_load_time) == (3, 2, stamp)

    # serialisation round trip through the wire format (numpy and plain deserialisers)
    from io import BytesIO
    from nav_msgs.msg import OccupancyGrid
    buf = BytesIO()
    msg.serialize(buf)
    plain = OccupancyGrid().deserialize(buf.getvalue())
    assert np.array_equal(grid_from_msg(plain).data, g.data)
    as_numpy = OccupancyGrid().deserialize_numpy(buf.getvalue(), np)
    assert np.array_equal(grid_from_msg(as_numpy).data, g.data)
    # the array-backed message writes plain rospy's bytes, and a received one relays unchanged
    reference = OccupancyGrid(header=msg.header, info=msg.info, data=g.data.ravel().tolist())
    plain_buf = BytesIO()
    reference.serialize(plain_buf)
    assert buf.getvalue() == plain_buf.getvalue()
    received = NumpyOccupancyGrid().deserialize(buf.getvalue())
    assert not received.data.flags.writeable              # a view of the receive buffer
    received.data = cells(received.data)
    relayed = BytesIO()
    received.serialize(relayed)
    assert relayed.getvalue() == plain_buf.getvalue()

    bad = grid_to_msg(g, stamp, "map")
    bad.data = bad.data[:-1]
    with pytest.raises(ValueError, match="width"):
        grid_from_msg(bad)
    bad = grid_to_msg(g, stamp, "map")
    bad.info.resolution = 0.0
    with pytest.raises(ValueError, match="resolution"):
        grid_from_msg(bad)
    bad = grid_to_msg(g, stamp, "map")
    bad.info.origin.orientation.z, bad.info.origin.orientation.w = math.sin(0.25), math.cos(0.25)
    with pytest.raises(ValueError, match="rotated"):
        grid_from_msg(bad)
    bad = grid_to_msg(g, stamp, "map")
    bad.data[0] = -7
    with pytest.raises(ValueError, match="outside"):
        grid_from_msg(bad)
    ok = grid_to_msg(g, stamp, "map")
    ok.info.origin.orientation.w = 0.0                   # default-constructed quaternion: no rotation
    assert np.array_equal(grid_from_msg(ok).data, g.data)


def _sample_axes_reference(grid: Grid, xs, ys, half_x, half_y):
    """Grid.sample_axes by fancy indexing alone (what it did before its block-copy fast path)."""
    out = np.full((ys.size, xs.size), UNKNOWN, dtype=np.int8)
    cols, col_ok = grid._axis_index(xs, grid.origin_x, grid.width, half_x)
    rows, row_ok = grid._axis_index(ys, grid.origin_y, grid.height, half_y)
    ri, ci = np.nonzero(row_ok)[0], np.nonzero(col_ok)[0]
    out[np.ix_(ri, ci)] = grid.data[np.ix_(rows[ri], cols[ci])]
    return out


@pytest.mark.parametrize("shift", [0.0, 3.0, -7.0, 0.5, 0.25, -2.75, 1e-12, 0.999999])
def test_sampling_on_aligned_and_offset_lattices_equals_fancy_indexing(shift):
    rng = np.random.default_rng(int(abs(shift) * 1000) + 1)
    res = 0.05
    src = Grid(rng.integers(-1, 101, size=(23, 31)).astype(np.int8), res, 1.0 + shift * res, -2.0 + shift * res)
    for w, h, x0, y0 in ((40, 30, 0.0, -3.0), (10, 50, 1.5, -2.2), (5, 5, 10.0, 10.0)):
        xs = x0 + (np.arange(w) + 0.5) * res
        ys = y0 + (np.arange(h) + 0.5) * res
        for half in (0.0, 0.5 * res):
            got = src.sample_axes(xs, ys, half, half)
            assert np.array_equal(got, _sample_axes_reference(src, xs, ys, half, half)), (shift, w, h, half)


def test_the_c_fusion_block_applies_the_rule_to_every_cell_value():
    """_nav_core.fuse_block (vectorised where the CPU allows) against the rule written in numpy, over
    every pair of cell values (-128..127, unknown and out-of-range included) and odd row lengths."""
    from offload_nav._nav_core import fuse_block
    values = np.arange(-128, 128, dtype=np.int16)
    robot, cloud = (a.astype(np.int8) for a in np.meshgrid(values, values, indexing="ij"))
    for width in (256, 37, 1):
        r, c = robot[:, :width].copy(), cloud[:, :width].copy()
        out = np.full((r.shape[0] + 4, width + 6), 7, dtype=np.int8)
        out[2:-2, 3:-3] = r
        fuse_block(out, 2, 3, c)
        conf = lambda v: np.where(v < 0, -1, np.abs(v.astype(np.int16) - 50))
        want = np.where(conf(c) > conf(r), c, r)
        assert np.array_equal(out[2:-2, 3:-3], want)
        assert (out[:2] == 7).all() and (out[-2:] == 7).all() and (out[:, :3] == 7).all() and (out[:, -3:] == 7).all()


def test_grids_compare_by_geometry_and_cells():
    data = np.array([[-1, 0, 50, 100]], dtype=np.int8)
    a = Grid(data, 0.05, 1, -2)
    assert a == Grid(data.copy(), 0.05, 1.0, -2.0)
    assert a != Grid(np.array([[-1, 0, 50, 99]], dtype=np.int8), 0.05, 1, -2)
    assert a != Grid(data, 0.05, 1, -2.05) and a != Grid(data.reshape(4, 1), 0.05, 1, -2)
    assert a != "a grid"
    with pytest.raises(TypeError):
        hash(a)
