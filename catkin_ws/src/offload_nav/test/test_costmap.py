"""Costmap: costmap_2d-style inflation of the padded Jackal footprint, unknown space, footprint collision."""
import math

import numpy as np
import pytest

from offload_nav.nav.costmap import INSCRIBED, LETHAL, Costmap, CostmapConfig

from support.helpers import world_grid
from offload_nav.core.grid import Grid
from offload_nav.core.params import ConfigError, from_mapping
from offload_nav.world.model import Box, World

RES = 0.05


def free_grid(w=100, h=100, value=0):
    return Grid(np.full((h, w), value, dtype=np.int8), RES, 0.0, 0.0)


def test_footprint_defaults_are_jackals():
    c = CostmapConfig()
    assert (c.footprint_length, c.footprint_width, c.footprint_padding) == (0.42, 0.33, 0.1)
    assert c.inscribed_radius == pytest.approx(0.265)
    assert c.circumscribed_radius == pytest.approx(math.hypot(0.31, 0.265))
    # the padded footprint covers the simulator's 0.508 x 0.43 m chassis
    a, b = c.half_extents
    assert 2 * a >= 0.508 and 2 * b >= 0.43


def test_inflation_profile_around_one_obstacle():
    g = free_grid()
    g.data[50, 50] = 100
    cfg = CostmapConfig()
    cm = Costmap(g, cfg)
    assert cm.cost[50, 50] == LETHAL
    xs = (np.arange(100) + 0.5) * RES
    d = np.abs(xs - xs[50])                       # along the obstacle's row
    row = cm.cost[50]
    assert np.all(row[(d > 0) & (d <= cfg.inscribed_radius)] == INSCRIBED)
    band = (d > cfg.inscribed_radius + 1e-9) & (d <= cfg.inflation_radius)
    expected = 252 * np.exp(-cfg.cost_scaling_factor * (d[band] - cfg.inscribed_radius))
    assert np.allclose(row[band], expected, atol=1.0)
    assert np.all(np.diff(row[51:].astype(int)) <= 0)         # decays with distance
    assert np.all(row[d > cfg.inflation_radius + 1e-9] == 0)


def test_unknown_cells_are_traversable_at_their_cost():
    g = free_grid(value=-1)
    cm = Costmap(g, CostmapConfig(unknown_cost=30))
    assert not cm.lethal.any()
    assert np.all(cm.cost == 30)
    assert not cm.footprint_collides(2.5, 2.5, 0.3)


def test_lethal_threshold_of_probabilistic_maps():
    g = free_grid()
    g.data[10, 10] = 64
    g.data[20, 20] = 65
    cm = Costmap(g, CostmapConfig())
    assert not cm.lethal[10, 10] and cm.lethal[20, 20]


def test_costmap_grows_to_include_a_goal_beyond_the_map():
    g = free_grid(40, 40)
    cfg = CostmapConfig(unknown_margin=1.0)
    cm = Costmap(g, cfg, include=[(1.0, 1.0), (6.0, -3.0)])
    x0, y0, x1, y1 = cm.extent()
    assert x0 <= 0.0 and y0 <= -4.0 + 1e-9 and x1 >= 7.0 - 1e-9 and y1 >= 2.0
    assert cm.contains(6.0, -3.0, 0.9)
    # the grid's own cells are copied 1:1 onto the same lattice, the rest is unknown
    r, c, inside = cm.cells(1.0, 1.0)
    assert inside and cm.occupancy[r, c] == 0
    r, c, inside = cm.cells(6.0, -3.0)
    assert inside and cm.occupancy[r, c] == -1
    assert (cm.origin_x / RES) == pytest.approx(round(cm.origin_x / RES))


def test_rectangular_footprint_collision_depends_on_heading():
    g = free_grid()
    g.data[:, 60] = 100                            # a wall at x = 3.0 .. 3.05
    cm = Costmap(g, CostmapConfig())
    # 0.34 m from the wall face: parallel to it the padded half-width 0.265 clears it (with the
    # heading bin's and the cell's margins), facing it the half-length 0.31 does not
    x = 3.0 - 0.34
    assert not cm.footprint_collides(x, 2.5, math.pi / 2)
    assert not cm.footprint_collides(x, 2.5, -math.pi / 2)
    x = 3.0 - 0.30
    assert cm.footprint_collides(x, 2.5, 0.0)
    assert cm.footprint_collides(x, 2.5, math.pi)
    assert not cm.footprint_collides(1.0, 2.5, 0.0)
    # vectorised, and the same answer from the whole-map stack and the local window
    xs = np.linspace(2.0, 3.5, 31)
    yaws = np.linspace(-math.pi, math.pi, 31)
    local = cm.footprint_collides(xs, np.full_like(xs, 2.5), yaws)
    full = cm.cspace[cm.heading_bin(yaws), *cm.cells(xs, np.full_like(xs, 2.5))[:2]]
    assert np.array_equal(local, full)


def test_footprint_collision_is_conservative_for_the_chassis():
    """Wherever the simulator's 0.508 x 0.43 m chassis touches a lethal cell, the padded footprint's
    configuration space says collision (heading bins and cells are covered by the padding)."""
    rng = np.random.default_rng(1)
    g = free_grid()
    cells = rng.integers(0, 100, size=(40, 2))
    g.data[cells[:, 0], cells[:, 1]] = 100
    cfg = CostmapConfig()
    cm = Costmap(g, cfg)
    a, b = 0.254, 0.215
    u, v = np.meshgrid(np.linspace(-a, a, 15), np.linspace(-b, b, 13))
    for _ in range(400):
        x, y, yaw = rng.uniform(0.5, 4.5), rng.uniform(0.5, 4.5), rng.uniform(-math.pi, math.pi)
        px = x + math.cos(yaw) * u - math.sin(yaw) * v
        py = y + math.sin(yaw) * u + math.cos(yaw) * v
        touches = bool(cm.lethal_at(px, py).any())
        if touches:
            assert cm.footprint_collides(x, y, yaw), (x, y, yaw)


def test_world_grid_marks_obstacles_in_the_map_frame():
    world = World(name="t", bounds=(0.0, 0.0, 6.0, 4.0), obstacles=(Box((4.0, 2.0, 0.5), (0.2, 2.0, 1.0)),),
                  start=(1.0, 2.0, 0.0), goal=(5.0, 2.0))
    g = world_grid(world, RES)
    r, c = g.world_to_cell(3.0, 0.0)          # world (4, 2) is map (3, 0)
    assert g.data[r, c] == 100
    r, c = g.world_to_cell(0.0, 0.0)
    assert g.data[r, c] == 0
    rotated = World(name="t", bounds=world.bounds, obstacles=world.obstacles, start=(1.0, 2.0, math.pi / 2),
                    goal=(5.0, 2.0))
    g2 = world_grid(rotated, RES)
    r, c = g2.world_to_cell(0.0, -3.0)        # the wall is now to the robot's right
    assert g2.data[r, c] == 100


def test_config_errors_name_the_parameter():
    with pytest.raises(ConfigError, match="inflation_radius"):
        from_mapping(CostmapConfig, {"inflation_radius": -1.0}, "test")
    with pytest.raises(ConfigError, match="unknown_cost"):
        CostmapConfig(unknown_cost=300)


def _evolving_grids(seed: int, n: int):
    """A map that grows, shifts its origin by whole cells and changes obstacles near a moving robot."""
    rng = np.random.default_rng(seed)
    res = 0.05
    data = np.full((60, 80), -1, dtype=np.int8)
    ox, oy = 0.0, 0.0
    for _ in range(n):
        grow = rng.integers(0, 4, size=4) * rng.integers(0, 2)   # cells added on each side, often none
        data = np.pad(data, ((grow[0], grow[1]), (grow[2], grow[3])), constant_values=-1)
        ox, oy = ox - grow[2] * res, oy - grow[0] * res
        r, c = rng.integers(0, data.shape[0]), rng.integers(0, data.shape[1])
        patch = data[max(0, r - 8):r + 8, max(0, c - 8):c + 8]
        patch[...] = rng.choice(np.array([-1, 0, 0, 0, 100], dtype=np.int8), size=patch.shape)
        if rng.random() < 0.2:       # now and then a wide change, as a cloud map brings
            data[rng.random(data.shape) < 0.02] = 100
        yield Grid(data.copy(), res, ox, oy), (ox + rng.uniform(0, 3), oy + rng.uniform(0, 3))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_an_updated_costmap_equals_one_built_from_scratch(seed):
    cfg = CostmapConfig()
    previous = previous_fresh = None
    for grid, robot in _evolving_grids(seed, 25):
        fresh = Costmap(grid, cfg, include=[robot])
        updated = Costmap(grid, cfg, include=[robot], previous=previous)
        assert (updated.origin_x, updated.origin_y, updated.shape) == (fresh.origin_x, fresh.origin_y, fresh.shape)
        assert np.array_equal(updated.cost, fresh.cost)
        # the collision windows carried over equal ones built afresh, and answer the same
        for padding, (r0, c0, r1, c1, stack) in updated._windows.items():
            assert np.array_equal(stack, fresh._stack(r0, c0, r1, c1, padding)), padding
        rng = np.random.default_rng(len(updated._windows))
        xs, ys = robot[0] + rng.uniform(-1, 1, 200), robot[1] + rng.uniform(-1, 1, 200)
        yaws = rng.uniform(-3.2, 3.2, 200)
        assert np.array_equal(updated.footprint_collides(xs, ys, yaws), fresh.footprint_collides(xs, ys, yaws))
        if previous is not None:        # it gave its windows up: asked again, it builds them afresh
            assert np.array_equal(previous.footprint_collides(xs, ys, yaws),
                                  previous_fresh.footprint_collides(xs, ys, yaws))
        previous, previous_fresh = updated, fresh


def test_a_costmap_of_another_resolution_or_an_offset_lattice_is_not_reused():
    a = Grid(np.zeros((40, 40), dtype=np.int8), 0.05, 0.0, 0.0)
    a.data[20, 20] = 100
    prev = Costmap(a, CostmapConfig())
    for other in (Grid(a.data.copy(), 0.1, 0.0, 0.0), Grid(a.data.copy(), 0.05, 0.012, 0.0)):
        fresh = Costmap(other, CostmapConfig())
        assert np.array_equal(Costmap(other, CostmapConfig(), previous=prev).cost, fresh.cost)
    assert Costmap(Grid(a.data.copy(), 0.05, 0.012, 0.0))._reuse(prev) is None


def test_the_scalar_pose_check_equals_the_vectorised_one():
    world = World("t", (0.0, 0.0, 6.0, 4.0), (Box((3.0, 2.0, 0.5), (0.4, 2.0, 1.0)),), (1.0, 2.0, 0.0), (5.0, 2.0))
    cm = Costmap(world_grid(world, map_frame=False), CostmapConfig(), include=[(9.0, 9.0)])
    rng = np.random.default_rng(4)
    x0, y0, x1, y1 = cm.extent()
    xs, ys = rng.uniform(x0 - 1, x1 + 1, 3000), rng.uniform(y0 - 1, y1 + 1, 3000)
    yaws = rng.uniform(-7.0, 7.0, 3000)
    expected = cm.footprint_collides(xs, ys, yaws)
    got = np.array([cm.pose_collides(x, y, t) for x, y, t in zip(xs, ys, yaws)])
    assert np.array_equal(got, expected) and expected.any() and not expected.all()


@pytest.mark.parametrize("bins, padding", [(32, 0.1), (32, 0.05), (7, 0.1), (130, 0.0)])
def test_footprint_stack_equals_each_bins_dilation(bins, padding):
    """The C++ stack (all bins in one pass) is cv2.dilate of the lethal cells by each bin's kernel,
    window by window, with lethal cells at the grid's edges and more than 64 bins (several bit words)."""
    import cv2
    from offload_nav._nav_core import footprint_stack
    from offload_nav.nav.costmap import _heading_kernels, _kernel_array
    rng = np.random.default_rng(bins)
    lethal = rng.random((70, 90)) < 0.01
    lethal[0, 5] = lethal[69, 89] = lethal[30, 0] = True
    lethal[40:42, 20:60] = True
    a, b = CostmapConfig(footprint_padding=padding).half_extents
    kernels = _heading_kernels(a, b, 0.05, bins)
    for r0, c0, r1, c1 in [(0, 0, 70, 90), (10, 13, 37, 80), (69, 0, 70, 1), (5, 5, 5, 9)]:
        got = footprint_stack(lethal, r0, c0, r1, c1, _kernel_array(a, b, 0.05, bins), bins)
        assert got.shape == (bins, r1 - r0, c1 - c0)
        for k in range(bins):
            want = cv2.dilate(lethal.astype(np.uint8), kernels[k], borderType=cv2.BORDER_CONSTANT, borderValue=0)
            assert np.array_equal(got[k], want[r0:r1, c0:c1] > 0), (k, (r0, c0, r1, c1))
    with pytest.raises(ValueError, match="window outside the grid"):
        footprint_stack(lethal, 0, 0, 71, 90, _kernel_array(a, b, 0.05, bins), bins)
    with pytest.raises(ValueError, match="one kernel per bin"):
        footprint_stack(lethal, 0, 0, 5, 5, _kernel_array(a, b, 0.05, bins)[:1], bins + 2)


def reference_inflation(lethal: np.ndarray, cfg: CostmapConfig, res: float) -> np.ndarray:
    """costmap_2d's inflation from OpenCV's exact Euclidean distance transform, in float32 metres."""
    import cv2
    from offload_nav.nav.costmap import MAX_NON_OBSTACLE
    cells = cv2.distanceTransform((~lethal).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    dist = np.sqrt(np.rint(np.square(cells, dtype=np.float64))).astype(np.float32) * np.float32(res)
    cost = np.zeros(lethal.shape, dtype=np.uint8)
    band = (dist > cfg.inscribed_radius) & (dist <= cfg.inflation_radius)
    decay = MAX_NON_OBSTACLE * np.exp(-cfg.cost_scaling_factor * (dist[band] - cfg.inscribed_radius))
    cost[band] = np.clip(np.rint(decay), 0, MAX_NON_OBSTACLE).astype(np.uint8)
    cost[dist <= cfg.inscribed_radius] = INSCRIBED
    cost[lethal] = LETHAL
    return cost


@pytest.mark.parametrize("cfg", [CostmapConfig(), CostmapConfig(inflation_radius=1.2, cost_scaling_factor=3.0),
                                 CostmapConfig(footprint_padding=0.0, inflation_radius=0.1)])
def test_inflation_equals_the_distance_transform_reference(cfg):
    """The C++ inflation (per-row nearest lethal cell, then the best row, looked up in the cost table)
    gives the costs of the exact distance transform, over the whole grid and over windows of it."""
    from offload_nav._nav_core import inflate_costs
    rng = np.random.default_rng(3)
    data = np.where(rng.random((90, 120)) < 0.004, 100, 0).astype(np.int8)
    data[10:12, 30:90] = 100
    data[0, 0] = data[89, 119] = 100
    cm = Costmap(Grid(data, 0.05), cfg)
    want = reference_inflation(cm.lethal, cfg, 0.05)
    assert np.array_equal(cm.cost, want)
    reach = cm._reach_cells()
    from offload_nav.nav.costmap import _inflation_table
    table = _inflation_table(cfg.inscribed_radius, cfg.inflation_radius, cfg.cost_scaling_factor, 0.05, reach)
    for r0, c0, r1, c1 in [(5, 7, 40, 100), (0, 0, 1, 120), (89, 119, 90, 120), (30, 30, 30, 40)]:
        assert np.array_equal(inflate_costs(cm.lethal, r0, c0, r1, c1, table, reach), want[r0:r1, c0:c1])
    with pytest.raises(ValueError, match="reach\\^2 \\+ 1"):
        inflate_costs(cm.lethal, 0, 0, 5, 5, table[:-1], reach)
