"""Where the package's data (worlds, urdf, config) lives, in the source tree or an install space."""
from __future__ import annotations

import os
from pathlib import Path


def package_dir() -> Path:
    """The offload_nav package directory (the one holding package.xml)."""
    here = Path(__file__).resolve().parents[3]     # src/offload_nav/core/paths.py
    if (here / "package.xml").is_file():
        return here
    try:  # installed: share/offload_nav, found through ROS_PACKAGE_PATH
        import rospkg
        return Path(rospkg.RosPack().get_path("offload_nav"))
    except Exception as exc:  # noqa: BLE001 - any failure means "not found"
        raise FileNotFoundError("cannot locate the offload_nav package directory") from exc


def resolve(path: str | os.PathLike, subdir: str = "") -> Path:
    """An absolute path as is; a relative one that exists from the cwd; else relative to the package
    (``subdir`` first, so ``resolve("dead_end.yaml", "worlds")`` finds a shipped world)."""
    p = Path(path)
    if p.is_absolute() or p.exists():
        return p
    pkg = package_dir()
    for candidate in (pkg / subdir / p, pkg / p):
        if candidate.exists():
            return candidate
    return pkg / subdir / p if subdir else pkg / p
