#!/usr/bin/env python3
"""The offloading effect through the ROS graph, in the dead-end world: 12 m scans (cloud link on)
against the robot's 1.2 m scans (link off), each a full navigation.launch under its own master at 2x.

Runs test/graph_bench/navigation_dead_end.test with rostest: the checks (the 1.2 m robot enters the dead
end and takes longer, the 12 m one stays out of it, with no retry) and the figures, which the checks
write to bench/results/dead_end_navigation.txt (time to goal, distance, corridor depth, collisions).
Exits with rostest's status. Not in `make test`: see the launch file for why.
Usage: python bench/dead_end_navigation.py
"""
import subprocess
import sys
import tempfile
from pathlib import Path

from _common import PKG, RESULTS

TEST = PKG / "test" / "graph_bench" / "navigation_dead_end.test"


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.run(["rostest", "--results-base-dir", tmp, str(TEST)], timeout=900)
    figures = RESULTS / "dead_end_navigation.txt"
    if figures.exists():
        print(figures.read_text(), end="")
    return proc.returncode


if __name__ == "__main__":
    sys.exit(main())
