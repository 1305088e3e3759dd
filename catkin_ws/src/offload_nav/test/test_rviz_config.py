"""The shipped rviz config parses and shows the package's topics."""
import re
from pathlib import Path

import pytest
import yaml

RVIZ = Path(__file__).resolve().parents[1] / "rviz" / "offload_nav.rviz"


def test_rviz_config_lists_our_topics():
    cfg = yaml.safe_load(RVIZ.read_text())
    displays = cfg["Visualization Manager"]["Displays"]
    topics = {d.get("Topic") or d.get("Marker Topic") for d in displays}
    assert {"/scan", "/scan_local", "/jackal_sim/world_markers", "/map"} <= topics
    assert any(d["Class"] == "rviz/RobotModel" and d["Robot Description"] == "robot_description" for d in displays)
    assert cfg["Visualization Manager"]["Global Options"]["Fixed Frame"]


def test_rviz_config_shows_the_operators_menu():
    """The interactive marker of operator_marker (its server's update topic) and the tool that clicks it."""
    cfg = yaml.safe_load(RVIZ.read_text())
    vm = cfg["Visualization Manager"]
    node = (RVIZ.parents[1] / "src" / "offload_nav" / "nodes" / "operator_marker_node.py").read_text()
    server = re.search(r'^SERVER = "([^"]+)"', node, re.M).group(1)
    menus = [d for d in vm["Displays"] if d["Class"] == "rviz/InteractiveMarkers"]
    assert [d["Update Topic"] for d in menus] == [f"/{server}/update"] and menus[0]["Enabled"]
    assert any(t["Class"] == "rviz/Interact" for t in vm["Tools"])


PKG = RVIZ.parents[1]
CONFIGS = ["offload_nav.rviz", "two_robots.rviz"]
WORLDS = sorted(p.name for p in (PKG / "worlds").glob("*.yaml") if p.name != "sdf_example.yaml") + ["sdf_example.sdf"]


def test_rviz_config_shows_the_navigators_goal():
    """A display of the navigator's ~goal_marker (the user's goal, not the world's)."""
    node = (PKG / "src" / "offload_nav" / "nodes" / "navigator_node.py").read_text()
    topic = re.search(r'Publisher\("~(goal_marker)", MarkerArray', node).group(1)
    displays = yaml.safe_load(RVIZ.read_text())["Visualization Manager"]["Displays"]
    goal = [d for d in displays if d.get("Marker Topic") == f"/navigator/{topic}"]
    assert len(goal) == 1 and goal[0]["Class"] == "rviz/MarkerArray" and goal[0]["Enabled"], goal


def screen_corners(view, bounds, frame_pose):
    """The world's bounds' corners as seen in ``view``: metres right and up of the view's centre."""
    import math
    fx, fy, fyaw = frame_pose
    out = []
    for x, y in ((bounds[0], bounds[1]), (bounds[2], bounds[1]), (bounds[0], bounds[3]), (bounds[2], bounds[3])):
        c, s = math.cos(fyaw), math.sin(fyaw)
        px, py = c * (x - fx) + s * (y - fy), -s * (x - fx) + c * (y - fy)       # in the fixed frame
        dx, dy = px - view["X"], py - view["Y"]
        a = view["Angle"]                                                        # the camera's turn
        out.append((math.cos(a) * dx + math.sin(a) * dy, -math.sin(a) * dx + math.cos(a) * dy))
    return out


@pytest.mark.parametrize("config", CONFIGS)
@pytest.mark.parametrize("world_name", WORLDS)
def test_fitted_view_shows_the_whole_world(config, world_name, tmp_path):
    """rviz_view's copy: its view has every world's bounds inside the 3D view, and fills it."""
    from offload_nav.cli.rviz_view import render_size, write_fitted
    from offload_nav.core.paths import resolve
    from offload_nav.world import load_world
    frame = "world" if config == "two_robots.rviz" else "map"
    start = "[1.0, 2.0, 0.7]" if config == "offload_nav.rviz" else ""      # a turned map frame too
    path = write_fitted(str(PKG / "rviz" / config), world_name, ["-f", frame], start, out_dir=tmp_path)
    fitted = yaml.safe_load(path.read_text())
    world = load_world(resolve(world_name, "worlds"), **({"start": (1.0, 2.0, 0.7)} if start else {}))
    views = fitted["Visualization Manager"]["Views"]
    current = views["Current"]
    assert current["Class"] == "rviz/TopDownOrtho" and current["Target Frame"] == "<Fixed Frame>"
    width, height = render_size(fitted)
    half_w, half_h = width / current["Scale"] / 2, height / current["Scale"] / 2
    corners = screen_corners(current, world.bounds, (0.0, 0.0, 0.0) if frame == "world" else world.start)
    for x, y in corners:
        assert abs(x) <= half_w + 1e-6 and abs(y) <= half_h + 1e-6, (world_name, corners, half_w, half_h)
    span_x = max(x for x, _ in corners) - min(x for x, _ in corners)
    span_y = max(y for _, y in corners) - min(y for _, y in corners)
    assert max(span_x / (2 * half_w), span_y / (2 * half_h)) >= 0.85, "the world is a speck in the view"
    # the world whole one click away, and the robot followed
    saved = {v["Name"]: v for v in views["Saved"]}
    assert saved["Whole world"]["Scale"] == current["Scale"]
    follow = [v for v in saved.values() if str(v["Target Frame"]).endswith("base_link")]
    assert follow, f"no saved view following the robot: {sorted(saved)}"
    # the rest of the config is the shipped one
    shipped = yaml.safe_load((PKG / "rviz" / config).read_text())
    for key in ("Displays", "Tools", "Global Options"):
        assert fitted["Visualization Manager"][key] == shipped["Visualization Manager"][key]
    assert fitted["Window Geometry"] == shipped["Window Geometry"]


def test_rviz_view_runs_rviz_on_the_fitted_copy(tmp_path, monkeypatch):
    """roslaunch's __name/__log go to rviz with the args after --; -f picks the frame; a bad world falls
    back to the shipped config (rviz still opens)."""
    from offload_nav.cli import rviz_view
    calls = []
    monkeypatch.setenv("ROS_HOME", str(tmp_path))
    monkeypatch.setattr(rviz_view.os, "execvp", lambda prog, args: calls.append(args))
    rviz_view.main(["--config", str(RVIZ), "--world", "open_room.yaml", "--start", "[]", "--", "-f", "map",
                    "__name:=rviz", "__log:=/tmp/x.log"])
    args = calls[-1]
    fitted = tmp_path / "offload_nav" / "rviz" / "offload_nav_open_room.rviz"
    assert args == ["rviz", "-d", str(fitted), "-f", "map", "__name:=rviz", "__log:=/tmp/x.log"]
    assert yaml.safe_load(fitted.read_text())["Visualization Manager"]["Views"]["Current"]["X"] == 5.5   # 7 - 1.5
    rviz_view.main(["--config", str(RVIZ), "--world", "no_such_world.yaml", "--", "-f", "map"])
    assert calls[-1] == ["rviz", "-d", str(RVIZ), "-f", "map"]


def test_the_global_plan_shows_over_the_fused_map():
    """A Path display of the navigator's ~global_plan, after (over) the /map display, which draws behind,
    in a colour that is not the map's grey, wide enough to see."""
    node = (PKG / "src" / "offload_nav" / "nodes" / "navigator_node.py").read_text()
    topic = re.search(r'Publisher\("~(global_plan)", Path', node).group(1)
    launch = (PKG / "launch" / "navigation.launch").read_text()
    name = re.search(r'type="navigator" name="([^"]+)"', launch).group(1)
    displays = yaml.safe_load(RVIZ.read_text())["Visualization Manager"]["Displays"]
    plans = [i for i, d in enumerate(displays) if d.get("Topic") == f"/{name}/{topic}"]
    maps = [i for i, d in enumerate(displays) if d.get("Topic") == "/map"]
    assert len(plans) == 1 and len(maps) == 1, (plans, maps)
    plan, fused = displays[plans[0]], displays[maps[0]]
    assert plan["Class"] == "rviz/Path" and plan["Enabled"] and fused["Class"] == "rviz/Map" and fused["Enabled"]
    assert plans[0] > maps[0] and fused["Draw Behind"]
    rgb = [int(v) for v in str(plan["Color"]).split(";")]
    assert max(rgb) - min(rgb) >= 100, rgb                    # saturated: not grey like the map
    assert plan.get("Alpha", 1) >= 0.9
    assert plan["Line Style"] == "Billboards" and plan["Line Width"] >= 0.03
