"""Seeded world families: warehouses, room grids, dead ends beyond the network's edge, clutter.

``generate(family, seed, **params)`` builds a :class:`~offload_nav.world.model.World` in the YAML world
format's terms (walls, boxes, cylinders, bounds, start, goal, network, temperature), so
:func:`write_world` writes a file that :func:`offload_nav.world.load_world` reads back as the same
World. The output depends only on (family, seed, params).

Every world has a path from start to goal for the padded footprint: on the world's true grid
(:func:`offload_nav.world.raster.true_grid`, outside the bounds blocked), the project's global planner
must find a path whose cells all keep ``clearance`` from every obstacle (default: the costmap's padded
footprint's circumscribed radius, so the robot can turn anywhere along it), from a start and to a goal
that keep it too. A layout that fails is drawn again from the next sub-seed, up to ``max_attempts``.

Families (their parameters: :data:`FAMILIES`, each a dataclass with documented, range-checked fields):

``shelf_aisles``   shelf rows (solid boxes) with aisles between them and cross lanes at both ends; some
                   aisles are closed by a pallet at the goal's end (dead-end aisles); start in the west
                   lane, goal in the east one; the access point covers the whole hall.
``room_grid``      a grid of rooms; the doors of a random spanning tree stay open, each other door is
                   walled up with ``walled_fraction``; furniture in the rooms; start in the south-west
                   room, goal in the north-east one.
``dead_end_edge``  a corridor aimed at the goal whose end is the back wall of the goal's enclosure
                   (open on its far side), as in ``dead_end.yaml``; the access point sits by the start
                   and its range ends ``beyond`` metres before the back wall, so the dead end's end
                   lies outside the network.
``clutter``        BARN-like: cylinders and boxes at a density between a start and a goal area, kept
                   off a random lane from start to goal that stays passable.
"""
from __future__ import annotations

import dataclasses
import math
import os
import zlib
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import yaml

from offload_nav.core.file_io import write_text_atomic
from offload_nav.core.params import ConfigError, from_mapping, param
from offload_nav.nav.costmap import INSCRIBED, Costmap, CostmapConfig
from offload_nav.nav.global_planner import GlobalPlanner, Plan, PlannerConfig
from offload_nav.world.model import DEFAULT_WALL_THICKNESS, World, WorldError
from offload_nav.world.raster import OCCUPIED, true_grid
from offload_nav.world.yaml_loader import parse_world_dict

CLEARANCE = round(CostmapConfig().circumscribed_radius, 3)
"""Default clearance of the checked path, m: the padded footprint's circumscribed radius."""
CHECK_RESOLUTION = 0.05
"""Cell size of the true grid the path is checked on, m (the costmap's)."""
DIGITS = 3
"""Coordinates are written rounded to millimetres (yaws to 1e-4 rad)."""


# --- parameters ------------------------------------------------------------------------------------

@dataclass
class Common:
    """Parameters of every family."""
    clearance: float = param(CLEARANCE, "Distance every cell of the checked start-goal path keeps from "
                                        "obstacles, m (default: the padded footprint's circumscribed radius)",
                             lo=0.05, hi=3.0)
    max_attempts: int = param(50, "Layouts drawn (sub-seeds) before giving up on a passable one", lo=1, hi=10000)


@dataclass
class ShelfAisles(Common):
    aisles: int = param(4, "Aisles between the shelf rows (the outer rows stand against the walls)", lo=1, hi=20)
    shelf_length: float = param(10.0, "Length of a shelf row, m (each row's east end varies by +-0.5 m)",
                                lo=3.0, hi=60.0)
    shelf_depth: float = param(1.0, "Depth of a shelf row, m (solid boxes)", lo=0.3, hi=4.0)
    aisle_width: float = param(1.6, "Mean aisle width, m (each aisle varies by +-0.15 m)", lo=1.2, hi=6.0)
    lane_width: float = param(3.0, "Width of the cross lanes at both ends of the shelves, m", lo=1.5, hi=10.0)
    closed_fraction: float = param(0.5, "Fraction of the aisles closed by a pallet at the goal's end "
                                        "(at least one stays open)", lo=0.0, hi=1.0)
    pallet_length: float = param(1.2, "Length of a pallet along its aisle, m", lo=0.4, hi=3.0)


@dataclass
class RoomGrid(Common):
    rows: int = param(3, "Rooms along y", lo=1, hi=10)
    cols: int = param(3, "Rooms along x", lo=1, hi=10)
    room_size: float = param(4.0, "Side of a square room, m", lo=2.5, hi=15.0)
    door_width: float = param(1.4, "Clear width of a door, m", lo=1.0, hi=3.0)
    walled_fraction: float = param(0.4, "Chance that a door not needed to connect the rooms is walled up",
                                   lo=0.0, hi=1.0)
    furniture: int = param(1, "Boxes (desks, cabinets) per room", lo=0, hi=6)


@dataclass
class DeadEndEdge(Common):
    corridor_length: float = param(7.0, "Length of the dead-end corridor, m", lo=3.0, hi=30.0)
    corridor_width: float = param(2.0, "Width of the corridor, m", lo=1.2, hi=5.0)
    beyond: float = param(1.0, "How far the corridor's back wall lies beyond the access point's range, m",
                          lo=0.1, hi=10.0)
    enclosure_width: float = param(8.0, "Extent of the goal's enclosure across the corridor, m", lo=4.0, hi=30.0)
    enclosure_depth: float = param(5.0, "Depth of the goal's enclosure along the corridor, m", lo=3.0, hi=20.0)
    clutter: int = param(3, "Loose boxes and cylinders around the routes", lo=0, hi=30)


@dataclass
class Clutter(Common):
    length: float = param(14.0, "Length of the field from start to goal, m", lo=6.0, hi=60.0)
    width: float = param(8.0, "Width of the field, m", lo=4.0, hi=40.0)
    density: float = param(0.12, "Fraction of the cluttered band's area the obstacles cover", lo=0.0, hi=0.35)
    min_size: float = param(0.1, "Smallest obstacle radius (cylinders) or half side (boxes), m", lo=0.05, hi=1.0)
    max_size: float = param(0.4, "Largest obstacle radius or half side, m", lo=0.05, hi=2.0)
    lane_margin: float = param(0.4, "Extra distance beyond the clearance kept free around the guaranteed "
                                    "lane, m", lo=0.0, hi=3.0)


# --- building a world in the YAML format ------------------------------------------------------------

def _r(v: float, digits: int = DIGITS) -> float:
    return float(round(float(v), digits)) + 0.0      # + 0.0: no -0.0 in the files


class _Spec:
    """The YAML world mapping being built (numbers rounded as written)."""

    def __init__(self):
        self.walls: list[list[float]] = []
        self.boxes: list[list[float]] = []
        self.cylinders: list[list[float]] = []

    def wall(self, x1, y1, x2, y2, thickness: float = DEFAULT_WALL_THICKNESS) -> None:
        if math.hypot(x2 - x1, y2 - y1) >= 0.01:
            w = [_r(x1), _r(y1), _r(x2), _r(y2)]
            self.walls.append(w if thickness == DEFAULT_WALL_THICKNESS else w + [_r(thickness)])

    def box(self, cx, cy, sx, sy, yaw: float = 0.0) -> None:
        self.boxes.append([_r(cx), _r(cy), _r(sx), _r(sy), _r(yaw, 4)])

    def cylinder(self, cx, cy, radius) -> None:
        self.cylinders.append([_r(cx), _r(cy), _r(radius)])

    def mapping(self, bounds, start, goal, network: dict, temperature: dict) -> dict:
        out: dict[str, Any] = {"bounds": [_r(v) for v in bounds]}
        for key in ("walls", "boxes", "cylinders"):
            if getattr(self, key):
                out[key] = getattr(self, key)
        out["start"] = [_r(start[0]), _r(start[1]), _r(start[2], 4)]
        out["goal"] = [_r(goal[0]), _r(goal[1])]
        out["network"] = {k: (_r(v) if isinstance(v, float) and k in ("range",) else v)
                          for k, v in network.items()}
        out["network"]["access_point"] = [_r(v) for v in network["access_point"]]
        out["temperature"] = temperature
        return out


def _network(ap, corners, margin: float = 1.0, exponent: float = 3.0) -> dict:
    """An access point whose range reaches every corner with ``margin`` (the channel of the shipped worlds)."""
    reach = max((math.hypot(x - ap[0], y - ap[1]) for x, y in corners), default=0.0) + margin
    return {"access_point": list(ap), "range": _r(reach, 1), "bandwidth": 20.0e6, "tx_power": 0.1,
            "path_loss_exponent": exponent, "noise_power": 1.0e-10}


def _zone(center, radius, celsius) -> dict:
    return {"center": [_r(center[0]), _r(center[1])], "radius": _r(radius), "celsius": _r(celsius, 1)}


def _corners(bounds):
    x0, y0, x1, y1 = bounds
    return [(x0, y0), (x0, y1), (x1, y0), (x1, y1)]


def _shelf_aisles(c: ShelfAisles, rng: np.random.Generator) -> dict:
    s = _Spec()
    widths = [c.aisle_width + rng.uniform(-0.15, 0.15) for _ in range(c.aisles)]
    x_west = c.lane_width
    x_max = x_west + c.shelf_length + 0.5 + c.lane_width
    ends, y, rows = [], 0.0, []
    for i in range(c.aisles + 1):                     # shelf rows, the outer ones against the walls
        end = x_west + c.shelf_length + rng.uniform(-0.5, 0.5)
        s.box((x_west + end) / 2, y + c.shelf_depth / 2, end - x_west, c.shelf_depth)
        rows.append((y, y + c.shelf_depth))
        ends.append(end)
        y += c.shelf_depth + (widths[i] if i < c.aisles else 0.0)
    y_max = y
    closed = min(int(round(c.closed_fraction * c.aisles)), c.aisles - 1)
    for i in sorted(rng.choice(c.aisles, size=closed, replace=False).tolist()):
        lo, hi = rows[i][1], rows[i + 1][0]
        x_end = min(ends[i], ends[i + 1]) - c.pallet_length / 2 - rng.uniform(0.0, 0.5)
        s.box(x_end, (lo + hi) / 2, c.pallet_length, hi - lo + 0.02)   # touches both shelves
    start = (c.lane_width / 2, rng.uniform(1.0, y_max - 1.0), 0.0)
    goal = (x_max - c.lane_width / 2, rng.uniform(1.0, y_max - 1.0))
    bounds = (0.0, 0.0, x_max, y_max)
    hot = (x_max - c.lane_width / 2, rng.uniform(0.5, y_max - 0.5))      # a charging bay in the east lane
    return s.mapping(bounds, start, goal, _network((1.0, y_max / 2), _corners(bounds)),
                     {"ambient": 22.0, "optimal": 25.0, "zones": [_zone(hot, 1.0, 40.0)]})


def _room_grid(c: RoomGrid, rng: np.random.Generator) -> dict:
    s, S = _Spec(), c.room_size
    t = DEFAULT_WALL_THICKNESS
    # doors between neighbours: ("v", r, i) joins rooms (r, i-1) and (r, i); ("h", r, i) joins (r-1, i), (r, i)
    doors = [("v", r, i) for r in range(c.rows) for i in range(1, c.cols)] + \
            [("h", r, i) for r in range(1, c.rows) for i in range(c.cols)]
    order = rng.permutation(len(doors))
    parent = list(range(c.rows * c.cols))

    def root(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    open_doors = set()
    for k in order:                                   # Kruskal on random weights: a spanning tree
        kind, r, i = doors[k]
        a, b = (r * c.cols + i - 1, r * c.cols + i) if kind == "v" else ((r - 1) * c.cols + i, r * c.cols + i)
        if root(a) != root(b):
            parent[root(a)] = root(b)
            open_doors.add(doors[k])
        elif rng.random() >= c.walled_fraction:
            open_doors.add(doors[k])
    door_centres = []
    gap = c.door_width + t                            # walls are lengthened by their thickness
    for kind, r, i in doors:
        lo = (r if kind == "v" else i) * S
        if (kind, r, i) in open_doors:
            u = lo + rng.uniform(0.3 + gap / 2, S - 0.3 - gap / 2)
            pieces = [(lo, u - gap / 2), (u + gap / 2, lo + S)]
            door_centres.append((i * S, u) if kind == "v" else (u, r * S))
        else:
            pieces = [(lo, lo + S)]
        for a, b in pieces:
            if kind == "v":
                s.wall(i * S, a, i * S, b)
            else:
                s.wall(a, r * S, b, r * S)
    start = (rng.uniform(0.8, S - 0.8), rng.uniform(0.8, S - 0.8), _r(rng.uniform(-math.pi, math.pi), 4))
    goal = ((c.cols - 1) * S + rng.uniform(0.8, S - 0.8), (c.rows - 1) * S + rng.uniform(0.8, S - 0.8))
    keep_off = door_centres + [start[:2], goal]
    for r in range(c.rows):
        for i in range(c.cols):
            for _ in range(c.furniture):
                for _try in range(20):
                    sx, sy = rng.uniform(0.4, 1.4), rng.uniform(0.4, 0.9)
                    cx, cy = i * S + rng.uniform(sx / 2 + 0.1, S - sx / 2 - 0.1), \
                        r * S + rng.uniform(sy / 2 + 0.1, S - sy / 2 - 0.1)
                    if all(math.hypot(cx - px, cy - py) > 1.2 + max(sx, sy) / 2 for px, py in keep_off):
                        s.box(cx, cy, sx, sy, float(rng.choice([0.0, math.pi / 2])))
                        break
    bounds = (0.0, 0.0, c.cols * S, c.rows * S)
    warm = (rng.integers(c.cols) * S + S / 2, rng.integers(c.rows) * S + S / 2)
    return s.mapping(bounds, start, goal, _network((bounds[2] / 2, bounds[3] / 2), _corners(bounds), exponent=3.3),
                     {"ambient": 23.0, "optimal": 25.0, "zones": [_zone(warm, S / 3, 38.0)]})


def _dead_end_edge(c: DeadEndEdge, rng: np.random.Generator) -> dict:
    if c.beyond >= c.corridor_length - 1.0:
        raise ConfigError(f"worldgen dead_end_edge: parameter 'beyond' = {c.beyond:g} must be below "
                          f"corridor_length - 1 = {c.corridor_length - 1:g}: the corridor's mouth must lie "
                          f"inside the network")
    s, t = _Spec(), DEFAULT_WALL_THICKNESS
    half_e = c.enclosure_width / 2
    side = 3.0 + rng.uniform(0.0, 1.0)                # the routes around the enclosure
    cy = half_e + side
    x0 = 4.0 + rng.uniform(0.0, 2.0)                  # the corridor's mouth
    x1 = x0 + c.corridor_length                       # its back wall = the enclosure's west wall
    xe = x1 + c.enclosure_depth
    w = c.corridor_width / 2
    s.wall(x0, cy - w, x1, cy - w)
    s.wall(x0, cy + w, x1, cy + w)
    s.wall(x1, cy - half_e, x1, cy + half_e)
    s.wall(x1, cy - half_e, xe, cy - half_e)
    s.wall(x1, cy + half_e, xe, cy + half_e)
    bounds = (0.0, 0.0, xe + 3.0 + rng.uniform(0.0, 1.0), 2 * cy)
    start = (2.0 + rng.uniform(0.0, 1.0), cy + rng.uniform(-0.5, 0.5), 0.0)
    goal = (x1 + c.enclosure_depth * rng.uniform(0.4, 0.7), cy + rng.uniform(-half_e + 1.0, half_e - 1.0))
    for _ in range(c.clutter):                       # outside corridor and enclosure, off start and goal
        for _try in range(20):
            x, y = rng.uniform(1.0, bounds[2] - 1.0), rng.uniform(1.0, bounds[3] - 1.0)
            size = rng.uniform(0.25, 0.6)
            in_corridor = x0 - 1.0 < x < x1 + 1.0 and abs(y - cy) < w + 1.0
            in_enclosure = x1 - 1.0 < x < xe + 1.0 and abs(y - cy) < half_e + 1.0
            if not (in_corridor or in_enclosure) and math.hypot(x - start[0], y - start[1]) > 2.0:
                if rng.random() < 0.5:
                    s.box(x, y, 2 * size, 1.5 * size, rng.uniform(0.0, math.pi))
                else:
                    s.cylinder(x, y, size / 2)
                break
    ap = (start[0] - 0.5, cy)
    back = x1 - t / 2                                  # the back wall's near face
    network = {**_network(ap, []), "range": _r(back - ap[0] - c.beyond)}
    zones = [_zone((x1 + c.enclosure_depth / 2, 2 * cy - side / 2), 1.5, 48.0)] if rng.random() < 0.5 else []
    return s.mapping(bounds, start, goal, network, {"ambient": 25.0, "optimal": 25.0, "zones": zones})


def _clutter(c: Clutter, rng: np.random.Generator) -> dict:
    if c.min_size > c.max_size:
        raise ConfigError(f"worldgen clutter: parameter 'min_size' = {c.min_size:g} exceeds max_size = "
                          f"{c.max_size:g}")
    s, L, W = _Spec(), c.length, c.width
    # the lane: a random walk across the field the obstacles keep off
    xs = np.linspace(0.0, L, max(3, int(L / 2.5)) + 1)
    ys = np.clip(W / 2 + np.cumsum(rng.uniform(-1.0, 1.0, len(xs))), 1.5, W - 1.5)
    lane = np.column_stack([xs, ys])
    keep = c.clearance + c.lane_margin
    band = (2.5, L - 2.5)
    area, covered = (band[1] - band[0]) * W, 0.0
    for _try in range(20000):
        if covered >= c.density * area:
            break
        size = rng.uniform(c.min_size, c.max_size)
        x, y = rng.uniform(*band), rng.uniform(0.0, W)
        is_box = rng.random() < 0.4
        reach = size * math.sqrt(2) if is_box else size
        if _distance_to_polyline(x, y, lane) < keep + reach:
            continue
        if is_box:
            s.box(x, y, 2 * size, 2 * size, rng.uniform(0.0, math.pi / 2))
            covered += 4 * size * size
        else:
            s.cylinder(x, y, size)
            covered += math.pi * size * size
    bounds = (0.0, 0.0, L, W)
    start = (1.2, float(np.interp(1.2, xs, ys)), 0.0)
    goal = (L - 1.2, float(np.interp(L - 1.2, xs, ys)))
    return s.mapping(bounds, start, goal, _network((L / 2, W / 2), _corners(bounds)),
                     {"ambient": 25.0, "optimal": 25.0, "zones": []})


def _distance_to_polyline(x: float, y: float, pts: np.ndarray) -> float:
    a, b = pts[:-1], pts[1:]
    ab = b - a
    t = np.clip(((x - a[:, 0]) * ab[:, 0] + (y - a[:, 1]) * ab[:, 1]) / (ab ** 2).sum(axis=1), 0.0, 1.0)
    return float(np.min(np.hypot(a[:, 0] + t * ab[:, 0] - x, a[:, 1] + t * ab[:, 1] - y)))


FAMILIES: dict[str, tuple[type, Callable[[Any, np.random.Generator], dict]]] = {
    "shelf_aisles": (ShelfAisles, _shelf_aisles),
    "room_grid": (RoomGrid, _room_grid),
    "dead_end_edge": (DeadEndEdge, _dead_end_edge),
    "clutter": (Clutter, _clutter),
}


# --- the path check and the entry points -------------------------------------------------------------

def padded_path(world: World, clearance: float = CLEARANCE, resolution: float = CHECK_RESOLUTION) -> Plan:
    """The global planner's path from start to goal on the world's true grid (outside the bounds
    blocked) through cells at least ``clearance`` from every obstacle; ``ok`` False with the reason if
    there is none or the start or goal is closer than that to an obstacle."""
    grid = true_grid(world, resolution, outside=OCCUPIED)
    # a square footprint of half side `clearance`: the planner blocks cells within its inscribed radius
    config = CostmapConfig(footprint_length=2 * clearance, footprint_width=2 * clearance, footprint_padding=0.0,
                           inflation_radius=max(clearance, CostmapConfig().inflation_radius))
    start, goal = world.start[:2], world.goal
    costmap = Costmap(grid, config, include=[start, goal])
    if int(costmap.cost_at(*start)) >= INSCRIBED:
        return Plan(False, f"start ({start[0]:g}, {start[1]:g}) is within {clearance:g} m of an obstacle")
    return GlobalPlanner(PlannerConfig(start_escape_radius=0.0, default_tolerance=0.0)).plan(costmap, start, goal)


@dataclass(frozen=True)
class Generated:
    """A generated world with what made it: the YAML mapping it is written as, and its checked path."""
    family: str
    seed: int
    params: dict
    attempt: int
    spec: dict
    world: World
    path_length: float


def _params(family: str, params: dict):
    if family not in FAMILIES:
        raise ConfigError(f"worldgen: unknown family '{family}'; known: {', '.join(FAMILIES)}")
    return from_mapping(FAMILIES[family][0], params, f"worldgen {family}")


def generated(family: str, seed: int, **params) -> Generated:
    """The world of (family, seed, params) with its YAML mapping; WorldError if no sub-seed within
    max_attempts gives a padded path, ConfigError for a bad family or parameter."""
    cfg = _params(family, params)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"worldgen {family}: seed must be an integer >= 0, got {seed!r}")
    seed = int(seed)
    build = FAMILIES[family][1]
    reason = ""
    for attempt in range(cfg.max_attempts):
        rng = np.random.default_rng([zlib.crc32(family.encode()), seed, attempt])
        spec = {"name": f"{family}_{seed}", **build(cfg, rng)}
        world = parse_world_dict(spec, f"<worldgen {family} seed {seed}>")
        plan = padded_path(world, cfg.clearance)
        if plan.ok:
            return Generated(family, seed, dataclasses.asdict(cfg), attempt, spec, world, _r(plan.length, 2))
        reason = plan.reason
    raise WorldError(f"worldgen {family} seed {seed}: no layout with a path for a {cfg.clearance:g} m clearance "
                     f"in {cfg.max_attempts} attempts (the last: {reason}); loosen the parameters or raise "
                     f"max_attempts")


def generate(family: str, seed: int, **params) -> World:
    """The World of (family, seed, params); see :func:`generated`."""
    return generated(family, seed, **params).world


def world_yaml(g: Generated) -> str:
    """The YAML world file of a generated world, with a header saying how it was made."""
    def flow(v) -> str:   # one line; a scalar as the one item of a list, without yaml's "..." document end
        text = yaml.safe_dump(v if isinstance(v, (list, dict)) else [v], default_flow_style=True,
                              sort_keys=False, width=10000).strip()
        return text if isinstance(v, (list, dict)) else text[1:-1]
    changed = {k: v for k, v in g.params.items() if v != getattr(FAMILIES[g.family][0](), k)}
    lines = [f"# {g.spec['name']}: generated by worldgen, family {g.family}, seed {g.seed} (sub-seed {g.attempt})",
             f"# parameters other than the defaults: {flow(changed) if changed else 'none'}",
             f"# start to goal: a {g.path_length:g} m path keeping {g.params['clearance']:g} m from obstacles"]
    for key, value in g.spec.items():
        if key in ("walls", "boxes", "cylinders"):
            lines.append(f"{key}:")
            lines += [f"  - {flow(item)}" for item in value]
        else:
            lines.append(f"{key}: {flow(value)}")
    return "\n".join(lines) + "\n"


def write_world(path: str | os.PathLike, g: Generated) -> str:
    """Writes the world file atomically; returns its path."""
    return os.fspath(write_text_atomic(path, world_yaml(g)))
