"""Where the package's data (worlds, urdf, config, the real SLAM logs) lives, in the source tree or an
install space."""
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


DATASETS_ENV = "OFFLOAD_NAV_DATASETS"


def slam_datasets() -> Path:
    """The folder of the real 2D SLAM logs (``aces/``, ``fr079/`` with their ``.relations``):
    ``$OFFLOAD_NAV_DATASETS`` when set, else the package's ``data/slam``. FileNotFoundError naming where
    it looked when ``aces/aces.clf.bz2`` is not there."""
    env = os.environ.get(DATASETS_ENV)
    path = Path(env) if env else package_dir() / "data" / "slam"
    if not (path / "aces" / "aces.clf.bz2").is_file():
        how = f"${DATASETS_ENV}={env}" if env else str(path)
        raise FileNotFoundError(f"no SLAM datasets at {how}: expected aces/aces.clf.bz2 there; set "
                                f"{DATASETS_ENV} to the folder holding aces/ and fr079/")
    return path


def ros_home() -> Path:
    """ROS's folder for node output: ``$ROS_HOME`` when set (and not empty), else ``~/.ros``."""
    env = os.environ.get("ROS_HOME")
    return Path(env).expanduser() if env else Path.home() / ".ros"


def under_ros_home(path: str | os.PathLike) -> Path:
    """``path`` with ``~`` expanded; a relative one under :func:`ros_home` (where roslaunch starts nodes,
    so a node started by rosrun from elsewhere writes to the same place)."""
    p = Path(path).expanduser()
    return p if p.is_absolute() else ros_home() / p
