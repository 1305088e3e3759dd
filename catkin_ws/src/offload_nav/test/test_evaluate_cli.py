"""The evaluation: a short run produces the table and plots; the ratios come from the rows."""
import csv
import math

import pytest

from offload_nav.cli.evaluate import headline, main, summarise


def test_short_evaluation_writes_table_and_plots_and_resumes(tmp_path):
    out = tmp_path / "eval"
    args = ["--policies", "all-cloud", "heuristic", "--worlds", "open_room.yaml", "--seeds", "2",
            "--max-episode-time", "8", "--out", str(out), "--quiet"]
    assert main(args) == 0
    rows = list(csv.DictReader(open(out / "summary.csv")))
    assert [r["policy"] for r in rows] == ["all-cloud", "heuristic"]
    for col in ("policy", "episodes", "success_rate", "time_to_goal", "path_length", "collisions", "cloud_queries",
                "bytes_offloaded", "scan_computation", "energy_j", "success_rate_se", "scan_computation_se"):
        assert col in rows[0], col
    assert all(r["episodes"] == "2" for r in rows)
    # all-cloud queries every one of its 8 decisions; the heuristic far fewer
    assert float(rows[0]["cloud_queries"]) == 8.0 and float(rows[1]["cloud_queries"]) < 8.0
    for name in ("summary.md", "comparison.png", "trajectories_open_room.png", "trajectories.jsonl"):
        assert (out / name).stat().st_size > 0, name
    episodes = (out / "episodes.csv").read_text()
    assert main(args) == 0                        # again: nothing is rerun or duplicated
    assert (out / "episodes.csv").read_text() == episodes


def test_ratios_come_from_the_rows():
    def row(policy, comp, ttg, success, queries):
        return {"split": "train", "policy": policy, "success": str(success), "time_to_goal": ttg,
                "path_length": 10, "collisions": 0, "cloud_queries": queries, "bytes_offloaded": 0,
                "scan_computation": comp, "energy_j": 1}
    rows = [row("all-cloud", 300, 40, True, 40), row("all-cloud", 300, 44, True, 44),
            row("oracle", 200, 40, True, 30), row("oracle-range", 400, 40, True, 30),
            row("offload_ddqn", 100, 42, True, 4),
            row("offload_ddqn", 100, "", False, 5)]
    summary = summarise(rows)
    by = {s["policy"]: s for s in summary}
    assert by["all-cloud"]["time_to_goal"] == 42 and by["all-cloud"]["time_to_goal_se"] == pytest.approx(2.0)
    assert by["offload_ddqn"]["success_rate"] == 0.5 and by["offload_ddqn"]["time_to_goal"] == 42
    lines = headline(summary)
    assert any("/ all-cloud = 0.33" in l and "time to goal / all-cloud = 1.00" in l for l in lines)
    assert any("/ oracle = 0.50" in l and "binary" in l for l in lines)
    assert any("/ oracle-range = 0.25" in l and "the thesis' comparison" in l for l in lines)
    assert math.isnan(summarise([row("x", 1, "", False, 0)])[0]["time_to_goal"])
