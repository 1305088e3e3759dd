"""Makes the ROS-free core importable without a catkin build (the devel space, when sourced, wins), and
marks the tests that start ROS graphs, masters or rviz as ``serial``: `make test` runs the other tests two
at a time (pytest-xdist) and these alone afterwards, since their nodes run on sim time against the wall
clock and must not share the cores."""
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
try:
    import offload_nav  # noqa: F401  (the devel-space package, when the workspace is sourced)
except ImportError:
    sys.path.insert(0, str(SRC))



SERIAL_FILES = {"test_graph.py", "test_install_space.py", "test_rviz_screen.py", "test_two_hosts.py",
                "test_node_startup.py"}


def pytest_collection_modifyitems(config, items):
    import pytest
    for item in items:
        if item.path.name in SERIAL_FILES:
            item.add_marker(pytest.mark.serial)
