"""Loads a :class:`~offload_nav.world.model.World` from the 2D YAML world format.

::

    name: dead_end
    bounds: [xmin, ymin, xmax, ymax]          # boundary walls are added around it
    walls: [[x1, y1, x2, y2, thickness?], ...]
    boxes: [[cx, cy, size_x, size_y, yaw?], ...]
    cylinders: [[cx, cy, radius], ...]
    start: [x, y, yaw?]
    goal: [x, y]
    network: {access_point: [x, y], range: 15.0, bandwidth: ..., ...}   # optional
    temperature: {ambient: 25.0, optimal: 25.0, zones: [{center: [x, y], radius: 2.0, celsius: 45.0}]}

Every problem raises :class:`~offload_nav.world.model.WorldError` whose message starts with the file path
and names the offending field. The metadata part (name, bounds, start, goal, network, temperature)
is shared with the SDF loader's sidecar files.
"""
from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from typing import Any, Mapping, Optional, Sequence

import yaml

from offload_nav.core.geometry import yaw_to_quat
from offload_nav.world.model import (DEFAULT_OBSTACLE_HEIGHT, DEFAULT_WALL_THICKNESS, Box, Cylinder,
                                      NetworkSpec, Obstacle, TemperatureSpec, TemperatureZone, World,
                                      WorldError, footprint_contains)

MAX_FILE_BYTES = 5 * 1024 * 1024
"""World files (YAML and SDF) larger than this are refused before parsing."""

META_KEYS = ("name", "bounds", "start", "goal", "network", "temperature")
GEOMETRY_KEYS = ("walls", "boxes", "cylinders")
OVERRIDE_KEYS = ("start", "goal", "network", "temperature", "bounds")
ABSOLUTE_ZERO = -273.15
MAX_MAGNITUDE = 1e9
"""Largest accepted |number|: keeps derived geometry (lengths, extents) finite. Channel parameters
such as a bandwidth in Hz are the largest legitimate values."""

_MISSING = object()
# Optional channel parameters of the network section and whether 0 is allowed.
_CHANNEL_PARAMS = {"bandwidth": False, "tx_power": False, "path_loss_exponent": False,
                   "interferers": True, "noise_power": False}


# --- Reading files ---------------------------------------------------------------------------------

def read_limited(path: str) -> bytes:
    """The file's bytes; missing, unreadable or oversized (> MAX_FILE_BYTES) files raise WorldError."""
    try:
        size = os.stat(path).st_size
        if size > MAX_FILE_BYTES:
            raise WorldError(f"{path}: file is too large ({size} bytes; the limit is "
                             f"{MAX_FILE_BYTES} bytes)")
        with open(path, "rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)   # the file may grow between stat and read
    except OSError as exc:
        raise WorldError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    if len(data) > MAX_FILE_BYTES:
        raise WorldError(f"{path}: file is too large (the limit is {MAX_FILE_BYTES} bytes)")
    return data


def load_yaml_mapping(path: str) -> dict:
    """Reads a YAML file with ``yaml.safe_load``; its top level must be a mapping."""
    raw = read_limited(path)
    try:
        data = yaml.safe_load(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise WorldError(f"{path}: not UTF-8 text: {exc}") from exc
    except yaml.YAMLError as exc:
        raise WorldError(f"{path}: not valid YAML: {exc}") from exc
    except RecursionError as exc:   # absurdly deep nesting
        raise WorldError(f"{path}: not valid YAML: nested too deeply") from exc
    if not isinstance(data, dict):
        raise WorldError(f"{path}: expected a mapping of world fields at the top level, "
                         f"got {_kind(data)}")
    return data


# --- Field validation ------------------------------------------------------------------------------

def _kind(value: Any) -> str:
    return "nothing" if value is None else type(value).__name__


class _Reader:
    """Validates raw values; every error is prefixed with the source and the field name."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, field: str, msg: str, label: str = "") -> WorldError:
        label = f" ({label})" if label else ""
        return WorldError(f"{self.source}: field '{field}'{label}: {msg}")

    def number(self, value: Any, field: str, label: str = "", *, positive: bool = False,
               non_negative: bool = False) -> float:
        # bool is a subclass of int, but `true` as a coordinate is always a mistake.
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(field, f"expected a number, got {_kind(value)} {value!r}", label)
        try:
            x = float(value)
        except OverflowError:
            raise self.fail(field, f"out of range: {value!r}", label) from None
        if not math.isfinite(x):
            raise self.fail(field, f"must be finite, got {x!r}", label)
        if abs(x) > MAX_MAGNITUDE:
            raise self.fail(field, f"out of range (|value| > {MAX_MAGNITUDE:g}): {x!r}", label)
        if positive and x <= 0:
            raise self.fail(field, f"must be > 0, got {x!r}", label)
        if non_negative and x < 0:
            raise self.fail(field, f"must be >= 0, got {x!r}", label)
        return x

    def numbers(self, value: Any, field: str, counts: Sequence[int],
                labels: Sequence[str] = ()) -> list[float]:
        """A list of ``counts`` numbers (one of the allowed lengths)."""
        want = " or ".join(str(c) for c in counts)
        if not isinstance(value, (list, tuple)):
            raise self.fail(field, f"expected a list of {want} numbers, got {_kind(value)}")
        if len(value) not in counts:
            raise self.fail(field, f"expected {want} numbers, got {len(value)}")
        return [self.number(v, f"{field}[{i}]", labels[i] if i < len(labels) else "")
                for i, v in enumerate(value)]

    def items(self, value: Any, field: str) -> list:
        """An optional list (absent or null means empty)."""
        if value is _MISSING or value is None:
            return []
        if not isinstance(value, (list, tuple)):
            raise self.fail(field, f"expected a list, got {_kind(value)}")
        return list(value)

    def mapping(self, value: Any, field: str, allowed: Sequence[str]) -> Mapping:
        if not isinstance(value, Mapping):
            raise self.fail(field, f"expected a mapping, got {_kind(value)}")
        unknown = sorted(repr(k) if not isinstance(k, str) else k for k in value
                         if k not in allowed)
        if unknown:
            raise self.fail(field, f"unknown key(s) {', '.join(unknown)}; known: "
                                   f"{', '.join(allowed)}")
        return value


# --- Metadata: name, bounds, start, goal, network, temperature -------------------------------------

@dataclass
class Meta:
    """The non-geometry part of a world; None where neither the file nor an override gave it."""
    name: Optional[str] = None
    bounds: Optional[tuple[float, float, float, float]] = None
    start: Optional[tuple[float, float, float]] = None
    goal: Optional[tuple[float, float]] = None
    network: Optional[NetworkSpec] = None
    temperature: TemperatureSpec = dataclasses.field(default_factory=TemperatureSpec)
    origins: dict = dataclasses.field(default_factory=dict)
    """Where each given field came from, for later errors: "override" or "from <sidecar>"."""


def check_keys(data: Mapping, path: str, allowed: Sequence[str]) -> None:
    unknown = sorted(repr(k) if not isinstance(k, str) else k for k in data if k not in allowed)
    if unknown:
        raise WorldError(f"{path}: unknown top-level key(s) {', '.join(unknown)}; known: "
                         f"{', '.join(allowed)}")


def check_overrides(overrides: Mapping) -> None:
    unknown = sorted(k for k in overrides if k not in OVERRIDE_KEYS)
    if unknown:
        raise TypeError(f"unknown world override(s) {unknown}; known: {list(OVERRIDE_KEYS)}")


def _as_raw(value: Any) -> Any:
    """Turns NetworkSpec/TemperatureSpec overrides back into file form so they are validated the
    same way as the file's values."""
    if isinstance(value, (NetworkSpec, TemperatureSpec)):
        return dataclasses.asdict(value)
    return value


def parse_meta(data: Mapping, path: str, overrides: Mapping, world_path: str = "") -> Meta:
    """Reads the metadata keys from ``data`` (read from ``path``); ``overrides`` replace them (None
    values are ignored except ``network=None``, which removes the network). ``world_path`` is the
    world file when ``path`` is its sidecar; errors in overrides are reported against it."""
    check_overrides(overrides)
    world_path = world_path or path
    meta = Meta()
    for key in META_KEYS:
        if key in overrides and (overrides[key] is not None or key == "network"):
            value, rd = _as_raw(overrides[key]), _Reader(f"{world_path} (override)")
            meta.origins[key] = "override"
        else:
            value, rd = data.get(key, _MISSING), _Reader(path)
            if path != world_path:
                meta.origins[key] = f"from {path}"
        if value is not _MISSING:
            setattr(meta, key, _META_PARSERS[key](rd, value))
    return meta


def _parse_name(rd: _Reader, value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        raise rd.fail("name", f"expected a non-empty string, got {_kind(value)}")
    return value


def _parse_bounds(rd: _Reader, value: Any) -> tuple[float, float, float, float]:
    xmin, ymin, xmax, ymax = rd.numbers(value, "bounds", (4,), ("xmin", "ymin", "xmax", "ymax"))
    if not (xmin < xmax and ymin < ymax):
        raise rd.fail("bounds", f"need xmin < xmax and ymin < ymax, got {[xmin, ymin, xmax, ymax]}")
    return (xmin, ymin, xmax, ymax)


def _parse_start(rd: _Reader, value: Any) -> tuple[float, float, float]:
    v = rd.numbers(value, "start", (2, 3), ("x", "y", "yaw"))
    return (v[0], v[1], v[2] if len(v) == 3 else 0.0)


def _parse_goal(rd: _Reader, value: Any) -> tuple[float, float]:
    x, y = rd.numbers(value, "goal", (2,), ("x", "y"))
    return (x, y)


def _parse_network(rd: _Reader, value: Any) -> Optional[NetworkSpec]:
    if value is None:
        return None
    m = rd.mapping(value, "network", ("access_point", "range", *_CHANNEL_PARAMS))
    for key in ("access_point", "range"):
        if key not in m:
            raise rd.fail(f"network.{key}", "missing")
    ap = rd.numbers(m["access_point"], "network.access_point", (2,), ("x", "y"))
    channel = {k: rd.number(m[k], f"network.{k}", positive=not zero_ok, non_negative=zero_ok)
               for k, zero_ok in _CHANNEL_PARAMS.items() if m.get(k) is not None}
    return NetworkSpec(access_point=(ap[0], ap[1]),
                       range=rd.number(m["range"], "network.range", positive=True), **channel)


def _parse_celsius(rd: _Reader, value: Any, field: str) -> float:
    c = rd.number(value, field)
    if c < ABSOLUTE_ZERO:
        raise rd.fail(field, f"below absolute zero: {c!r}")
    return c


def _parse_temperature(rd: _Reader, value: Any) -> TemperatureSpec:
    if value is None:
        return TemperatureSpec()
    m = rd.mapping(value, "temperature", ("ambient", "optimal", "zones"))
    default = TemperatureSpec()
    zones = tuple(_parse_zone(rd, z, f"temperature.zones[{i}]")
                  for i, z in enumerate(rd.items(m.get("zones"), "temperature.zones")))
    return TemperatureSpec(
        ambient=_parse_celsius(rd, m.get("ambient", default.ambient), "temperature.ambient"),
        optimal=_parse_celsius(rd, m.get("optimal", default.optimal), "temperature.optimal"),
        zones=zones)


def _parse_zone(rd: _Reader, value: Any, field: str) -> TemperatureZone:
    m = rd.mapping(value, field, ("center", "radius", "celsius"))
    for key in ("center", "radius", "celsius"):
        if key not in m:
            raise rd.fail(f"{field}.{key}", "missing")
    c = rd.numbers(m["center"], f"{field}.center", (2,), ("x", "y"))
    return TemperatureZone(center=(c[0], c[1]),
                           radius=rd.number(m["radius"], f"{field}.radius", positive=True),
                           celsius=_parse_celsius(rd, m["celsius"], f"{field}.celsius"))


_META_PARSERS = {"name": _parse_name, "bounds": _parse_bounds, "start": _parse_start,
                 "goal": _parse_goal, "network": _parse_network,
                 "temperature": _parse_temperature}


def check_placement(path: str, meta: Meta, bounds: tuple[float, float, float, float],
                    obstacles: Sequence[Obstacle]) -> None:
    """Start and goal must lie strictly inside the bounds and outside every obstacle footprint."""
    rd = _Reader(path)
    xmin, ymin, xmax, ymax = bounds
    for field, (x, y) in (("start", meta.start[:2]), ("goal", meta.goal[:2])):
        label = meta.origins.get(field, "")
        if not (xmin < x < xmax and ymin < y < ymax):
            raise rd.fail(field, f"({x:g}, {y:g}) lies outside the bounds {list(bounds)}", label)
        for ob in obstacles:
            if footprint_contains(ob, x, y):
                raise rd.fail(field, f"({x:g}, {y:g}) lies inside obstacle '{ob.name}'", label)


# --- Geometry --------------------------------------------------------------------------------------

def wall_box(x1: float, y1: float, x2: float, y2: float, thickness: float, name: str) -> Box:
    """A wall segment as a box; it is lengthened by its thickness so that joined walls close their
    corners."""
    length = math.hypot(x2 - x1, y2 - y1)
    h = DEFAULT_OBSTACLE_HEIGHT
    return Box(center=((x1 + x2) / 2.0, (y1 + y2) / 2.0, h / 2.0),
               size=(length + thickness, thickness, h),
               orientation=yaw_to_quat(math.atan2(y2 - y1, x2 - x1)), name=name)


def boundary_walls(bounds: tuple[float, float, float, float],
                   thickness: float = DEFAULT_WALL_THICKNESS) -> list[Box]:
    """Four walls whose inner faces lie on the bounds, overlapping at the corners."""
    xmin, ymin, xmax, ymax = bounds
    h, t = DEFAULT_OBSTACLE_HEIGHT, thickness
    cx, cy = (xmin + xmax) / 2.0, (ymin + ymax) / 2.0
    w, d = xmax - xmin + 2 * t, ymax - ymin + 2 * t
    return [Box((cx, ymax + t / 2, h / 2), (w, t, h), name="boundary_north"),
            Box((cx, ymin - t / 2, h / 2), (w, t, h), name="boundary_south"),
            Box((xmax + t / 2, cy, h / 2), (t, d, h), name="boundary_east"),
            Box((xmin - t / 2, cy, h / 2), (t, d, h), name="boundary_west")]


def _parse_walls(rd: _Reader, value: Any) -> list[Box]:
    walls = []
    for i, item in enumerate(rd.items(value, "walls")):
        field = f"walls[{i}]"
        v = rd.numbers(item, field, (4, 5), ("x1", "y1", "x2", "y2", "thickness"))
        thickness = DEFAULT_WALL_THICKNESS
        if len(v) == 5:
            thickness = rd.number(v[4], f"{field}[4]", "thickness", positive=True)
        if math.hypot(v[2] - v[0], v[3] - v[1]) < 1e-9:
            raise rd.fail(field, "zero-length wall (both end points are equal)")
        walls.append(wall_box(v[0], v[1], v[2], v[3], thickness, field))
    return walls


def _parse_boxes(rd: _Reader, value: Any) -> list[Box]:
    boxes, h = [], DEFAULT_OBSTACLE_HEIGHT
    for i, item in enumerate(rd.items(value, "boxes")):
        field = f"boxes[{i}]"
        v = rd.numbers(item, field, (4, 5), ("cx", "cy", "size_x", "size_y", "yaw"))
        sx = rd.number(v[2], f"{field}[2]", "size_x", positive=True)
        sy = rd.number(v[3], f"{field}[3]", "size_y", positive=True)
        yaw = v[4] if len(v) == 5 else 0.0
        boxes.append(Box((v[0], v[1], h / 2), (sx, sy, h), yaw_to_quat(yaw), name=field))
    return boxes


def _parse_cylinders(rd: _Reader, value: Any) -> list[Cylinder]:
    cylinders, h = [], DEFAULT_OBSTACLE_HEIGHT
    for i, item in enumerate(rd.items(value, "cylinders")):
        field = f"cylinders[{i}]"
        v = rd.numbers(item, field, (3,), ("cx", "cy", "radius"))
        r = rd.number(v[2], f"{field}[2]", "radius", positive=True)
        cylinders.append(Cylinder((v[0], v[1], h / 2), r, h, name=field))
    return cylinders


# --- Entry points ----------------------------------------------------------------------------------

def require(path: str, meta: Meta, key: str, hint: str = "") -> Any:
    value = getattr(meta, key)
    if value is None:
        raise WorldError(f"{path}: field '{key}': missing{hint}")
    return value


def parse_world_dict(data: Any, path: str, **overrides) -> World:
    """Builds a World from already-parsed YAML ``data``; ``path`` is used in error messages."""
    path = os.fspath(path)
    if not isinstance(data, dict):
        raise WorldError(f"{path}: expected a mapping of world fields at the top level, "
                         f"got {_kind(data)}")
    check_keys(data, path, META_KEYS + GEOMETRY_KEYS)
    meta = parse_meta(data, path, overrides)
    bounds = require(path, meta, "bounds")
    start, goal = require(path, meta, "start"), require(path, meta, "goal")
    rd = _Reader(path)
    obstacles = (_parse_walls(rd, data.get("walls")) + _parse_boxes(rd, data.get("boxes"))
                 + _parse_cylinders(rd, data.get("cylinders")) + boundary_walls(bounds))
    check_placement(path, meta, bounds, obstacles)
    name = meta.name or os.path.splitext(os.path.basename(path))[0]
    return World(name=name, bounds=bounds, obstacles=tuple(obstacles), start=start, goal=goal,
                 network=meta.network, temperature=meta.temperature, source=path)


def load_world_yaml(path: str | os.PathLike, **overrides) -> World:
    """Loads a YAML world. ``overrides`` (start=(x, y, yaw), goal=(x, y), network=NetworkSpec|None,
    temperature=TemperatureSpec, bounds=(xmin, ymin, xmax, ymax)) replace the file's values and are
    validated the same way."""
    path = os.fspath(path)
    check_overrides(overrides)
    return parse_world_dict(load_yaml_mapping(path), path, **overrides)
