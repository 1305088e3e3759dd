"""The shipped rviz configs open usable: a real rviz on a headless X screen (Xvfb) beside the running graph,
judged from the pixels of a screenshot.

Both shipped configs, each beside its graph:
  * offload_nav.rviz with offload_nav.launch, its layout in a window filling a 1920x1080 screen (what a
    user who maximises rviz sees); as shipped on a 1280x800 screen it is test_install_space's replay check
    (the recorded mission played into rviz from the install space);
  * two_robots.rviz with two_robots.launch, as shipped on a 1280x800 screen (the window must fit it).
Each time the 3D view must take most of the window and show the map, not a blank view, and, on the copy
rviz_view makes of the config (as the launch files run rviz), the whole world framed: its walls inside
the 3D view, filling most of it. The screenshots go to results/rviz/ (the README shows one)."""
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from support.rviz_window import decode, write_into  # noqa: E402
from support.xvfb_screen import Xvfb, rviz_view, write_png  # noqa: E402

from offload_nav.cli.rviz_view import write_fitted  # noqa: E402

PKG = Path(__file__).resolve().parents[1]
REPO = PKG.parents[2]
OUT = Path(os.environ.get("OFFLOAD_NAV_RESULTS", REPO / "results")) / "rviz"
WORLD = "dead_end.yaml"      # both launch files' default world
CASES = [("offload_nav.rviz", ["offload_nav.launch", "policy:=all-cloud"], (1920, 1080)),
         ("two_robots.rviz", ["two_robots.launch", "link:=on"], (1280, 800))]
MIN_RENDER_FRACTION = 0.5     # of the window
MIN_CONTENT_FRACTION = 0.3    # of the 3D view: map cells, walls, scans, the robot (an empty scene: ~0.07)

needs_rviz = pytest.mark.skipif(
    shutil.which("rviz") is None or shutil.which("Xvfb") is None or "ROS_PACKAGE_PATH" not in os.environ,
    reason="needs rviz, Xvfb and the built workspace: run with `make test` (make setup installs them)")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(cmd, env, log):
    return subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def stop(proc):
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def scene_colours(config: Path) -> dict:
    """The empty scene's colours in ``config``: its background and its grid lines (colour, alpha)."""
    import yaml
    manager = yaml.safe_load(config.read_text())["Visualization Manager"]
    rgb = lambda text: tuple(int(v) for v in str(text).split(";"))  # noqa: E731
    grid = next(d for d in manager["Displays"] if d["Class"] == "rviz/Grid")
    return dict(background=rgb(manager["Global Options"]["Background Color"]), grid=rgb(grid["Color"]),
                grid_alpha=float(grid["Alpha"]))


def world_box(img, render) -> tuple:
    """Where the world's obstacles and walls are drawn in the 3D view (x0, y0, x1, y1 on the screen):
    the pixels of their markers' bluish grey (ros/markers.py's OBSTACLE, lit), which neither the map's
    greys nor the background share; None when none shows."""
    x0, y0, x1, y1 = render
    view = img[y0:y1, x0:x1].astype(int)
    r, g, b = view[..., 0], view[..., 1], view[..., 2]
    walls = (b - r >= 8) & (b - r <= 25) & (r >= 115) & (r <= 160) & (abs(r - g) <= 6)
    ys, xs = np.nonzero(walls)
    if len(xs) < 100:
        return None
    return x0 + int(xs.min()), y0 + int(ys.min()), x0 + int(xs.max()) + 1, y0 + int(ys.max()) + 1


def window_size(config: Path, screen) -> tuple:
    import yaml
    geometry = yaml.safe_load(config.read_text())["Window Geometry"]
    return min(geometry["Width"], screen.width), min(geometry["Height"], screen.height)


def is_main_window(view, size) -> bool:
    """The main window is up, at its configured size (not rviz's splash screen, 400x281 in the middle)."""
    x0, y0, x1, y1 = view.window
    return x1 - x0 >= 0.95 * size[0] and y1 - y0 >= 0.95 * size[1]


def watch(screen, rviz, seconds, colours, size):
    """Screenshots until the main window shows content or ``seconds`` pass (the map needs a few SLAM
    updates)."""
    deadline, img, view = time.monotonic() + seconds, None, None
    while time.monotonic() < deadline and rviz.poll() is None:
        time.sleep(1.0)
        img = screen.screenshot()
        view = rviz_view(img, **colours)
        if is_main_window(view, size) and view.render_fraction >= MIN_RENDER_FRACTION \
                and view.content_fraction >= MIN_CONTENT_FRACTION:
            time.sleep(2.0)                   # one more look once settled: that is the one judged
            img = screen.screenshot()
            view = rviz_view(img, **colours)
            break
    return img, view


@needs_rviz
@pytest.mark.timeout(240)
@pytest.mark.parametrize("config,launch,screen_size", CASES, ids=[c for c, _, _ in CASES])
def test_rviz_opens_usable_beside_the_graph(config, launch, screen_size, tmp_path):
    port = free_port()
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_LOG_DIR=str(tmp_path / "ros"))
    cfg = PKG / "rviz" / config
    if screen_size != (1280, 800):                      # maximised: the shipped layout, the screen's size
        cfg = tmp_path / config
        shutil.copy(PKG / "rviz" / config, cfg)
        write_into(str(cfg), *screen_size)
    frame = "world" if config == "two_robots.rviz" else "map"
    cfg = write_fitted(str(cfg), WORLD, ["-f", frame], out_dir=tmp_path / "fitted")    # as rviz_view does
    name = f"{screen_size[0]}x{screen_size[1]}"
    graph_log = open(tmp_path / "graph.log", "w")
    graph = start(["roslaunch", "-p", str(port), "offload_nav", *launch, "real_time_factor:=2.0"], env, graph_log)
    try:
        with Xvfb(*screen_size) as screen, open(tmp_path / f"rviz_{name}.log", "w") as rviz_log:
            size = window_size(cfg, screen)
            for attempt in (1, 2):
                rviz = start(["rviz", "-d", str(cfg), "-f", frame], dict(env, **{"DISPLAY": screen.env["DISPLAY"]}),
                             rviz_log)
                try:
                    img, view = watch(screen, rviz, 60, scene_colours(cfg), size)
                    crashed = rviz.poll() is not None and rviz.returncode < 0     # by itself, of a signal
                finally:
                    stop(rviz)
                # rviz's own crash (rviz#1792 is one), not our config's: one more rviz, said so
                if not (crashed and attempt == 1 and view is not None and view.content_fraction < MIN_CONTENT_FRACTION):
                    break
                print(f"{config} at {name}: rviz died of signal {-rviz.returncode} before the map showed "
                      f"({view}); started once more")
            assert img is not None, f"rviz exited at once: {(tmp_path / f'rviz_{name}.log').read_text()[-2000:]}"
            shot = OUT / f"{Path(config).stem}_{name}.png"
            write_png(shot, img)
            print(f"{config} at {name}: {view} -> {shot}")
            assert graph.poll() is None, f"the graph stopped: {(tmp_path / 'graph.log').read_text()[-3000:]}"
            assert is_main_window(view, size), f"{config} at {name}: no {size} rviz window: {view} (see {shot})"
            assert view.render_fraction >= MIN_RENDER_FRACTION, \
                f"{config} at {name}: the 3D view is not most of the window: {view} (see {shot})"
            assert view.content_fraction >= MIN_CONTENT_FRACTION, \
                f"{config} at {name}: the 3D view shows no map: {view} (see {shot})"
            # framed on the whole world (rviz_view's view): its walls inside the 3D view, and filling it
            box, (rx0, ry0, rx1, ry1) = world_box(img, view.render), view.render
            assert box is not None, f"{config} at {name}: no walls in the 3D view (see {shot})"
            assert rx0 < box[0] and ry0 < box[1] and box[2] < rx1 and box[3] < ry1, \
                f"{config} at {name}: the world {box} is cut off by the 3D view {view.render} (see {shot})"
            assert max((box[2] - box[0]) / (rx1 - rx0), (box[3] - box[1]) / (ry1 - ry0)) >= 0.6, \
                f"{config} at {name}: the world {box} is small in the 3D view {view.render} (see {shot})"
    finally:
        stop(graph)
        graph_log.close()


def test_shipped_configs_carry_a_window_layout():
    """Both configs restore the same dock layout: Displays on the left, Views and Time hidden;
    and the window fits a 1280x800 screen."""
    import yaml
    for config in ("offload_nav.rviz", "two_robots.rviz"):
        cfg = yaml.safe_load((PKG / "rviz" / config).read_text())
        geometry = cfg["Window Geometry"]
        docks = decode(geometry["QMainWindow State"])
        panels = {p["Name"] for p in cfg["Panels"]}
        assert set(docks) == panels, (config, docks, panels)
        assert docks["Displays"][:2] == ("left", True) and docks["Displays"][2][0] <= 320, (config, docks)
        assert docks["Views"][1] is False and docks["Time"][0] == "bottom", (config, docks)
        assert geometry["Width"] <= 1280 and geometry["Height"] <= 800, (config, geometry)
