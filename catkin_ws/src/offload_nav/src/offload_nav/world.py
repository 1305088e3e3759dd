"""The world model: static obstacles as 3D primitives, start, goal, network and temperature.

Loaded from YAML (:mod:`offload_nav.world_yaml`) or Gazebo SDF (:mod:`offload_nav.world_sdf`);
:func:`load_world` picks the loader by file extension. Everything is in the ``world`` frame, metres
and radians; quaternions are (x, y, z, w).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Optional, Union

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

IDENTITY: Quat = (0.0, 0.0, 0.0, 1.0)
DEFAULT_OBSTACLE_HEIGHT = 1.0
"""Height of walls, boxes and cylinders given in 2D (YAML), in metres: above the lidar's plane."""
DEFAULT_WALL_THICKNESS = 0.1


class WorldError(ValueError):
    """A world file is unreadable or invalid; the message names the file and the field."""


def yaw_quat(yaw: float) -> Quat:
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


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


def load_world(path: str | os.PathLike, **overrides) -> World:
    """Loads a ``.yaml``/``.yml`` or ``.sdf``/``.world`` file. ``overrides`` (start, goal, network,
    temperature, bounds) replace the file's or sidecar's values, e.g. from launch args."""
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext in (".yaml", ".yml"):
        from .world_yaml import load_world_yaml
        return load_world_yaml(path, **overrides)
    if ext in (".sdf", ".world"):
        from .world_sdf import load_world_sdf
        return load_world_sdf(path, **overrides)
    raise WorldError(f"{path}: unknown world file type '{ext}' (expected .yaml, .yml, .sdf or .world)")
