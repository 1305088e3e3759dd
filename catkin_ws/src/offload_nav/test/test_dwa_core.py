"""The C++ trajectory scoring of the DWA (offload_nav._nav_core) against the numpy scoring it replaced.

The reference below is the numpy code the local planner ran before (rollout, Costmap.footprint_collides,
cost_at, Plan.distance_to_path / _to_goal, with its collision fallbacks), kept here so the two can be
compared on real maps: every world's ground-truth grid, poses near walls, in the open and touching
obstacles, moving and stopped. Same samples, same costs, same choice.
"""
import math

import numpy as np
import pytest

from support.helpers import world_grid
from offload_nav.core.paths import resolve
from offload_nav.nav.costmap import Costmap, CostmapConfig
from offload_nav.nav.dwa import DWAPlanner, rollout
from offload_nav.nav.global_planner import GlobalPlanner
from offload_nav.world import load_world

WORLDS = ["dead_end.yaml", "office.yaml", "open_room.yaml", "cylinders.yaml", "sdf_example.sdf"]


def reference_scores(dwa: DWAPlanner, pose, velocity, costmap: Costmap, plan, near_goal=False):
    """The numpy scoring: total cost per sample (inf = invalid) and the collision flags."""
    c = dwa.config
    x, y, yaw = pose
    samp = dwa.samples(*velocity)
    v, w = samp[:, 0], samp[:, 1]
    vmax = max(float(np.abs(v).max()), 1e-9)
    wmax = max(float(np.abs(w).max()), 1e-9)
    steps = int(math.ceil(max(c.sim_time * vmax / c.sim_granularity, c.sim_time * wmax / c.angular_sim_granularity,
                              1.0)))
    dt_sim = c.sim_time / steps
    extra = int(math.ceil(c.stop_time_buffer / dt_sim - 1e-9)) if c.stop_time_buffer > 0 else 0
    times = dt_sim * np.arange(1, steps + extra + 1)
    xs, ys, th = rollout(x, y, yaw, v, w, times)
    collides = costmap.footprint_collides(xs, ys, th).any(axis=1)
    if bool(costmap.footprint_collides(x, y, yaw)):
        collides = (costmap.cost_at(xs, ys) >= 253).any(axis=1)
    elif collides.all():
        collides = costmap.footprint_collides(xs, ys, th, costmap.config.escape_padding).any(axis=1)
    xs, ys, th = xs[:, :steps], ys[:, :steps], th[:, :steps]
    ex, ey, eth = xs[:, -1], ys[:, -1], th[:, -1]
    path_end, goal_end = plan.distance_to_path(ex, ey), plan.distance_to_goal(ex, ey)
    if near_goal or c.forward_point_distance == 0.0:
        path_front, goal_front = path_end, goal_end
    else:
        fx, fy = ex + c.forward_point_distance * np.cos(eth), ey + c.forward_point_distance * np.sin(eth)
        path_front, goal_front = plan.distance_to_path(fx, fy), plan.distance_to_goal(fx, fy)
        goal_front = np.where(np.isfinite(goal_front), goal_front, goal_end)
    occ = costmap.cost_at(xs, ys).max(axis=1).astype(np.float64)
    total = (0.5 * c.path_distance_bias * (path_end + path_front) + 0.5 * c.goal_distance_bias * (goal_end + goal_front)
             + c.occdist_scale * occ + c.twirling_scale * np.abs(w) + c.speed_bias * (1.0 - v / c.max_vel_x))
    valid = ~collides & np.isfinite(total) & (np.abs(v) <= c.max_vel_trans + 1e-9)
    valid &= ~((np.abs(v) < c.min_vel_trans) & (np.abs(w) < c.min_vel_theta))
    return np.where(valid, total, np.inf), collides, np.stack([xs, ys, th], axis=-1)


def scenes(world_file: str, n: int, seed: int):
    """(costmap, plan, pose, velocity) at random free and near-wall poses of a world's true map."""
    world = load_world(resolve(world_file, "worlds"))
    grid = world_grid(world)
    rng = np.random.default_rng(seed)
    goal = (0.0, 0.0)
    x0, y0, x1, y1 = grid.extent()
    cm = Costmap(grid, CostmapConfig(), include=[goal])
    out = []
    while len(out) < n:
        x, y = rng.uniform(x0 + 0.5, x1 - 0.5), rng.uniform(y0 + 0.5, y1 - 0.5)
        if cm.cost_at(x, y) >= 254:
            continue
        yaw = rng.uniform(-math.pi, math.pi)
        plan = GlobalPlanner().plan(cm, (x, y), goal)
        velocity = (rng.uniform(0.0, 0.5), rng.uniform(-1.0, 1.0)) if rng.random() < 0.7 else (0.0, 0.0)
        out.append((cm, plan, (x, y, yaw), velocity))
    return out


@pytest.mark.parametrize("world_file", WORLDS)
def test_the_cpp_scoring_equals_the_numpy_scoring_on_every_world(world_file):
    dwa = DWAPlanner(score_all=True)
    modes = {"touching": 0, "free": 0}
    for cm, plan, pose, velocity in scenes(world_file, 25, seed=len(world_file)):
        res = dwa.compute(pose, velocity, cm, plan)
        costs, collides, traj = reference_scores(dwa, pose, velocity, cm, plan)
        modes["touching" if cm.footprint_collides(*pose) else "free"] += 1
        assert np.array_equal(res.collides, collides), (world_file, pose)
        assert np.array_equal(np.isinf(res.costs), np.isinf(costs)), (world_file, pose)
        finite = np.isfinite(costs)
        assert np.allclose(res.costs[finite], costs[finite], rtol=0, atol=1e-9), (world_file, pose)
        expected_best = int(np.argmin(costs)) if finite.any() else -1
        assert res.best == expected_best, (world_file, pose)
        assert np.allclose(res.trajectories, traj, atol=1e-12)
        if res.best >= 0:
            assert np.array_equal(res.best_trajectory, res.trajectories[res.best])
    assert modes["free"] > 0


@pytest.mark.parametrize("world_file", WORLDS)
def test_the_bounded_scoring_chooses_what_scoring_every_sample_chooses(world_file):
    """Rolling out only the samples whose bound (their cost with occ = 0) can still beat the best: the
    same choice and cost, every rolled-out sample scored as in full, and most samples skipped."""
    full, bounded = DWAPlanner(score_all=True), DWAPlanner()
    skipped = total = 0
    for cm, plan, pose, velocity in scenes(world_file, 25, seed=len(world_file)) + \
            scenes(world_file, 10, seed=7 + len(world_file)):
        for near_goal in (False, True):
            a = full.compute(pose, velocity, cm, plan, near_goal=near_goal)
            b = bounded.compute(pose, velocity, cm, plan, near_goal=near_goal)
            assert (b.best, b.valid, b.vx, b.wz) == (a.best, a.valid, a.vx, a.wz), (world_file, pose)
            assert a.rolled_out.all()
            r = b.rolled_out
            assert r[b.best] if b.best >= 0 else r.all()
            assert np.array_equal(b.costs[r], a.costs[r]) and np.array_equal(b.collides[r], a.collides[r])
            assert np.isinf(b.costs[~r]).all() and not b.valid_mask[~r].any()
            # a skipped sample's bound (its plan terms are kept) is above the chosen cost, or equal at a
            # higher index, or it could not be valid (an infinite bound, or too slow)
            bound = (b.terms["path"].astype(np.float64) + b.terms["goal"]) + b.terms["extra"]
            skip = np.nonzero(~r)[0]
            v, w = b.samples[skip, 0], b.samples[skip, 1]
            c = bounded.config
            too_slow = (np.abs(v) < c.min_vel_trans) & (np.abs(w) < c.min_vel_theta)
            assert ((bound[skip] > a.costs[a.best]) | ((bound[skip] == a.costs[a.best]) & (skip > a.best))
                    | ~np.isfinite(bound[skip]) | too_slow).all(), (world_file, pose)
            skipped += int((~r).sum())
            total += r.size
    assert skipped > 0, "the bound never skipped a sample"


def test_a_robot_touching_a_wall_is_scored_by_its_centre_like_the_numpy_scoring():
    world = load_world(resolve("dead_end.yaml", "worlds"))
    cm = Costmap(world_grid(world), CostmapConfig(), include=[(0.0, 0.0)])
    rows, cols = np.nonzero(cm.lethal)
    dwa = DWAPlanner(score_all=True)
    checked = 0
    for k in range(0, rows.size, max(1, rows.size // 40)):
        # a pose beside a lethal cell, facing it: beyond the inscribed radius (the centre is not in
        # collision) but within the padded footprint's half-length (the footprint is)
        for side in (-1.0, 1.0):
            x = cm.origin_x + (cols[k] + 0.5) * cm.resolution + side * 0.29
            y = cm.origin_y + (rows[k] + 0.5) * cm.resolution
            if cm.cost_at(x, y) < 253 and cm.footprint_collides(x, y, 0.0):
                break
        else:
            continue
        plan = GlobalPlanner().plan(cm, (x, y), (0.0, 0.0))
        res = dwa.compute((x, y, 0.0), (0.0, 0.0), cm, plan)
        costs, collides, _ = reference_scores(dwa, (x, y, 0.0), (0.0, 0.0), cm, plan)
        assert np.array_equal(res.collides, collides)
        assert res.best == (int(np.argmin(costs)) if np.isfinite(costs).any() else -1)
        checked += 1
    assert checked >= 5


def test_the_core_refuses_a_window_that_misses_the_trajectories():
    from offload_nav._nav_core import dwa_score
    cost = np.zeros((100, 100), dtype=np.uint8)
    stack = np.zeros((32, 10, 10), dtype=bool)         # covers cells 0..9 only
    with pytest.raises(IndexError, match="window"):
        dwa_score(0.25, 0.25, 0.0, np.array([1.0]), np.array([0.0]), np.linspace(0.1, 2.0, 20), 20, 0.3, True,
                  cost, 0.0, 0.0, 0.05, 20, 0, stack, 0, 0, None, None, 0.0, 0.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="steps"):
        dwa_score(0.0, 0.0, 0.0, np.array([1.0]), np.array([0.0]), np.array([0.1]), 2, 0.3, True,
                  cost, 0.0, 0.0, 0.05, 20, 1, stack, 0, 0, None, None, 0.0, 0.0, 0.0, 1.0)


def test_the_window_samples_are_numpys_linspace_grid():
    from offload_nav._nav_core import dwa_samples

    def numpy_samples(lo_v, hi_v, lo_w, hi_w, nv, nw):
        vs = np.linspace(lo_v, hi_v, nv) if nv > 1 else np.array([0.5 * (lo_v + hi_v)])
        ws = np.linspace(lo_w, hi_w, nw) if nw > 1 else np.array([0.5 * (lo_w + hi_w)])
        if lo_w <= 0.0 <= hi_w and not np.any(ws == 0.0):
            ws = np.append(ws, 0.0)
        V, W = np.meshgrid(vs, ws, indexing="ij")
        return np.column_stack([V.ravel(), W.ravel()])

    rng = np.random.default_rng(5)
    cases = [(0.0, 0.125, -0.16, 0.16, 20, 20), (0.4, 0.5, 0.0, 0.0, 20, 20), (0.1, 0.1, -1.0, 1.0, 1, 21),
             (0.0, 0.5, -0.3, 0.2, 3, 2)]
    cases += [tuple(np.sort(rng.uniform(-1, 1, 2))) + tuple(np.sort(rng.uniform(-2, 2, 2))) +
              (int(rng.integers(1, 30)), int(rng.integers(1, 30))) for _ in range(200)]
    for lo_v, hi_v, lo_w, hi_w, nv, nw in cases:
        assert np.array_equal(dwa_samples(lo_v, hi_v, lo_w, hi_w, nv, nw),
                              numpy_samples(lo_v, hi_v, lo_w, hi_w, nv, nw)), (lo_v, hi_v, lo_w, hi_w, nv, nw)
    with pytest.raises(ValueError, match="at least one"):
        dwa_samples(0.0, 1.0, 0.0, 1.0, 0, 3)
