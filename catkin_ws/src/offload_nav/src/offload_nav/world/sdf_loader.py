"""Loads a :class:`~offload_nav.world.model.World` from a Gazebo SDF world.

Only static obstacles made of box, cylinder and sphere collisions are understood; poses of model,
link and collision are composed in 3D. Ground planes, ``model://ground_plane`` and ``model://sun``
includes, lights, physics, scene and gui elements are skipped. Everything else that would put an
obstacle into the world we cannot model (meshes, other includes, non-static models) is an error,
rather than silently dropped, so the simulated world never lacks an obstacle Gazebo has.

Start, goal, network, temperature and (optionally) bounds come from a sidecar YAML file (``foo.sdf``
-> ``foo.yaml``, same keys as the YAML world format minus the geometry) or from overrides.
"""
from __future__ import annotations

import math
import os
from typing import Any, Optional, Sequence
from xml.etree.ElementTree import Element, ParseError

import defusedxml
import defusedxml.ElementTree as DET

from offload_nav.core.geometry import Pose3, compose_3d, rpy_to_quat
from offload_nav.world.model import (IDENTITY, Box, Cylinder, Obstacle, Sphere, World, WorldError,
                                     obstacle_extent_2d)
from offload_nav.world.yaml_loader import (GEOMETRY_KEYS, MAX_MAGNITUDE, META_KEYS, Meta, check_keys,
                                           check_overrides, check_placement, load_yaml_mapping, parse_meta,
                                           read_limited, require)

BOUNDS_PADDING = 0.5
"""Metres added around the obstacles when the bounds are derived from them."""

SKIPPED_INCLUDES = ("model://ground_plane", "model://sun")

Pose = Pose3
IDENTITY_POSE: Pose = ((0.0, 0.0, 0.0), IDENTITY)


# --- XML helpers -----------------------------------------------------------------------------------

class _Ctx:
    """Error context: the file and the model/link/collision being read."""

    def __init__(self, path: str, where: str = ""):
        self.path, self.where = path, where

    def sub(self, kind: str, elem: Element) -> "_Ctx":
        part = f"{kind} '{elem.get('name', '?')}'"
        return _Ctx(self.path, f"{self.where}, {part}" if self.where else part)

    def fail(self, msg: str) -> WorldError:
        return WorldError(f"{self.path}: {self.where + ': ' if self.where else ''}{msg}")


def _floats(ctx: _Ctx, text: Optional[str], what: str, count: int) -> list[float]:
    parts = (text or "").split()
    if len(parts) != count:
        raise ctx.fail(f"<{what}> needs {count} numbers, got {len(parts)}: {text!r}")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ctx.fail(f"<{what}> has a non-number: {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise ctx.fail(f"<{what}> must be finite: {text!r}")
    if any(abs(v) > MAX_MAGNITUDE for v in values):
        raise ctx.fail(f"<{what}> is out of range (|value| > {MAX_MAGNITUDE:g}): {text!r}")
    return values


def _positive(ctx: _Ctx, elem: Element, tag: str, count: int = 1) -> list[float]:
    child = elem.find(tag)
    if child is None:
        raise ctx.fail(f"<{elem.tag}> lacks <{tag}>")
    values = _floats(ctx, child.text, f"{elem.tag}/{tag}", count)
    if any(v <= 0 for v in values):
        raise ctx.fail(f"<{elem.tag}/{tag}> must be > 0: {child.text!r}")
    return values


def _pose(ctx: _Ctx, elem: Element) -> Pose:
    """The element's own <pose> (identity if absent), relative to its parent."""
    pose = elem.find("pose")
    if pose is None:
        return IDENTITY_POSE
    for attr in ("relative_to", "frame"):
        if pose.get(attr):   # named frames would need SDF's whole frame graph
            raise ctx.fail(f"<pose {attr}='{pose.get(attr)}'> is not supported")
    if pose.get("rotation_format", "euler_rpy") == "quat_xyzw":
        v = _floats(ctx, pose.text, "pose", 7)
        n = math.sqrt(sum(c * c for c in v[3:]))
        if n < 1e-9:
            raise ctx.fail(f"<pose> quaternion has zero length: {pose.text!r}")
        return ((v[0], v[1], v[2]), (v[3] / n, v[4] / n, v[5] / n, v[6] / n))
    v = _floats(ctx, pose.text, "pose", 6)
    if pose.get("degrees", "false").strip().lower() in ("true", "1"):
        v[3:] = [math.radians(a) for a in v[3:]]
    return ((v[0], v[1], v[2]), rpy_to_quat(*v[3:]))


def _is_true(elem: Optional[Element]) -> bool:
    return elem is not None and (elem.text or "").strip().lower() in ("true", "1")


# --- Models ----------------------------------------------------------------------------------------

def _geometry(ctx: _Ctx, collision: Element, pose: Pose, name: str) -> Optional[Obstacle]:
    """The collision's primitive at ``pose`` (world frame), or None for a ground plane."""
    geometry = collision.find("geometry")
    shapes = [] if geometry is None else list(geometry)
    if len(shapes) != 1:
        raise ctx.fail(f"<geometry> must hold exactly one shape, got {len(shapes)}")
    shape = shapes[0]
    center, q = pose
    if shape.tag == "plane":
        return None
    if shape.tag == "box":
        return Box(center, tuple(_positive(ctx, shape, "size", 3)), q, name=name)
    if shape.tag == "cylinder":
        (r,), (length,) = _positive(ctx, shape, "radius"), _positive(ctx, shape, "length")
        return Cylinder(center, r, length, q, name=name)
    if shape.tag == "sphere":
        return Sphere(center, _positive(ctx, shape, "radius")[0], name=name)
    raise ctx.fail(f"unsupported geometry <{shape.tag}> (only box, cylinder, sphere and plane "
                   f"can be simulated)")


def _model(ctx: _Ctx, model: Element) -> list[Obstacle]:
    name = model.get("name", "?")
    if not _is_true(model.find("static")):
        raise ctx.fail("not static; only <static>true</static> models are supported "
                       "(moving obstacles cannot be simulated)")
    for tag in ("model", "include"):
        if model.find(tag) is not None:
            raise ctx.fail(f"nested <{tag}> inside a model is not supported")
    model_pose = _pose(ctx, model)
    obstacles = []
    for link in model.findall("link"):
        lctx = ctx.sub("link", link)
        link_pose = compose_3d(model_pose, _pose(lctx, link))
        for collision in link.findall("collision"):
            cctx = lctx.sub("collision", collision)
            pose = compose_3d(link_pose, _pose(cctx, collision))
            full = f"{name}::{link.get('name', '?')}::{collision.get('name', '?')}"
            ob = _geometry(cctx, collision, pose, full)
            if ob is not None:
                obstacles.append(ob)
    return obstacles


def _include(ctx: _Ctx, include: Element) -> None:
    uri = (include.findtext("uri") or "").strip().rstrip("/")
    if uri not in SKIPPED_INCLUDES:
        raise ctx.fail(f"<include> of '{uri}' cannot be resolved here (only "
                       f"{' and '.join(SKIPPED_INCLUDES)} are skipped); inline the model instead")


def parse_sdf(data: bytes | str, path: str) -> tuple[str, list[Obstacle]]:
    """The world's name attribute and its obstacles, from SDF text; ``path`` names errors."""
    try:
        # forbid_dtd refuses any DTD, and with it every entity-expansion attack.
        root = DET.fromstring(data, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    except defusedxml.DefusedXmlException as exc:
        raise WorldError(f"{path}: refused unsafe XML ({type(exc).__name__}): {exc}") from exc
    except (ParseError, ValueError, UnicodeError) as exc:
        raise WorldError(f"{path}: not valid XML: {exc}") from exc
    if root.tag != "sdf":
        raise WorldError(f"{path}: expected an <sdf> root element, got <{root.tag}>")
    worlds = root.findall("world")
    if len(worlds) != 1:
        raise WorldError(f"{path}: expected exactly one <world> in <sdf>, got {len(worlds)}")
    world, ctx = worlds[0], _Ctx(path)
    obstacles: list[Obstacle] = []
    for elem in world:
        if elem.tag == "model":
            obstacles += _model(ctx.sub("model", elem), elem)
        elif elem.tag == "include":
            _include(ctx, elem)
    return world.get("name", ""), obstacles


# --- Entry point -----------------------------------------------------------------------------------

def derived_bounds(obstacles: Sequence[Obstacle], points: Sequence[Sequence[float]],
                   padding: float = BOUNDS_PADDING) -> tuple[float, float, float, float]:
    """The 2D bounding box of the obstacles' rotated extents and the given points, padded."""
    boxes = [obstacle_extent_2d(ob) for ob in obstacles] + [(p[0], p[1], p[0], p[1]) for p in points]
    return (min(b[0] for b in boxes) - padding, min(b[1] for b in boxes) - padding,
            max(b[2] for b in boxes) + padding, max(b[3] for b in boxes) + padding)


def _sidecar_meta(path: str, sidecar: Optional[str], overrides: dict) -> tuple[Meta, str]:
    """Metadata from the sidecar (explicit, else ``<stem>.yaml`` if present) and overrides; also
    returns the sidecar path used (or a description of where it was looked for)."""
    if sidecar is None:
        default = os.path.splitext(path)[0] + ".yaml"
        sidecar = default if os.path.isfile(default) else None
        if sidecar is None:
            return parse_meta({}, path, overrides), f"a sidecar {default}"
    data = load_yaml_mapping(sidecar)
    geometry = [k for k in GEOMETRY_KEYS if k in data]
    if geometry:
        raise WorldError(f"{sidecar}: field '{geometry[0]}': geometry is not allowed in an SDF "
                         f"sidecar (put obstacles into {path})")
    check_keys(data, sidecar, META_KEYS)
    return parse_meta(data, sidecar, overrides, world_path=path), f"the sidecar {sidecar}"


def load_world_sdf(path: str | os.PathLike, sidecar: str | os.PathLike | None = None,
                   **overrides: Any) -> World:
    """Loads an SDF world. ``sidecar`` names the YAML with start/goal/network/temperature/bounds
    (default: the SDF's stem + ``.yaml`` if it exists); ``overrides`` (start, goal, network,
    temperature, bounds) replace its values."""
    path = os.fspath(path)
    check_overrides(overrides)
    name, obstacles = parse_sdf(read_limited(path), path)
    meta, where = _sidecar_meta(path, None if sidecar is None else os.fspath(sidecar), overrides)
    start = require(path, meta, "start", f" (give it in {where} or as the override start=...)")
    goal = require(path, meta, "goal", f" (give it in {where} or as the override goal=...)")
    bounds = meta.bounds or derived_bounds(obstacles, [start, goal])
    check_placement(path, meta, bounds, obstacles)
    name = meta.name or name or os.path.splitext(os.path.basename(path))[0]
    return World(name=name, bounds=bounds, obstacles=tuple(obstacles), start=start, goal=goal,
                 network=meta.network, temperature=meta.temperature, source=path)
