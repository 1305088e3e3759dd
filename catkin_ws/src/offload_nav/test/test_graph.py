"""Runs every rostest graph test (test/graph/*.test), each with its own master, and reads its results.

rostest's exit code and --text summary are not reliable, so the JUnit XML it writes is what counts.
"""
import os
import shutil
import subprocess
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

GRAPH_DIR = Path(__file__).resolve().parent / "graph"
# graph tests of the reliability suite (`make reliability`): malformed messages, killed nodes, faults, load
RELIABILITY = {"bad_input.test", "sim.test", "faults.test", "link_faults.test", "restart_faults.test",
               "two_robots.test", "load.test"}
TESTS = [pytest.param(name, marks=pytest.mark.reliability) if name in RELIABILITY else name
         for name in sorted(p.name for p in GRAPH_DIR.glob("*.test"))]
# graph tests whose checks include some that hold only on a fast, otherwise idle host (support/perf.py):
# `make perf` runs these again with those checks on
PERF = ("link.test", "load.test", "mapping.test")
TIMEOUT_S = 700

needs_ros = pytest.mark.skipif(shutil.which("rostest") is None or "ROS_PACKAGE_PATH" not in os.environ,
                               reason="rostest graph tests need the built workspace: run them with `make test`")


def failures(results_dir: Path) -> tuple[int, list[str]]:
    count, problems = 0, []
    for xml in results_dir.rglob("*.xml"):
        root = ET.parse(xml).getroot()
        for suite in root.iter("testsuite"):
            listed = 0
            for case in suite.iter("testcase"):
                count += 1
                for bad in list(case.findall("failure")) + list(case.findall("error")):
                    listed += 1
                    problems.append(f"{xml.name}: {case.get('classname')}.{case.get('name')}: "
                                    f"{(bad.get('message') or bad.text or '').strip()[:2000]}")
            # an error outside any test (a setUpClass that raised) is only counted in the suite's attributes
            unlisted = int(suite.get("errors") or 0) + int(suite.get("failures") or 0) - listed
            if unlisted > 0:
                problems.append(f"{xml.name}: {unlisted} error(s) outside the test cases (setUpClass?): "
                                "see the log tail")
    return count, problems


@needs_ros
@pytest.mark.timeout(TIMEOUT_S + 60)
@pytest.mark.parametrize("launch_file", TESTS)
def test_rostest(launch_file, tmp_path):
    run_rostest(launch_file, tmp_path, perf=False)


@needs_ros
@pytest.mark.perf
@pytest.mark.timeout(TIMEOUT_S + 60)
@pytest.mark.parametrize("launch_file", PERF)
def test_rostest_with_perf_checks(launch_file, tmp_path):
    run_rostest(launch_file, tmp_path, perf=True)


def run_rostest(launch_file: str, tmp_path: Path, perf: bool) -> None:
    log = tmp_path / "rostest.log"
    started = time.time()
    env = {**os.environ, "OFFLOAD_NAV_PERF": "1" if perf else "0"}
    with open(log, "w") as out:
        proc = subprocess.run(["rostest", "--results-base-dir", str(tmp_path / "results"), "offload_nav",
                               launch_file], stdout=out, stderr=subprocess.STDOUT, timeout=TIMEOUT_S, env=env)
    text = log.read_text(errors="replace")
    count, problems = failures(tmp_path / "results")
    assert count > 0, f"{launch_file}: no test results written (exit {proc.returncode}):\n{text[-4000:]}"
    assert not problems, (f"{launch_file}:\n" + "\n".join(problems) + "\n--- log tail ---\n" + text[-4000:]
                          + checks_output(tmp_path / "results", started))


def checks_output(results_dir: Path, since: float) -> str:
    """The checks' own stdout (where unittest prints a setUpClass traceback, which the XML leaves out):
    roslaunch writes it to <log dir>/<run id>/<test name>-N-stdout.log."""
    log_dir = Path(os.environ.get("ROS_LOG_DIR") or Path.home() / ".ros" / "log")
    out = []
    for xml in results_dir.rglob("rosunit-*.xml"):
        name = xml.stem[len("rosunit-"):]
        for f in log_dir.glob(f"*/{name}-*-stdout.log"):
            if f.stat().st_mtime >= since:
                out.append(f"\n--- {f} ---\n" + f.read_text(errors="replace")[-3000:])
    return "".join(out)


def test_failures_counts_an_error_outside_the_test_cases(tmp_path):
    """A setUpClass that raises leaves only ``errors="1"`` on the suite (no test case says so), while the
    rostest runner's own case passes: that is a failure, not a pass."""
    (tmp_path / "rosunit-x.xml").write_text('<testsuite errors="1" failures="0" tests="0"></testsuite>')
    (tmp_path / "rostest-x.xml").write_text('<testsuite errors="0" failures="0" tests="1">'
                                            '<testcase classname="rostest" name="testx"/></testsuite>')
    count, problems = failures(tmp_path)
    assert count == 1 and len(problems) == 1 and "outside the test cases" in problems[0]


def test_the_perf_pass_runs_graph_tests_that_have_perf_checks():
    with_perf = {p.name.replace("_checks.py", ".test") for p in GRAPH_DIR.glob("*_checks.py")
                 if "support import perf" in p.read_text()}
    assert set(PERF) == with_perf
