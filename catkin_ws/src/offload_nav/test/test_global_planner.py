"""Global planner: shortest paths around walls (checked against a heapq Dijkstra), inflation, no path."""
import heapq
import math

import cv2
import numpy as np
import pytest

from offload_nav._planner_core import cost_to_go
from offload_nav.core.grid import Grid
from offload_nav.nav.costmap import INSCRIBED, Costmap, CostmapConfig
from offload_nav.nav.global_planner import BLOCKED, GlobalPlanner, PlannerConfig

RES = 0.05


def grid(w=120, h=80, value=0):
    return Grid(np.full((h, w), value, dtype=np.int8), RES, 0.0, 0.0)


def wall_grid():
    """6 x 4 m, a wall at x = 3 from y = 0 to y = 3 (the way round is above it)."""
    g = grid()
    g.data[0:60, 59:61] = 100
    return g


def reference_dijkstra(step, goal):
    H, W = step.shape
    D = np.full((H, W), np.inf)
    D[goal] = 0.0
    pq = [(0.0, goal)]
    nb = [(dr, dc, math.hypot(dr, dc)) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc]
    while pq:
        d, (r, c) = heapq.heappop(pq)
        if d > D[r, c]:
            continue
        for dr, dc, length in nb:
            rr, cc = r + dr, c + dc
            if 0 <= rr < H and 0 <= cc < W and step[rr, cc] < BLOCKED:
                nd = d + length * 0.5 * (step[r, c] + step[rr, cc])
                if nd < D[rr, cc]:
                    D[rr, cc] = nd
                    heapq.heappush(pq, (nd, (rr, cc)))
    return D


def reference_lattice_cost(cm, start, goal, k=2):
    from offload_nav.nav.global_planner import _pool_max
    cost = _pool_max(cm.cost, k)
    step = np.where(cost >= INSCRIBED, BLOCKED, 1.0)
    res = cm.resolution * k
    cell = lambda p: (int((p[1] - cm.origin_y) // res), int((p[0] - cm.origin_x) // res))
    return reference_dijkstra(step, cell(goal))[cell(start)] * res


# lowest step 1: the C++ core's bucket queue (every edge costs >= 1); 0.25: its binary heap
@pytest.mark.parametrize("lowest", [1.0, 0.25])
@pytest.mark.parametrize("shape, goal", [((40, 50), (3, 3)), ((1, 7), (0, 6)), ((33, 1), (0, 0))])
def test_cost_to_go_equals_reference_dijkstra(shape, goal, lowest):
    rng = np.random.default_rng(0)
    step = lowest + rng.random(shape) * 2.0
    if shape == (40, 50):
        step[5:35, 20] = BLOCKED
        step[20, 25:50] = BLOCKED
    step[rng.random(shape) < 0.08] = BLOCKED
    step[goal] = 1.0
    pot = cost_to_go(step, goal[0], goal[1], BLOCKED)
    ref = reference_dijkstra(step, goal)
    assert np.array_equal(np.isfinite(pot), np.isfinite(ref))
    assert np.isinf(pot).any() or shape != (40, 50)       # the random blocks do cut cells off
    assert np.array_equal(pot, ref)           # the same sums: bit for bit


def test_cost_to_go_blocked_goal_and_bad_input():
    step = np.ones((3, 3))
    step[1, 1] = BLOCKED
    pot = cost_to_go(step, 1, 1, BLOCKED)
    assert pot[1, 1] == 0.0 and np.isinf(np.delete(pot.ravel(), 4)).all()
    with pytest.raises(ValueError, match="outside the grid"):
        cost_to_go(step, 3, 0, BLOCKED)
    with pytest.raises(ValueError, match="2-D"):
        cost_to_go(np.ones(4), 0, 0, BLOCKED)


def test_shortest_path_around_a_wall_respects_inflation():
    g = wall_grid()
    cfg = CostmapConfig()
    cm = Costmap(g, cfg)                  # no unknown margin: the wall closes the bottom edge
    plan = GlobalPlanner().plan(cm, (1.0, 1.0), (5.0, 1.0))
    assert plan.ok, plan.reason
    assert np.allclose(plan.path[0], (1.0, 1.0)) and np.allclose(plan.path[-1], (5.0, 1.0))
    # goes round the top of the wall (y = 3), keeping its centre out of the inscribed zone
    assert plan.path[:, 1].max() > 3.0 + cfg.inscribed_radius - 0.1
    cost = cm.cost_at(plan.path[1:-1, 0], plan.path[1:-1, 1])
    assert np.all(cost < INSCRIBED)
    occ_y, occ_x = np.nonzero(g.data >= 65)
    ox, oy = (occ_x + 0.5) * RES, (occ_y + 0.5) * RES
    clearance = np.sqrt(((plan.path[:, None, 0] - ox) ** 2 + (plan.path[:, None, 1] - oy) ** 2).min(axis=1))
    assert clearance.min() >= cfg.inscribed_radius
    # near-shortest: the tight way round the wall's end (with the inscribed clearance) is the bound
    top = 3.0 + cfg.inscribed_radius
    tight = 2 * math.hypot(2.0, top - 1.0)
    assert tight <= plan.length <= tight * 1.25
    # steps are between 8-connected neighbours of the planning lattice
    steps = np.hypot(*np.diff(plan.path[1:-1], axis=0).T)
    assert steps.max() <= math.sqrt(2) * RES * PlannerConfig().downsample + 1e-9


def test_path_is_the_shortest_one_on_its_lattice():
    g = wall_grid()
    cm = Costmap(g, CostmapConfig())
    plan = GlobalPlanner(PlannerConfig(cost_factor=0.0)).plan(cm, (1.0, 1.0), (5.0, 1.0))
    assert plan.ok
    # with cost_factor 0 the potential at the start is the length of the path's cells (descent is
    # optimal): the inner steps plus the first and last cell steps
    inner = np.hypot(*np.diff(plan.path[1:-1], axis=0).T).sum()
    cell = RES * PlannerConfig().downsample
    assert inner + 2 * cell - 1e-9 <= plan.cost <= inner + 2 * math.sqrt(2) * cell + 1e-9
    # and the lattice optimum: 8-connected distance round the wall's end
    assert plan.cost == pytest.approx(reference_lattice_cost(cm, (1.0, 1.0), (5.0, 1.0)), rel=1e-6)


def test_unknown_space_is_planned_through():
    g = grid(value=-1)
    cm = Costmap(g, CostmapConfig(), include=[(0.5, 2.0), (8.0, 2.0)])      # goal beyond the map
    plan = GlobalPlanner().plan(cm, (0.5, 2.0), (8.0, 2.0))
    assert plan.ok, plan.reason
    assert plan.length == pytest.approx(7.5, rel=0.05)


def test_no_path_is_a_result_not_an_exception():
    g = grid()
    g.data[30:50, 70] = 100
    g.data[30:50, 90] = 100
    g.data[30, 70:91] = 100
    g.data[50, 70:91] = 100                     # a closed box around (4.0, 2.0)
    cm = Costmap(g, CostmapConfig(), include=[(1.0, 1.0)])
    planner = GlobalPlanner()
    plan = planner.plan(cm, (1.0, 1.0), (4.0, 2.0))
    assert not plan.ok and "no path" in plan.reason
    assert plan.path.shape == (0, 2)
    inside = planner.plan(cm, (1.0, 1.0), (3.52, 2.0))
    assert not inside.ok and "inside an obstacle" in inside.reason
    nan = planner.plan(cm, (1.0, 1.0), (math.nan, 2.0))
    assert not nan.ok and "not finite" in nan.reason


def test_goal_next_to_a_wall_moves_within_default_tolerance():
    g = wall_grid()
    cm = Costmap(g, CostmapConfig(), include=[(1.0, 1.0)])
    goal = (2.85, 1.0)                           # 0.1 m from the wall: in the inscribed zone
    plan = GlobalPlanner(PlannerConfig(default_tolerance=0.5)).plan(cm, (1.0, 1.0), goal)
    assert plan.ok
    assert 0.0 < math.dist(plan.goal, goal) <= 0.5
    strict = GlobalPlanner(PlannerConfig(default_tolerance=0.0)).plan(cm, (1.0, 1.0), goal)
    assert not strict.ok and "too close" in strict.reason


def test_start_grazing_a_wall_can_still_plan_out():
    g = wall_grid()
    cm = Costmap(g, CostmapConfig(), include=[(1.0, 1.0)])
    start = (2.85, 1.0)                          # centre within the inscribed radius of the wall
    plan = GlobalPlanner().plan(cm, start, (1.0, 1.0))
    assert plan.ok, plan.reason


def test_potential_is_the_local_planners_goal_distance():
    g = grid()
    cm = Costmap(g, CostmapConfig())
    plan = GlobalPlanner().plan(cm, (0.5, 2.0), (5.5, 2.0))
    d = plan.distance_to_goal(np.array([5.5, 3.0, 0.5]), np.array([2.0, 2.0, 2.0]))
    assert d[0] < 0.2 and d[1] == pytest.approx(2.5, abs=0.15) and d[2] == pytest.approx(5.0, abs=0.15)
    assert plan.distance_to_path(3.0, 3.0) == pytest.approx(1.0, abs=0.15)
    assert np.isinf(plan.distance_to_goal(-50.0, 0.0))
    # one point (floats, the navigator's call) is looked up as the vectorised call does, edges included
    rng = np.random.default_rng(1)
    xs = np.concatenate([rng.uniform(-1.0, 7.0, 300), [plan.origin_x, plan.origin_x - 1e-12, 6.0]])
    ys = np.concatenate([rng.uniform(-1.0, 5.0, 300), [plan.origin_y, 2.0, plan.origin_y + 1e-12]])
    want = plan.distance_to_goal(xs, ys)
    got = np.array([plan.distance_to_goal(float(x), float(y)) for x, y in zip(xs, ys)])
    assert np.array_equal(got, want)


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_coarse_cells_take_the_highest_cost_of_their_fine_cells(k):
    from offload_nav.nav.global_planner import _pool_max
    rng = np.random.default_rng(k)
    for shape in ((7, 9), (40, 64), (1, 1), (5, 2)):
        a = rng.integers(0, 255, shape).astype(np.uint8)
        h, w = shape
        padded = np.zeros((-(-h // k) * k, -(-w // k) * k), dtype=np.uint8)
        padded[:h, :w] = a
        expected = padded.reshape(padded.shape[0] // k, k, padded.shape[1] // k, k).max(axis=(1, 3))
        assert np.array_equal(_pool_max(a, k), expected)


NEIGHBOURS = ((0, 1, 1.0), (0, -1, 1.0), (1, 0, 1.0), (-1, 0, 1.0),
              (1, 1, math.sqrt(2.0)), (1, -1, math.sqrt(2.0)), (-1, 1, math.sqrt(2.0)), (-1, -1, math.sqrt(2.0)))


def reference_extend_into(potential: np.ndarray, cells: np.ndarray, passes: int, penalty: float) -> None:
    """The numpy/OpenCV version the C++ extend_into replaced."""
    if passes <= 0 or not cells.any():
        return
    far = np.float32(1e30)
    ext = np.where(np.isfinite(potential), potential, far).astype(np.float32)
    kernel = np.ones((3, 3), np.uint8)
    for _ in range(passes):
        cand = cv2.erode(ext, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=float(far)) + np.float32(penalty)
        upd = cells & (cand < ext) & (cand < far * 0.5)
        if not upd.any():
            break
        ext[upd] = cand[upd]
    done = cells & (ext < far * 0.5)
    potential[done] = ext[done]


def reference_descend(potential: np.ndarray, step_cost: np.ndarray, start: tuple[int, int],
            scale: float = 1.0) -> list[tuple[int, int]]:
    """The Python descent the C++ descend replaced."""
    H, W = potential.shape
    pot = potential
    r, c = start
    cells = [(r, c)]
    limit = H * W
    while pot[r, c] > 0.0 and len(cells) <= limit:
        best, nxt = pot[r, c], None
        here = 0.5 * scale * step_cost[r, c]
        for dr, dc, length in NEIGHBOURS:
            rr, cc = r + dr, c + dc
            if 0 <= rr < H and 0 <= cc < W:
                v = pot[rr, cc]
                if v < best:
                    v2 = v + length * (here + 0.5 * scale * step_cost[rr, cc])
                    if nxt is None or v2 < nxt[0]:
                        nxt = (v2, rr, cc)
        if nxt is None:
            break
        r, c = nxt[1], nxt[2]
        cells.append((r, c))
    return cells


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_descent_and_extension_equal_the_python_references(seed):
    """The C++ descend and extend_into give the Python versions' cells and values exactly, on
    potentials from random step costs with blocked cells, ties (integer steps) and edge cells."""
    from offload_nav._planner_core import descend, extend_into
    rng = np.random.default_rng(seed)
    shape = (37, 53)
    step = rng.integers(1, 4, shape).astype(np.float64) if seed == 1 else 1.0 + rng.random(shape) * 2.0
    blocked = rng.random(shape) < 0.15
    blocked[10:30, 25] = True
    goal = (3, 50)
    blocked[goal] = False
    step[blocked] = BLOCKED
    pot = cost_to_go(step, goal[0], goal[1], BLOCKED) * 0.05
    for start in [(35, 1), (0, 0), (20, 30), goal]:
        if np.isfinite(pot[start]):
            want = reference_descend(pot, step, start, 0.05)
            got = descend(pot, step, start[0], start[1], 0.05)
            assert [tuple(map(int, c)) for c in got] == want
    for passes, penalty in [(3, 0.6), (8, 1.7), (1, 0.1)]:
        a, b = pot.copy(), pot.copy()
        reference_extend_into(a, blocked, passes, penalty)
        extend_into(b, blocked, passes, penalty)
        assert np.array_equal(a, b)
        assert np.isfinite(b[blocked]).any() and not np.array_equal(b, pot)
    with pytest.raises(ValueError, match="start cell outside"):
        descend(pot, step, 40, 0, 0.05)
    with pytest.raises(ValueError, match="shape"):
        extend_into(pot.copy(), blocked[:, :-1], 2, 1.0)
