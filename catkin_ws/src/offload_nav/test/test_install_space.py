"""A deployment as a ROS user does it: `catkin_make install` from a fresh build directory, then only
`source install/setup.bash` (no devel space, no source tree on any path), and the package works from there:

  * everything lands in install/: launch, config, data, worlds, models, urdf, rviz, every script, both C++ modules;
  * `roslaunch offload_nav offload_nav.launch mission:=true record:=true` reaches the goal and records the
    mission's topics to out_dir/mission.bag;
  * `roslaunch offload_nav replay.launch bag:=...` plays that bag with --clock into rviz (Xvfb), which
    shows the map;
  * `rosrun offload_nav evaluate --ros` runs the shipped policy through a launched graph (agent:=false) end
    to end and writes its tables.

One build (ccache makes it seconds: `make setup` built the same sources) serves every test here."""
import csv
import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_rviz_screen import free_port, stop  # noqa: E402

PKG = Path(__file__).resolve().parents[1]
WS = PKG.parents[1]
REPO = WS.parent
VENV_BIN = REPO / ".venv" / "bin"
SCRIPTS = sorted(p.name for p in (PKG / "scripts").iterdir())
SHARE_DIRS = ("config", "data", "launch", "models", "rviz", "urdf", "worlds")
RTF = "2.0"
# the shortest shipped mission in which the shipped policy still queries the cloud (twice)
WORLD = "open_room.yaml"

pytestmark = pytest.mark.skipif(
    shutil.which("catkin_make") is None or not (VENV_BIN / "python").exists() or "ROS_PACKAGE_PATH" not in os.environ,
    reason="needs catkin_make and the project's venv: run with `make test`")


def clean_env(extra_path=()) -> dict:
    """The caller's environment without any catkin workspace on it (devel space, source tree)."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("ROS_PACKAGE_PATH", "PYTHONPATH", "CMAKE_PREFIX_PATH", "LD_LIBRARY_PATH", "PKG_CONFIG_PATH",
                        "ROS_ETC_DIR", "ROS_MASTER_URI", "ROS_LOG_DIR")}
    path = [p for p in env.get("PATH", "").split(":") if p and str(WS) not in p]
    env["PATH"] = ":".join([*extra_path, str(VENV_BIN), *path])
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


class Installed:
    """Runs commands in a shell that sourced only install/setup.bash."""

    def __init__(self, prefix: Path, tmp: Path):
        self.prefix, self.tmp = prefix, tmp

    def env(self, port: int) -> dict:
        env = clean_env()
        env.update(ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_IP="127.0.0.1", ROS_LOG_DIR=str(self.tmp / "ros"))
        return env

    def command(self, cmd: str) -> list:
        return ["bash", "-c", f"set +u; source {self.prefix}/setup.bash && exec {cmd}"]

    def run(self, cmd: str, port: int, timeout: float, log: Path, extra_env=None):
        with open(log, "w") as out:
            return subprocess.run(self.command(cmd), env=dict(self.env(port), **(extra_env or {})), stdout=out,
                                  stderr=subprocess.STDOUT, timeout=timeout, start_new_session=True)

    def start(self, cmd: str, port: int, log: Path, extra_env=None):
        return subprocess.Popen(self.command(cmd), env=dict(self.env(port), **(extra_env or {})),
                                stdout=open(log, "w"), stderr=subprocess.STDOUT, start_new_session=True)


def wait_for_master(port: int, proc, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise AssertionError(f"no ROS master on port {port} (launch exit {proc.poll()})")


def tail(path: Path, n: int = 3000) -> str:
    return path.read_text(errors="replace")[-n:] if path.exists() else f"({path} not written)"


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("install_space")
    build, devel, prefix = tmp / "build", tmp / "devel", tmp / "install"
    log = tmp / "build.log"
    t0 = time.monotonic()
    cmd = ["catkin_make", "-C", str(WS), "--build", str(build), f"-DCATKIN_DEVEL_PREFIX={devel}",
           f"-DCMAKE_INSTALL_PREFIX={prefix}", f"-DPYTHON_EXECUTABLE={VENV_BIN / 'python'}",
           "-DCMAKE_BUILD_TYPE=Release", "-DCATKIN_ENABLE_TESTING=OFF", "install"]
    if shutil.which("ccache"):
        cmd.insert(-1, "-DCMAKE_CXX_COMPILER_LAUNCHER=ccache")
    with open(log, "w") as out:
        proc = subprocess.run(cmd, env=clean_env(), stdout=out, stderr=subprocess.STDOUT, timeout=900)
    assert proc.returncode == 0, f"catkin_make install failed (exit {proc.returncode}):\n{tail(log)}"
    print(f"catkin_make install in a fresh build directory: {time.monotonic() - t0:.0f} s", flush=True)
    return Installed(prefix, tmp)


def test_install_space_holds_the_package(installed):
    share = installed.prefix / "share" / "offload_nav"
    for d in SHARE_DIRS:
        assert (share / d).is_dir() and any((share / d).iterdir()), f"install/share/offload_nav/{d} missing or empty"
    assert (share / "models" / "offload_ddqn.pt").is_file()
    assert (share / "launch" / "replay.launch").is_file()
    assert (share / "data" / "slam" / "fr079" / "fr079.relations").is_file()
    for s in SCRIPTS:
        exe = installed.prefix / "lib" / "offload_nav" / s
        assert exe.is_file() and os.access(exe, os.X_OK), f"script {s} not installed as an executable"
    pkg = next((installed.prefix / "lib").glob("python3*/dist-packages/offload_nav"))
    for module in ("_slam_core", "_planner_core", "_nav_core", "_sim_core"):
        assert list(pkg.glob(f"{module}*.so")), f"C++ module {module} not installed in {pkg}"
    src = PKG / "src" / "offload_nav"
    missing = sorted(str(p.relative_to(src)) for p in src.rglob("*.py") if not (pkg / p.relative_to(src)).is_file())
    assert not missing, f"modules of src/offload_nav not installed in {pkg} (setup.py's PACKAGES?): {missing}"
    # and the installed package is the one Python and ROS find (nothing from the source tree or devel)
    out = subprocess.run(installed.command(
        "python -c 'import offload_nav, offload_nav._slam_core as s, offload_nav._planner_core as p; "
        "print(offload_nav.__file__); print(s.__file__); print(p.__file__)' && rospack find offload_nav"),
        env=installed.env(free_port()), capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    for line in out.stdout.split():
        assert line.startswith(str(installed.prefix)), f"found outside install/: {line}\n{out.stdout}"


@pytest.fixture(scope="module")
def recorded_mission(installed):
    out = installed.tmp / "mission"
    log = installed.tmp / "mission.log"
    port = free_port()
    t0 = time.monotonic()
    proc = installed.run(f"roslaunch -p {port} offload_nav offload_nav.launch mission:=true record:=true "
                         f"world:={WORLD} real_time_factor:={RTF} out_dir:={out}", port, timeout=420, log=log)
    print(f"installed mission with record:=true: {time.monotonic() - t0:.0f} s", flush=True)
    return out, proc.returncode, log


def test_mission_from_the_install_space_reaches_the_goal(recorded_mission):
    out, code, log = recorded_mission
    assert (out / "report.json").exists(), f"no mission report (exit {code}):\n{tail(log)}"
    report = json.loads((out / "report.json").read_text())
    assert report["reached"], f"the mission did not reach the goal: {report}"
    assert report["path_length"] > 5.0 and report["cloud_queries"] > 0, report


def test_record_true_writes_the_missions_topics_to_a_bag(recorded_mission):
    import rosbag
    out, code, log = recorded_mission
    bag_file = out / "mission.bag"
    assert bag_file.exists(), f"no bag in {out}: {sorted(p.name for p in out.iterdir())}\n{tail(log)}"
    with rosbag.Bag(str(bag_file)) as bag:
        topics = {t.lstrip("/"): v.message_count for t, v in bag.get_type_and_topic_info().topics.items()}
        duration = bag.get_end_time() - bag.get_start_time()
    wanted = ("scan", "scan_local", "scan_cloud", "odom", "ground_truth/odom", "tf", "tf_static", "map",
              "robot_slam/map", "cloud_map", "navigator/global_plan", "navigator/local_plan", "offload_agent/decision",
              "offload_agent/markers", "link_state", "jackal_sim/world_markers")
    missing = [t for t in wanted if topics.get(t, 0) == 0]
    assert not missing, f"topics missing from the bag: {missing} (it has {topics})"
    assert duration > 10.0 and topics["scan"] > 5 * duration, (duration, topics["scan"])


def test_replay_launch_plays_the_bag_into_rviz(installed, recorded_mission):
    from test_rviz_screen import MIN_CONTENT_FRACTION, MIN_RENDER_FRACTION, is_main_window, scene_colours, window_size
    from support.xvfb_screen import Xvfb, rviz_view, write_png
    if shutil.which("rviz") is None or shutil.which("Xvfb") is None:
        pytest.skip("rviz and Xvfb not installed (make setup installs them)")
    bag_file = recorded_mission[0] / "mission.bag"
    assert bag_file.exists()
    port = free_port()
    log = installed.tmp / "replay.log"
    config = installed.prefix / "share" / "offload_nav" / "rviz" / "offload_nav.rviz"
    with Xvfb(1280, 800) as screen:
        replay = installed.start(f"roslaunch -p {port} offload_nav replay.launch bag:={bag_file} rate:=2", port, log,
                                 {"DISPLAY": screen.env["DISPLAY"]})
        try:
            wait_for_master(port, replay)
            clock = installed.run("rostopic echo -n 3 /clock", port, timeout=60, log=installed.tmp / "clock.log")
            assert clock.returncode == 0 and "secs" in tail(installed.tmp / "clock.log"), \
                f"replay published no /clock:\n{tail(installed.tmp / 'clock.log')}\n{tail(log)}"
            size, view, img = window_size(config, screen), None, None
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and replay.poll() is None:
                time.sleep(1.0)
                img = screen.screenshot()
                view = rviz_view(img, **scene_colours(config))
                if is_main_window(view, size) and view.content_fraction >= MIN_CONTENT_FRACTION:
                    time.sleep(4.0)           # judged once settled (markers wait for their first tf)
                    img = screen.screenshot()
                    view = rviz_view(img, **scene_colours(config))
                    break
        finally:
            stop(replay)
    assert img is not None, f"replay.launch ended at once:\n{tail(log)}"
    shot = Path(os.environ.get("OFFLOAD_NAV_RESULTS", REPO / "results")) / "rviz" / "replay_1280x800.png"
    write_png(shot, img)
    print(f"replay in rviz: {view} -> {shot}")
    assert is_main_window(view, size) and view.render_fraction >= MIN_RENDER_FRACTION, f"{view} (see {shot})"
    assert view.content_fraction >= MIN_CONTENT_FRACTION, f"the replayed map is not shown: {view} (see {shot})"


def test_evaluate_ros_end_to_end(installed):
    """evaluate --ros against a graph launched with agent:=false: the shipped policy's episode through ROS,
    measured like the fast env's (success, queries, path length, computation) and written to its tables; it
    reaches the goal using the cloud. (This replaces system.test: how ROS episodes compare with the fast
    env's is parity.test's, the policies' ranking the fast evaluation's, cloud_slam killed faults.test's.)"""
    port = free_port()
    graph_log, eval_log, out = installed.tmp / "eval_graph.log", installed.tmp / "evaluate.log", installed.tmp / "eval"
    graph = installed.start(f"roslaunch -p {port} offload_nav offload_nav.launch agent:=false world:={WORLD} "
                            f"real_time_factor:={RTF}", port, graph_log)
    try:
        wait_for_master(port, graph)
        t0 = time.monotonic()
        proc = installed.run(f"rosrun offload_nav evaluate --ros --policies offload_ddqn.pt "
                             f"--worlds {WORLD} --seeds 1 --max-episode-time 120 --out {out}", port,
                             timeout=600, log=eval_log)
        print(f"evaluate --ros, one episode: {time.monotonic() - t0:.0f} s", flush=True)
    finally:
        stop(graph)
    assert proc.returncode == 0, f"evaluate --ros failed (exit {proc.returncode}):\n{tail(eval_log)}\n{tail(graph_log)}"
    rows = list(csv.DictReader(open(out / "episodes.csv")))
    assert len(rows) == 1 and rows[0]["policy"] == "offload_ddqn" and rows[0]["world"] == WORLD, rows
    ep = rows[0]
    print(f"through ROS: {ep}", flush=True)
    assert ep["success"] in ("1", "True", "true"), f"the shipped policy did not reach the goal through ROS: {ep}"
    assert int(ep["cloud_queries"]) > 0 and float(ep["path_length"]) > 5.0, ep
    assert float(ep["scan_computation"]) > 0 and float(ep["bytes_offloaded"]) > 0, ep
    summary = (out / "summary.md").read_text()
    assert "offload_ddqn" in summary, summary
