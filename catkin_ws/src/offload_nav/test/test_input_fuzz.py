"""Property tests of the scan and goal parsers: whatever a LaserScan or a goal holds, the code either
uses it (and the result is sane) or refuses it with its named error; it never crashes or returns a
silently wrong result."""
import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from offload_nav.core.grid import Grid
from offload_nav.core.scan import ScanError, check_scan, clip_ranges, front_clearance, sanitize_ranges
from offload_nav.nav.costmap import CostmapConfig
from offload_nav.nav.navigator import GoalError, Navigator, NavStatus
from offload_nav.offload import mdp
from offload_nav.slam.grid_slam import GridSlam

from support.reliability_log import FIELDS, module_tally

pytestmark = pytest.mark.reliability
COUNTS = dict.fromkeys(FIELDS, 0)
_tally = module_tally("scan_and_goal_fuzz", COUNTS)


FUZZ = settings(max_examples=int(os.environ.get("INPUT_FUZZ_EXAMPLES", "150")), deadline=None,
                suppress_health_check=[HealthCheck.too_slow])
anyfloat = st.floats(allow_nan=True, allow_infinity=True)
reading = st.one_of(st.floats(-5, 30), st.sampled_from([math.inf, -math.inf, math.nan, 0.0, -0.0]))


@st.composite
def scans(draw):
    n = draw(st.integers(0, 800))
    plausible = draw(st.booleans())
    if plausible:          # mostly consistent fields, so the deeper code paths run
        inc = draw(st.sampled_from([2 * math.pi / max(n, 1), -2 * math.pi / max(n, 1), 0.01]))
        amin = draw(st.floats(-math.pi, 0))
        amax = amin + inc * (n - 1 + draw(st.sampled_from([0, 0, 0, 3])))
        rmin, rmax = draw(st.sampled_from([(0.15, 12.0), (0.15, 1.2), (0.0, 5.0), (1.0, 0.5)]))
    else:
        inc, amin, amax, rmin, rmax = (draw(anyfloat) for _ in range(5))
    ranges = np.asarray(draw(st.lists(reading, min_size=n, max_size=n)), dtype=np.float32)
    n_int = draw(st.sampled_from([0, n, max(0, n - 1)]))
    return ranges, n_int, amin, amax, inc, rmin, rmax


SLAM = None


def slam():
    global SLAM
    if SLAM is None:
        SLAM = GridSlam(origin_at_odom=True)
    return SLAM


@FUZZ
@given(scans(), st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-4, 4)))
def test_any_scan_is_refused_by_name_or_processed_sanely(scan, odom):
    COUNTS["inputs"] += 1
    ranges, n_int, amin, amax, inc, rmin, rmax = scan
    try:
        check_scan(len(ranges), n_int, amin, amax, inc, rmin, rmax)
    except ScanError as exc:
        assert str(exc)                          # names the field
        return
    clean, negatives = sanitize_ranges(ranges)
    assert negatives == int(np.sum(np.isfinite(ranges) & (ranges < 0)))
    clipped = clip_ranges(clean, 1.2)
    finite = clipped[np.isfinite(clipped)]
    assert np.all(finite < 1.2)
    angles = amin + inc * np.arange(len(ranges))
    front = front_clearance(clean, angles)
    assert math.isinf(front) or (front >= 0 and math.isfinite(front))
    s = slam()
    try:
        s.process(clean, amin, inc, rmin, rmax, odom, 0.0, angle_max=amax)
    except ValueError as exc:                    # the core's own checks (e.g. more than a full turn)
        assert str(exc)
    x, y, yaw = s.pose
    assert all(math.isfinite(v) for v in (x, y, yaw))
    state = mdp.build_state(mdp.StateInputs(front, rmax, 0.0, 25.0, 25.0, 5.0, 0.0, 3.0, 10.0, 0.5, 0.0, 1.0))
    assert np.all(state >= mdp.STATE_LOW) and np.all(state <= mdp.STATE_HIGH)


GRID = Grid(np.where(np.arange(40 * 40).reshape(40, 40) % 40 == 20, 100, 0).astype(np.int8), 0.1, 0.0, 0.0)


@FUZZ
@given(anyfloat, anyfloat, st.one_of(st.none(), anyfloat))
def test_any_goal_is_refused_with_a_reason_or_accepted(x, y, yaw):
    COUNTS["inputs"] += 1
    nav = Navigator(costmap=CostmapConfig())
    try:
        nav.set_goal(x, y, yaw, t=0.0, grid=GRID)
    except GoalError as exc:
        assert nav.status == NavStatus.FAILED and str(exc).startswith("invalid goal")
        out = nav.step(GRID, (0.5, 0.5, 0.0), (0.0, 0.0), t=0.1)
        assert (out.vx, out.wz) == (0.0, 0.0)      # a refused goal never drives the robot
        return
    assert all(math.isfinite(v) for v in (x, y)) and (yaw is None or math.isfinite(yaw))
    out = nav.step(GRID, (0.5, 0.5, 0.0), (0.0, 0.0), t=0.1)
    assert math.isfinite(out.vx) and math.isfinite(out.wz)


def test_goal_far_outside_the_map_is_refused_not_allocated():
    COUNTS["inputs"] += 1
    """Found by the fuzz above: a goal 1.7e9 m away made the costmap try to allocate 1 TiB."""
    nav = Navigator()
    try:
        nav.set_goal(0.0, 1.7e9, None, t=0.0, grid=GRID)
        raise AssertionError("a goal 1.7e9 m away was accepted")
    except GoalError as exc:
        assert "max_goal_distance" in str(exc)
    nav = Navigator()                     # without a map at set_goal time: refused at the first cycle
    nav.set_goal(5000.0, 0.0, None, t=0.0)
    out = nav.step(GRID, (0.5, 0.5, 0.0), (0.0, 0.0), t=0.1)
    assert out.status == NavStatus.FAILED and "max_goal_distance" in out.reason and out.vx == 0.0
