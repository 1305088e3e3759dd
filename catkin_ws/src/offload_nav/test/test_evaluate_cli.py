"""The evaluation: a short run produces the table and plots; the ratios come from the rows."""
import csv
import math
import subprocess
import sys

import pytest

from offload_nav.cli.evaluate import main
from offload_nav.offload.evaluation import headline, summarise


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


def test_the_progress_line_names_the_split_as_a_split(tmp_path, capsys):
    assert main(["--policies", "heuristic", "--worlds", "open_room.yaml", "--seeds", "1", "--max-episode-time", "4",
                 "--out", str(tmp_path / "eval")]) == 0
    err = capsys.readouterr().err
    assert "[1/1] evaluating heuristic on the train split: open_room.yaml seed 0: " in err, err
    assert "] train heuristic" not in err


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


# measured on the machine, not modelled: they differ between any two runs
MEASURED = ("wall_s", "robot_slam_cpu_s")


def test_two_workers_give_the_rows_of_the_serial_run(tmp_path):
    """--workers 2 (Ray, each worker keeping its envs between episodes, rows in the order they finish)
    against the serial run (one env per world, reused): the same episodes, field by field, and the same
    summary."""
    ray = pytest.importorskip("ray")
    from offload_nav.core.paths import package_dir
    policies = ["all-cloud", "heuristic"] + [str(p) for p in sorted((package_dir() / "models").glob("offload_ddqn.pt"))]
    args = ["--policies", *policies, "--worlds", "open_room.yaml", "dead_end.yaml", "--seeds", "2",
            "--max-episode-time", "6", "--quiet"]
    assert main(args + ["--out", str(tmp_path / "serial")]) == 0
    assert main(args + ["--out", str(tmp_path / "ray"), "--workers", "2"]) == 0
    assert not ray.is_initialized()          # the local Ray it started is shut down

    def episodes(folder):
        rows = list(csv.DictReader(open(tmp_path / folder / "episodes.csv")))
        return sorted(({k: v for k, v in r.items() if k not in MEASURED} for r in rows),
                      key=lambda r: (r["policy"], r["world"], r["seed"]))
    serial, parallel = episodes("serial"), episodes("ray")
    assert len(serial) == 2 * 2 * len(policies)
    assert parallel == serial
    assert len({r["cloud_queries"] for r in serial}) > 1      # the policies did differ
    assert (tmp_path / "ray" / "summary.csv").read_text() == (tmp_path / "serial" / "summary.csv").read_text()
    # resumed with Ray: nothing is played again
    before = (tmp_path / "ray" / "episodes.csv").read_text()
    assert main(args + ["--out", str(tmp_path / "ray"), "--workers", "2"]) == 0
    assert (tmp_path / "ray" / "episodes.csv").read_text() == before


def test_workers_without_ray_or_cluster_exit_2_naming_it(tmp_path, monkeypatch, capsys):
    args = ["--policies", "all-cloud", "--worlds", "open_room.yaml", "--seeds", "1", "--quiet", "--workers", "2"]
    with monkeypatch.context() as m:
        m.setitem(sys.modules, "ray", None)                 # as if ray were not installed
        assert main(args + ["--out", str(tmp_path / "a")]) == 2
    assert "ray is not installed" in capsys.readouterr().err
    assert main(args + ["--out", str(tmp_path / "b"), "--address", "127.0.0.1:1"]) == 2
    assert "cannot reach the Ray cluster at 127.0.0.1:1" in capsys.readouterr().err
    monkeypatch.setenv("RAY_ADDRESS", "127.0.0.1:2")
    assert main(args + ["--out", str(tmp_path / "c")]) == 2
    assert "127.0.0.1:2" in capsys.readouterr().err
    assert (tmp_path / "b" / "episodes.csv").read_text().count("\n") == 1    # the header: nothing was played


def test_serial_evaluation_does_not_import_ray(tmp_path):
    code = ("import sys; from offload_nav.cli.evaluate import main; "
            f"rc = main(['--policies', 'all-robot', '--worlds', 'open_room.yaml', '--seeds', '1', "
            f"'--max-episode-time', '3', '--quiet', '--out', {str(tmp_path)!r}]); "
            "assert 'ray' not in sys.modules, 'ray imported'; raise SystemExit(rc)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_a_worker_keeps_its_envs_between_tasks_and_drops_one_that_raised(monkeypatch):
    """play_remote's envs: one per (options, world, range, ranges), reused by the worker's next task, at
    most WORKER_ENVS_KEPT (the least recently used closed); an episode that raises closes its env."""
    from offload_nav.cli import evaluate as ev

    class FakeEnv:
        def __init__(self, world):
            self.world, self.closed = world, False

        def close(self):
            self.closed = True

    made = []
    monkeypatch.setattr(ev, "_WORKER_ENVS", {})
    monkeypatch.setattr(ev, "make_eval_env", lambda world, net_range, ranges, **options: made.append(FakeEnv(world)) or made[-1])
    _, a = ev._worker_env({"max_episode_time": 5}, "a.yaml", 18.0, None)
    _, again = ev._worker_env({"max_episode_time": 5}, "a.yaml", 18.0, None)
    assert again is a and len(made) == 1
    _, other = ev._worker_env({"max_episode_time": 6}, "a.yaml", 18.0, None)     # other options: another env
    assert other is not a
    for k in range(ev.WORKER_ENVS_KEPT):
        ev._worker_env({}, f"w{k}.yaml", 18.0, None)
    assert a.closed and other.closed and len(ev._WORKER_ENVS) == ev.WORKER_ENVS_KEPT

    def failing_play(env, policy, job, *diagnosis):
        raise RuntimeError("episode failed")
    monkeypatch.setattr(ev, "play", failing_play)
    monkeypatch.setattr(ev, "_policy_from", lambda name, blob: type("P", (), {"ranges": None, "map_source": "slam"})())
    with pytest.raises(RuntimeError, match="episode failed"):
        ev.play_remote({}, ("train", "w0.yaml", 18.0, "x", 0), "x", None)
    assert made[2].world == "w0.yaml" and made[2].closed
    assert all(k[1] != "w0.yaml" for k in ev._WORKER_ENVS)
