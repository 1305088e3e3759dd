"""The shipped rviz config parses and shows the package's topics."""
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
