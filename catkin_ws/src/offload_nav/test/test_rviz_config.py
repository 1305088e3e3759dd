"""The shipped rviz config parses and shows the package's topics."""
import re
from pathlib import Path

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
