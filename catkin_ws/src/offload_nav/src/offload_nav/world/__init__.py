"""The world model (:mod:`offload_nav.world.model`) and its loaders (YAML, Gazebo SDF).

:func:`load_world` picks the loader by file extension; the model imports no loader, so nothing here
imports in a circle.
"""
from __future__ import annotations

import os

from offload_nav.world.model import World, WorldError


def load_world(path: str | os.PathLike, **overrides) -> World:
    """Loads a ``.yaml``/``.yml`` or ``.sdf``/``.world`` file. ``overrides`` (start, goal, network,
    temperature, bounds) replace the file's or sidecar's values, e.g. from launch args."""
    from offload_nav.world.sdf_loader import load_world_sdf
    from offload_nav.world.yaml_loader import load_world_yaml
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext in (".yaml", ".yml"):
        return load_world_yaml(path, **overrides)
    if ext in (".sdf", ".world"):
        return load_world_sdf(path, **overrides)
    raise WorldError(f"{path}: unknown world file type '{ext}' (expected .yaml, .yml, .sdf or .world)")
