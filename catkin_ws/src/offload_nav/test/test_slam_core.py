"""Tests of the MRPT SLAM core (offload_nav._slam_core through offload_nav.slam.grid_slam).

A small numpy ray caster renders 360-degree, 720-beam scans of a corridor world (two parallel walls
2 m apart and 12 m long, a back wall closing the far end, open at x = 0); a virtual robot drives along
it with noisy odometry expressed in an arbitrary odom frame. Needs the built extension (make setup);
a missing extension fails these tests rather than skipping them.
"""
from __future__ import annotations

import configparser
import math

import numpy as np
import pytest

from offload_nav.core.geometry import compose, inverse
from offload_nav.core.params import ConfigError
from offload_nav.core.paths import package_dir
from offload_nav.slam import grid_slam as slam
from support.proc_memory import rss_bytes

BEAMS = 720
ANGLE_MIN = -math.pi
ANGLE_INC = 2 * math.pi / BEAMS
RANGE_MIN = 0.15

# Corridor (world frame): segments (x0, y0, x1, y1).
WALLS = np.array([
    [0.0, -1.0, 12.0, -1.0],   # right wall
    [0.0, 1.0, 12.0, 1.0],     # left wall
    [12.0, -1.0, 12.0, 1.0],   # back wall, closing the far end
])
BACK_WALL_X = 12.0


# --------------------------------------------------------------------------------------------------
# Synthetic world and robot
# --------------------------------------------------------------------------------------------------
def cast(pose, range_max, rng, noise=0.005):
    """Ranges of a scan from a laser at pose (x, y, yaw) (REP 117: +inf when nothing within range_max)."""
    x, y, yaw = pose
    ang = yaw + ANGLE_MIN + ANGLE_INC * np.arange(BEAMS)
    d = np.stack([np.cos(ang), np.sin(ang)], axis=1)                 # (B, 2)
    a = WALLS[:, :2]
    e = WALLS[:, 2:] - a                                             # (S, 2)
    w = a - np.array([x, y])                                         # (S, 2)
    cross = lambda u, v: u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    den = cross(d[:, None, :], e[None, :, :])                        # (B, S)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = cross(w[None, :, :], e[None, :, :]) / den                # distance along the ray
        u = cross(w[None, :, :], d[:, None, :]) / den                # position along the segment
    ok = (np.abs(den) > 1e-12) & (t > 1e-9) & (u >= 0) & (u <= 1)
    r = np.where(ok, t, np.inf).min(axis=1)
    r = r + rng.normal(0.0, noise, BEAMS) * np.isfinite(r)
    r[r >= range_max] = np.inf
    return r.astype(np.float32)


def wrap(t):
    return (t + math.pi) % (2 * math.pi) - math.pi


def true_path(x_end, step):
    """Gently weaving path along the corridor centre line, from x = 1 to x_end."""
    xs = np.arange(1.0, x_end + 1e-9, step)
    ys = 0.2 * np.sin(0.8 * (xs - 1.0))
    yaws = np.arctan(0.16 * np.cos(0.8 * (xs - 1.0)))
    return [(float(a), float(b), float(c)) for a, b, c in zip(xs, ys, yaws)]


def drive(sl, range_max, x_end=7.5, step=0.07, seed=1, odom_origin=(3.0, -2.0, 0.7)):
    """Runs the robot along the path feeding sl; returns (true poses, odometry poses)."""
    rng = np.random.default_rng(seed)
    path = true_path(x_end, step)
    odom = [odom_origin]
    for prev, cur in zip(path[:-1], path[1:]):
        inc = compose(inverse(prev), cur)
        dist = math.hypot(inc[0], inc[1])
        noisy = (inc[0] * (1 + rng.normal(0, 0.02)), inc[1] + rng.normal(0, 0.002),
                 inc[2] + rng.normal(0, 0.004) + 0.002 * dist / step)   # noise + a systematic yaw drift
        odom.append(compose(odom[-1], noisy))
    for k, (p, o) in enumerate(zip(path, odom)):
        sl.process(cast(p, range_max, rng), ANGLE_MIN, ANGLE_INC, RANGE_MIN, range_max, o, 0.1 * k)
    return path, odom


def cell_centers_world(grid, mask, start):
    """World (x, y) of the centres of the cells selected by mask; the map frame is the start pose."""
    rows, cols = np.nonzero(mask)
    mx = grid.origin_x + (cols + 0.5) * grid.resolution
    my = grid.origin_y + (rows + 0.5) * grid.resolution
    c, s = math.cos(start[2]), math.sin(start[2])
    return start[0] + c * mx - s * my, start[1] + s * mx + c * my


def dist_to_walls(px, py):
    a, b = WALLS[:, :2], WALLS[:, 2:]
    p = np.stack([px, py], axis=1)[:, None, :]
    ab = (b - a)[None]
    t = np.clip(((p - a[None]) * ab).sum(-1) / (ab * ab).sum(-1), 0, 1)
    closest = a[None] + t[..., None] * ab
    return np.linalg.norm(p - closest, axis=-1).min(axis=1)


def cells_at(grid, start, pts_world):
    """(row, col) arrays of the cells containing world points (may be outside the grid)."""
    inv = inverse(start)
    rc = []
    for (x, y) in pts_world:
        m = compose(inv, (x, y, 0.0))
        rc.append(grid.world_to_cell(m[0], m[1]))
    return np.array(rc)


def lookup(grid, rc):
    """(known, probability) for cells rc; cells outside the grid are unknown."""
    r, c = rc[:, 0], rc[:, 1]
    inside = (r >= 0) & (r < grid.height) & (c >= 0) & (c < grid.width)
    known = np.zeros(len(rc), bool)
    prob = np.full(len(rc), 0.5, np.float32)
    known[inside] = grid.known[r[inside], c[inside]]
    prob[inside] = grid.probability[r[inside], c[inside]]
    return known, prob


def make(method, **kw):
    """Most tests put the map origin at the first pose (simpler geometry); see the origin_at_odom tests."""
    kw.setdefault("origin_at_odom", False)
    if method == "rbpf":
        kw.setdefault("particles", 4)
    return slam.GridSlam(slam.SlamConfig(method=method, **kw))


# --------------------------------------------------------------------------------------------------
# Mapping accuracy with full-range scans, both back-ends
# --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["icp", "rbpf", "graph"])
def test_map_and_pose_accuracy_12m(method):
    sl = make(method)
    path, odom = drive(sl, range_max=12.0)
    start, final = path[0], path[-1]
    g = sl.grid()
    assert g.probability.dtype == np.float32 and g.known.dtype == bool
    assert g.probability.shape == g.known.shape
    assert np.all(g.probability[~g.known] == 0.5)

    occupied = g.known & (g.probability > 0.65)
    px, py = cell_centers_world(g, occupied, start)
    d = dist_to_walls(px, py)
    assert len(d) > 300, f"only {len(d)} occupied cells: the walls were not mapped"
    within = float(np.mean(d <= 2 * g.resolution))
    assert within >= 0.95, f"{method}: only {within:.1%} of {len(d)} occupied cells within 2 cells of a wall"

    est = compose(start, sl.pose)                       # map frame -> world frame
    err = math.hypot(est[0] - final[0], est[1] - final[1])
    odo_est = compose(start, compose(inverse(odom[0]), odom[-1]))
    odo_err = math.hypot(odo_est[0] - final[0], odo_est[1] - final[1])
    assert err < 0.1, f"{method}: final pose error {err:.3f} m (raw odometry: {odo_err:.3f} m)"
    assert abs(wrap(est[2] - final[2])) < 0.05
    assert sl.n_updates == len(path) and 0 < sl.n_keyframes < len(path)
    info = sl.entropy_info()
    assert info["mapped_cells"] == int(g.known.sum())
    assert info["H"] < info["cells"]                     # some cells are certain


def test_pose_is_in_map_frame_of_first_odometry():
    """origin_at_odom=False: whatever the odom frame, the first process() call is the origin (0, 0, 0)."""
    sl = make("icp")
    rng = np.random.default_rng(0)
    scan = cast((1.0, 0.0, 0.0), 12.0, rng)
    sl.process(scan, ANGLE_MIN, ANGLE_INC, RANGE_MIN, 12.0, (5.0, 7.0, 2.0), 0.0)
    assert np.allclose(sl.pose, (0.0, 0.0, 0.0), atol=1e-9)


@pytest.mark.parametrize("method", ["icp", "rbpf", "graph"])
def test_origin_at_odom_late_start_shares_the_map_frame(method):
    """The default: a SLAM that gets its first scan late (cloud SLAM once offloading starts) still maps
    in the odom frame, so its grid lines up with that of a SLAM that ran from the start."""
    early = make(method, origin_at_odom=True)
    late = make(method, origin_at_odom=True)
    rng = np.random.default_rng(7)
    path = true_path(6.0, 0.07)
    odom_origin = (3.0, -2.0, 0.7)
    to_odom = lambda p: compose(odom_origin, compose(inverse(path[0]), p))   # noise-free odometry
    first_late = None
    for k, p in enumerate(path):
        scan = cast(p, 12.0, rng)
        early.process(scan, ANGLE_MIN, ANGLE_INC, RANGE_MIN, 12.0, to_odom(p), 0.1 * k)
        if k == 0:
            assert np.allclose(early.pose, odom_origin, atol=1e-9 if method == "icp" else 0.01)
        if k >= 40:
            late.process(scan, ANGLE_MIN, ANGLE_INC, RANGE_MIN, 12.0, to_odom(p), 0.1 * k)
            if first_late is None:
                first_late = late.pose
                assert np.allclose(first_late, to_odom(p), atol=1e-9 if method == "icp" else 0.01)
    a, b = early.grid(), late.grid()
    occ_b = b.known & (b.probability > 0.65)
    rows, cols = np.nonzero(occ_b)
    assert len(rows) > 100
    mx, my = b.origin_x + (cols + 0.5) * b.resolution, b.origin_y + (rows + 0.5) * b.resolution
    ra, ca = np.floor((my - a.origin_y) / a.resolution).astype(int), np.floor((mx - a.origin_x) / a.resolution).astype(int)
    inside = (ra >= 0) & (ra < a.height) & (ca >= 0) & (ca < a.width)
    agree = np.zeros(len(rows), bool)
    for dr in range(-2, 3):   # within two cells (walls are 1-3 cells thick)
        for dc in range(-2, 3):
            r2, c2 = np.clip(ra + dr, 0, a.height - 1), np.clip(ca + dc, 0, a.width - 1)
            agree |= inside & a.known[r2, c2] & (a.probability[r2, c2] > 0.65)
    assert agree.mean() > 0.9, f"{method}: only {agree.mean():.0%} of the late map's walls are walls early"
    assert np.allclose(early.pose[:2], late.pose[:2], atol=0.1)


# --------------------------------------------------------------------------------------------------
# Clipped scans: "no return within range_max" must clear free space up to range_max, nothing beyond
# --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["icp", "rbpf", "graph"])
def test_clipped_rays_clear_free_space_only_within_range(method):
    range_max = 1.2
    sl = make(method)
    path, _ = drive(sl, range_max=range_max)
    start, final = path[0], path[-1]
    g = sl.grid()

    # Far walls stay unknown: everything more than 1.5 m ahead of the final pose, in particular the back
    # wall 4.5 m ahead, was never within range.
    assert BACK_WALL_X - final[0] > 3.0
    far = np.array([(x, y) for x in np.arange(final[0] + 1.5, BACK_WALL_X + 0.3, 0.05)
                    for y in np.arange(-1.2, 1.2, 0.05)])
    known, _ = lookup(g, cells_at(g, start, far))
    assert not known.any(), f"{known.sum()} cells far beyond range_max are known"

    # The band 0.3-0.75 m straight ahead of the final pose is only reachable by "no return" rays
    # (beams hitting the side walls within 1.2 m pass at most ~0.17 m ahead of the robot there):
    # it must be known free.
    c, s = math.cos(final[2]), math.sin(final[2])
    ahead = np.array([(final[0] + a * c - l * s, final[1] + a * s + l * c)
                      for a in np.arange(0.3, 0.76, 0.05) for l in np.arange(-0.2, 0.21, 0.05)])
    known, prob = lookup(g, cells_at(g, start, ahead))
    assert known.mean() >= 0.95, f"{method}: only {known.mean():.0%} of the cells ahead are known"
    assert np.all(prob[known] < 0.5), "cells ahead cleared by clipped rays should be free"

    # ... and so is the robot's whole path corridor (within 0.5 m laterally).
    along = np.array([(x, y + l) for (x, y, _) in path[::3] for l in np.arange(-0.5, 0.51, 0.1)])
    known, prob = lookup(g, cells_at(g, start, along))
    assert known.mean() >= 0.95
    assert np.mean(prob[known] < 0.5) >= 0.98


@pytest.mark.parametrize("method", ["icp", "rbpf", "graph"])
def test_short_scans_are_not_worse_than_odometry(method):
    """1.2 m scans give too few matchable hits (ini min_match_points): the pose follows odometry
    instead of drifting on poorly constrained matches."""
    sl = make(method)
    path, odom = drive(sl, range_max=1.2)
    start, final = path[0], path[-1]
    est = compose(start, sl.pose)
    odo_est = compose(start, compose(inverse(odom[0]), odom[-1]))
    err = math.hypot(est[0] - final[0], est[1] - final[1])
    odo_err = math.hypot(odo_est[0] - final[0], odo_est[1] - final[1])
    assert err <= odo_err + 0.03, f"{method}: SLAM {err:.3f} m vs odometry {odo_err:.3f} m"


@pytest.mark.parametrize("method", ["icp", "rbpf", "graph"])
def test_short_range_scans_follow_odometry(method, tmp_path):
    """Scans whose range_max is within min_match_range_cells (30, the default: 1.5 m at 5 cm) are mapped but
    not matched, so the pose is the odometry's exactly: in the simulator's worlds matching 1.2 m scans
    drifted 0.4-1.8 m in 60 s (bench/slam_sim_accuracy.py). With the rule off (0) the same scans are
    matched and the pose leaves the odometry (the synthetic corridor's walls pull it)."""
    sl = make(method)
    path, odom = drive(sl, range_max=1.2, x_end=6.0, step=0.1)
    start = path[0]
    est = compose(start, sl.pose)
    odo_est = compose(start, compose(inverse(odom[0]), odom[-1]))
    assert math.hypot(est[0] - odo_est[0], est[1] - odo_est[1]) < 1e-6
    assert abs(wrap(est[2] - odo_est[2])) < 1e-6
    assert sl.n_keyframes > 5                    # mapped all the same

    ini = tmp_path / f"slam_{method}.ini"
    text = slam.SlamConfig(method=method).ini_path().read_text()
    ini.write_text(text.replace("min_match_range_cells = 30\n", "min_match_range_cells = 0\n"))
    assert "min_match_range_cells = 0\n" in ini.read_text()
    matched = make(method, ini=str(ini))
    path, odom = drive(matched, range_max=1.2, x_end=6.0, step=0.1)
    est = compose(start, matched.pose)
    assert math.hypot(est[0] - odo_est[0], est[1] - odo_est[1]) > 1e-4 or abs(wrap(est[2] - odo_est[2])) > 1e-5


# --------------------------------------------------------------------------------------------------
# Reset and memory
# --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["icp", "rbpf", "graph"])
def test_reset_gives_empty_map_and_origin_pose(method):
    sl = make(method)
    drive(sl, range_max=12.0, x_end=2.5)
    assert sl.grid().known.any() and sl.pose != (0.0, 0.0, 0.0)
    sl.reset()
    g = sl.grid()
    assert not g.known.any()
    assert np.all(g.probability == 0.5)
    assert sl.pose == (0.0, 0.0, 0.0)
    assert sl.n_keyframes == 0 and sl.n_updates == 0
    assert sl.entropy_info()["mapped_cells"] == 0
    assert sl.entropy == pytest.approx(g.known.size)     # every cell unknown: 1 bit each
    # The next odometry, wherever it is, is the new origin. (The RBPF runs its filter on the first
    # scan too, drawing particles within ~2 mm / 0.1 deg of the origin.)
    rng = np.random.default_rng(3)
    sl.process(cast((1.0, 0.0, 0.0), 12.0, rng), ANGLE_MIN, ANGLE_INC, RANGE_MIN, 12.0, (-4.0, 9.0, -1.0), 100.0)
    assert np.allclose(sl.pose, (0.0, 0.0, 0.0), atol=1e-9 if method == "icp" else 0.01)
    assert sl.grid().known.any()


@pytest.mark.parametrize("method", ["icp", "rbpf", "graph"])
def test_reset_200_times_does_not_grow_rss(method):
    rng = np.random.default_rng(4)
    scans = [cast((1.0 + 0.3 * k, 0.0, 0.0), 12.0, rng) for k in range(4)]
    sl = make(method, particles=3) if method == "rbpf" else make(method)

    def episode():
        for k, scan in enumerate(scans):
            sl.process(scan, ANGLE_MIN, ANGLE_INC, RANGE_MIN, 12.0, (0.3 * k, 0.0, 0.0), 0.1 * k)
        assert sl.n_keyframes >= 1
        sl.reset()

    for _ in range(20):                                  # warm up allocator pools and MRPT caches
        episode()
    before = rss_bytes()
    for _ in range(200):
        episode()
    growth = rss_bytes() - before
    # One leaked grid per reset would be >= 200 x 160 kB = 32 MB here.
    assert growth < 8 * 2**20, f"{method}: RSS grew by {growth / 2**20:.1f} MiB over 200 resets"


# --------------------------------------------------------------------------------------------------
# Malformed input
# --------------------------------------------------------------------------------------------------
def test_malformed_input_raises_value_error():
    sl = make("icp")
    good = np.full(BEAMS, 3.0, np.float32)
    args = (ANGLE_MIN, ANGLE_INC, RANGE_MIN, 12.0, (0.0, 0.0, 0.0), 0.0)
    with pytest.raises(ValueError, match="length mismatch"):          # angle_max implies 720 beams
        sl.process(good[:360], *args, angle_max=ANGLE_MIN + (BEAMS - 1) * ANGLE_INC)
    with pytest.raises(ValueError, match="length mismatch"):          # 1440 beams x 0.5 deg > 360 deg
        sl.process(np.full(2 * BEAMS, 3.0, np.float32), *args)
    with pytest.raises(ValueError, match="angle_increment"):
        sl.process(good, ANGLE_MIN, 0.0, RANGE_MIN, 12.0, (0, 0, 0), 0.0)
    with pytest.raises(ValueError, match="range_max"):
        sl.process(good, ANGLE_MIN, ANGLE_INC, 2.0, 2.0, (0, 0, 0), 0.0)
    with pytest.raises(ValueError, match="range_max"):
        sl.process(good, ANGLE_MIN, ANGLE_INC, 2.0, 1.0, (0, 0, 0), 0.0)
    with pytest.raises(ValueError):
        sl.process(good.reshape(2, -1), *args)
    with pytest.raises(ValueError):
        sl.process(good, ANGLE_MIN, ANGLE_INC, RANGE_MIN, 12.0, (math.nan, 0, 0), 0.0)
    with pytest.raises(ValueError):
        sl.process(good, ANGLE_MIN, ANGLE_INC, RANGE_MIN, 12.0, (0, 0), 0.0)
    assert sl.n_updates == 0                                          # nothing reached MRPT
    sl.process(good, *args, angle_max=ANGLE_MIN + (BEAMS - 1) * ANGLE_INC)   # consistent: accepted
    assert sl.n_updates == 1


def test_nan_and_short_beams_are_ignored_not_free_space():
    sl = make("icp")
    # All-invalid scan: processed without error, nothing mapped.
    bad = np.full(BEAMS, np.nan, np.float32)
    bad[::3] = -np.inf
    bad[1::3] = 0.05                                                   # below range_min
    sl.process(bad, ANGLE_MIN, ANGLE_INC, RANGE_MIN, 12.0, (0, 0, 0), 0.0)
    assert not sl.grid().known.any()
    sl.reset()
    # Corridor scan with the forward half NaN: the space ahead stays unknown, the rest is mapped.
    rng = np.random.default_rng(5)
    scan = cast((1.0, 0.0, 0.0), 12.0, rng)
    ang = ANGLE_MIN + ANGLE_INC * np.arange(BEAMS)
    scan[np.abs(ang) < math.pi / 4] = np.nan
    sl.process(scan, ANGLE_MIN, ANGLE_INC, RANGE_MIN, 12.0, (0, 0, 0), 0.0)
    g = sl.grid()
    start = (1.0, 0.0, 0.0)
    ahead = np.array([(x, 0.0) for x in np.arange(2.5, 11.0, 0.25)])
    behind = np.array([(x, 0.0) for x in np.arange(0.2, 0.8, 0.1)])
    assert not lookup(g, cells_at(g, start, ahead))[0].any()
    known, prob = lookup(g, cells_at(g, start, behind))
    assert known.all() and np.all(prob < 0.5)


def test_grid_export_layout():
    """Rows are y and columns x: a wall along x maps to a row of occupied cells."""
    sl = make("icp")
    rng = np.random.default_rng(6)
    sl.process(cast((1.0, 0.0, 0.0), 12.0, rng, noise=0.0), ANGLE_MIN, ANGLE_INC, RANGE_MIN, 12.0,
               (0, 0, 0), 0.0)
    g = sl.grid()
    occ = g.known & (g.probability > 0.65)
    rows, cols = np.nonzero(occ)
    wall_row = g.world_to_cell(5.0 - 1.0, 1.0)[0]                      # left wall y=+1 in the map frame
    on_left_wall = np.abs(rows - wall_row) <= 1
    assert on_left_wall.sum() > 100 and np.ptp(cols[on_left_wall]) > 100
    assert g.probability.flags["C_CONTIGUOUS"]


# --------------------------------------------------------------------------------------------------
# Facade helpers and configuration
# --------------------------------------------------------------------------------------------------
def test_to_ros_occupancy_encodings():
    prob = np.array([[0.5, 0.9, 0.1], [0.3, 0.7, 0.5]], np.float32)
    known = np.array([[False, True, True], [True, True, True]])
    grid = slam.OccupancyGridData(prob, known, 0.05, -1.0, -2.0)
    data = slam.to_ros_occupancy(grid)
    assert data.dtype == np.int8 and data.shape == (6,)
    assert data.tolist() == [-1, 90, 10, 30, 70, 50]
    tri = slam.to_ros_occupancy(grid, mode="trinary")
    assert tri.tolist() == [-1, 100, 0, -1, 100, -1]
    with pytest.raises(ValueError):
        slam.to_ros_occupancy(grid, mode="nope")


def test_config_defaults_and_errors():
    cfg = slam.SlamConfig()
    assert cfg.ini_path() == package_dir() / "config" / "slam_icp.ini"
    assert slam.SlamConfig(method="rbpf").ini_path().name == "slam_rbpf.ini"
    assert cfg.ini_path().is_file() and slam.SlamConfig(method="rbpf").ini_path().is_file()
    with pytest.raises(ConfigError):
        slam.GridSlam(slam.SlamConfig(method="gmapping"))
    with pytest.raises(ConfigError):
        slam.GridSlam(slam.SlamConfig(ini="config/does_not_exist.ini"))
    with pytest.raises(ConfigError):
        slam.GridSlam(slam.SlamConfig(resolution=-0.05))


def test_overrides_reach_mrpt():
    sl = slam.GridSlam(slam.SlamConfig(resolution=0.1, map_size=8.0))
    g = sl.grid()
    assert g.resolution == pytest.approx(0.1)
    assert g.origin_x == pytest.approx(-4.0) and g.width == 80


# The keys slam_icp.ini leaves out: weighing and resampling, which play no part with one particle.
ICP_UNUSED_KEYS = {"likelihood_sigma_cells", "likelihood_points", "resample_threshold"}


def ini_values(path) -> dict:
    parser = configparser.ConfigParser(interpolation=None)
    parser.optionxform = str      # keys as written
    parser.read_string(path.read_text(), source=str(path))
    return {k: float(v) for k, v in parser["MappingApplication"].items()}


@pytest.mark.parametrize("method", slam.METHODS)
def test_option_defaults_are_the_shipped_ini(method):
    """The core's defaults (what a key the ini leaves out gets) are config/slam_<method>.ini's values;
    every key there is one the core reads, and every option is stated there (icp: not the unused ones)."""
    from offload_nav import _slam_core
    defaults = _slam_core.default_options(method)
    path = slam.SlamConfig(method=method).ini_path()
    ini = ini_values(path)
    assert sorted(set(ini) - set(defaults)) == [], f"{path.name}: keys the core does not read"
    assert set(defaults) - set(ini) == (ICP_UNUSED_KEYS if method == "icp" else set()), \
        f"{path.name}: options it does not state"
    drifted = {k: (ini[k], defaults[k]) for k in ini if ini[k] != defaults[k]}
    assert drifted == {}, f"{path.name} (ini value, default) differ"


def test_default_options_of_an_unknown_method_are_refused():
    from offload_nav import _slam_core
    with pytest.raises(ValueError, match="'gmapping'"):
        _slam_core.default_options("gmapping")


FIRST_USE_IN_THREADS = r"""
import threading
import numpy as np
from offload_nav.slam.grid_slam import GridSlam, SlamConfig
ang = np.linspace(-np.pi, np.pi, 360, endpoint=False)
gate = threading.Barrier(3)
done = []
def client(k):
    s = GridSlam(SlamConfig())
    ranges = (3.0 + 0.3 * np.sin(3 * ang + k)).astype(np.float32)
    gate.wait()
    for i in range(5):
        s.process(ranges, float(ang[0]), float(ang[1] - ang[0]), 0.1, 12.0, (0.02 * i, 0.0, 0.0), 0.1 * i)
    done.append(k)
threads = [threading.Thread(target=client, args=(k,)) for k in range(3)]
for t in threads:
    t.start()
for t in threads:
    t.join()
print(sorted(done))
"""


def test_first_scans_of_several_instances_at_once_in_threads_do_not_deadlock():
    """cloud_slam with two clients calls process() from two rospy threads at once, first thing after
    start. pybind11 2.10 (Debian 12) looks numpy's API up lazily in a C++ static on first use; a thread
    that got there first imports numpy with the GIL released while another waits on the static holding
    the GIL: the server froze. The module therefore does that look-up when it is imported."""
    import subprocess
    import sys
    proc = subprocess.run([sys.executable, "-c", FIRST_USE_IN_THREADS], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[0, 1, 2]"


@pytest.mark.parametrize("method", ["graph"])
def test_first_keyframe_has_no_holes_in_a_far_wall(method):
    """720 beams are 1.6 cells apart at 9.5 m: thin rays alone mark 22 of a back wall's 36 rows; the
    graph method closes the gaps between consecutive hits on the wall (icp and rbpf do not yet: see
    fill_wall_gaps)."""
    sl = make(method)
    rng = np.random.default_rng(0)
    pose = (BACK_WALL_X - 9.5, 0.0, 0.0)
    sl.process(cast(pose, 12.0, rng), ANGLE_MIN, ANGLE_INC, RANGE_MIN, 12.0, (0.0, 0.0, 0.0), 0.0)
    assert sl.n_keyframes == 1
    g = sl.grid()
    rows = np.arange(-0.875, 0.9, 0.05)
    walled = []
    for y in rows:
        rc = cells_at(g, pose, [(BACK_WALL_X + dx, y) for dx in (-0.05, 0.0, 0.05)])
        known, prob = lookup(g, rc)
        walled.append(bool(np.any(known & (prob > 0.65))))
    assert all(walled), f"{method}: {sum(walled)} of {len(rows)} rows of the far wall occupied"
    # ... and nothing was filled across free space: the corridor between robot and wall stays free
    free = cells_at(g, pose, [(x, 0.0) for x in np.arange(pose[0] + 0.5, BACK_WALL_X - 2.0, 0.25)])
    known, prob = lookup(g, free)
    assert known.all() and np.all(prob < 0.5)


def test_the_percent_export_equals_the_probability_export_converted():
    from offload_nav.core.paths import resolve
    from offload_nav.world import load_world
    from offload_nav.sim.jackal_sim import JackalSim, SimConfig
    from offload_nav.slam.grid_slam import GridSlam, to_ros_occupancy
    sim = JackalSim(load_world(resolve("office.yaml", "worlds")), SimConfig(seed=2))
    slam = GridSlam()
    try:
        lid = sim.lidar
        for k in range(60):
            sim.command(0.5, 0.3 if k % 20 < 10 else -0.3)
            res = sim.step()
            if res.scan is not None:
                o = sim.odometry
                slam.process(res.scan, lid.angle_min, lid.angle_increment, lid.range_min, lid.range_max,
                             (o.x, o.y, o.yaw), res.scan_time)
        g = slam.grid()
        data, resolution, x0, y0 = slam.occupancy_percent()
        expected = to_ros_occupancy(g, "probabilistic").reshape(g.height, g.width)
        assert data.dtype == np.int8 and data.shape == expected.shape
        assert np.array_equal(data, expected)
        assert (resolution, x0, y0) == (g.resolution, g.origin_x, g.origin_y)
        assert (data == -1).any() and (data >= 65).any() and (data <= 20).any()   # unknown, walls, free
    finally:
        sim.close()
