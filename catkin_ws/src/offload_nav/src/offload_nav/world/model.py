"""The world model: static obstacles as 3D primitives, start, goal, network and temperature.

Loaded from YAML (:mod:`offload_nav.world.yaml_loader`) or Gazebo SDF (:mod:`offload_nav.world.sdf_loader`);
:func:`offload_nav.world.load_world` picks the loader by file extension. Everything is in the ``world`` frame, metres
and radians; quaternions are (x, y, z, w).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Union

from offload_nav.core.geometry import IDENTITY, Quat, Vec3, quat_to_matrix

Vec2 = tuple[float, float]
DEFAULT_OBSTACLE_HEIGHT = 1.0
"""Height of walls, boxes and cylinders given in 2D (YAML), in metres: above the lidar's plane."""
DEFAULT_WALL_THICKNESS = 0.1


class WorldError(ValueError):
    """A world file is unreadable or invalid; the message names the file and the field."""


@dataclass(frozen=True)
class Box:
    center: Vec3
    size: Vec3
    orientation: Quat = IDENTITY
    name: str = ""


@dataclass(frozen=True)
class Cylinder:
    """A cylinder whose axis is the local z axis."""
    center: Vec3
    radius: float
    length: float
    orientation: Quat = IDENTITY
    name: str = ""


@dataclass(frozen=True)
class Sphere:
    center: Vec3
    radius: float
    name: str = ""


Obstacle = Union[Box, Cylinder, Sphere]


@dataclass(frozen=True)
class NetworkSpec:
    """The wireless access point the cloud is reached through (thesis eq. 2.4).

    Channel parameters left as None take the cloud link's configured defaults.
    """
    access_point: Vec2
    range: float
    bandwidth: Optional[float] = None          # B, Hz
    tx_power: Optional[float] = None           # P, W
    path_loss_exponent: Optional[float] = None  # alpha
    interferers: Optional[float] = None        # N
    noise_power: Optional[float] = None        # sigma^2, W

    def distance(self, x: float, y: float) -> float:
        return math.hypot(x - self.access_point[0], y - self.access_point[1])

    def distance_to_edge(self, x: float, y: float) -> float:
        """Metres left before the link drops (negative outside the range)."""
        return self.range - self.distance(x, y)


@dataclass(frozen=True)
class TemperatureZone:
    center: Vec2
    radius: float
    celsius: float


@dataclass(frozen=True)
class TemperatureSpec:
    ambient: float = 25.0
    optimal: float = 25.0
    zones: tuple[TemperatureZone, ...] = ()

    def at(self, x: float, y: float) -> float:
        """Temperature at (x, y): inside a zone its value (the zone furthest from optimal wins
        where zones overlap), elsewhere ambient."""
        best = self.ambient
        for z in self.zones:
            if math.hypot(x - z.center[0], y - z.center[1]) <= z.radius:
                if abs(z.celsius - self.optimal) > abs(best - self.optimal) or best == self.ambient:
                    best = z.celsius
        return best


@dataclass(frozen=True)
class World:
    name: str
    bounds: tuple[float, float, float, float]   # xmin, ymin, xmax, ymax
    obstacles: tuple[Obstacle, ...]
    start: tuple[float, float, float]           # x, y, yaw
    goal: Vec2
    network: Optional[NetworkSpec] = None
    temperature: TemperatureSpec = field(default_factory=TemperatureSpec)
    source: str = ""                            # file it was loaded from


# --- Geometry helpers shared by the loaders (footprint checks, derived bounds) ---------------------

def _vertical_line_local(ob: Union[Box, Cylinder], x: float, y: float) -> tuple[Vec3, Vec3]:
    """The vertical line through (x, y) in the obstacle's frame: a point on it and its direction."""
    r = quat_to_matrix(ob.orientation)
    rel = (x - ob.center[0], y - ob.center[1], -ob.center[2])
    # R^T rel and R^T (0, 0, 1): columns of R dotted with the vectors.
    p = tuple(sum(r[i][j] * rel[i] for i in range(3)) for j in range(3))
    d = (r[2][0], r[2][1], r[2][2])
    return p, d


def _slab(p: float, d: float, half: float) -> tuple[float, float]:
    """Parameter interval where p + t*d lies in [-half, half] (empty interval as (1, 0))."""
    if abs(d) < 1e-12:
        return (-math.inf, math.inf) if abs(p) <= half else (1.0, 0.0)
    a, b = (-half - p) / d, (half - p) / d
    return (min(a, b), max(a, b))


def _radial(p: Vec3, d: Vec3, radius: float) -> tuple[float, float]:
    """Parameter interval where p + t*d lies within ``radius`` of the local z axis."""
    a = d[0] ** 2 + d[1] ** 2
    c = p[0] ** 2 + p[1] ** 2 - radius ** 2
    if a < 1e-12:
        return (-math.inf, math.inf) if c <= 0 else (1.0, 0.0)
    b = 2 * (p[0] * d[0] + p[1] * d[1])
    disc = b * b - 4 * a * c
    if disc < 0:
        return (1.0, 0.0)
    s = math.sqrt(disc)
    return ((-b - s) / (2 * a), (-b + s) / (2 * a))


def footprint_contains(ob: Obstacle, x: float, y: float) -> bool:
    """True if (x, y) lies in the obstacle's 2D footprint (its projection onto the ground plane).

    Exact for any 3D orientation: the vertical line through (x, y) is intersected with the solid.
    """
    if isinstance(ob, Sphere):
        return math.hypot(x - ob.center[0], y - ob.center[1]) <= ob.radius
    p, d = _vertical_line_local(ob, x, y)
    if isinstance(ob, Box):
        spans = [_slab(p[i], d[i], ob.size[i] / 2.0) for i in range(3)]
    else:
        spans = [_slab(p[2], d[2], ob.length / 2.0), _radial(p, d, ob.radius)]
    return max(s[0] for s in spans) <= min(s[1] for s in spans)


def obstacle_extent_2d(ob: Obstacle) -> tuple[float, float, float, float]:
    """Axis-aligned 2D bounding box (xmin, ymin, xmax, ymax) of the rotated obstacle."""
    cx, cy = ob.center[0], ob.center[1]
    if isinstance(ob, Sphere):
        ex = ey = ob.radius
    elif isinstance(ob, Box):
        r = quat_to_matrix(ob.orientation)
        ex, ey = (sum(abs(r[i][j]) * ob.size[j] / 2.0 for j in range(3)) for i in range(2))
    else:
        r = quat_to_matrix(ob.orientation)
        # Projection of a cylinder onto axis i: the axis part plus the disc part.
        ex, ey = (abs(r[i][2]) * ob.length / 2.0 + ob.radius * math.sqrt(max(0.0, 1 - r[i][2] ** 2))
                  for i in range(2))
    return (cx - ex, cy - ey, cx + ex, cy + ey)
