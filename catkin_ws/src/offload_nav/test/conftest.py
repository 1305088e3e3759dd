"""Makes the ROS-free core importable without a catkin build (the devel space, when sourced, wins)."""
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
try:
    import offload_nav  # noqa: F401  (the devel-space package, when the workspace is sourced)
except ImportError:
    sys.path.insert(0, str(SRC))

