"""sweep: the grid's bad input, the table's means and standard errors, resume, and a tiny sweep on a two-node
Ray cluster that loses a worker mid-trial and still ends with every trial exactly once."""
import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from offload_nav.cli import sweep

PKG = Path(__file__).resolve().parents[1]
SWEEP = [sys.executable, str(PKG / "scripts" / "sweep")]
GRID = ["--algos", "dqn", "ppo", "--priorities", "balance", "--seeds", "2", "--worlds", "open_room.yaml",
        "--steps", "100", "--eval-seeds", "1", "--max-episode-time", "6", "--warm-start", "1",
        "--allow-untrained"]


@pytest.mark.parametrize("flag,value", [("--algos", "sac"), ("--priorities", "speed"), ("--worlds", "nowhere.yaml"),
                                        ("--env", "OffloadNav-Nowhere-v0"), ("--seeds", "-1"),
                                        ("--steps", "0")])
def test_bad_grid_input_exits_2_naming_it(tmp_path, capsys, flag, value):
    with pytest.raises(SystemExit) as exc:
        sweep.main([flag, value, "--out", str(tmp_path)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert flag in err and value in err, err
    assert not (tmp_path / "trials").exists()


def test_a_world_without_a_network_is_refused(tmp_path, capsys):
    world = tmp_path / "no_net.yaml"
    world.write_text((PKG / "worlds" / "open_room.yaml").read_text().split("network:")[0])
    with pytest.raises(SystemExit) as exc:
        sweep.main(["--worlds", str(world), "--out", str(tmp_path / "out")])
    assert exc.value.code == 2 and "no 'network' section" in capsys.readouterr().err


def fake_results(out: Path, argv: list, figures) -> list:
    """Commits a result.json for every trial of the grid ``argv``, with ``figures(trial)`` as its figures."""
    args = sweep.parse_args(argv + ["--out", str(out)])
    trials = sweep.plan_trials(args)
    for t in trials:
        spec = sweep.trial_spec(args, t)
        sweep.commit(out, {"format": sweep.RESULT_FORMAT, "version": sweep.RESULT_VERSION, "trial": t.id,
                           "spec": {k: spec[k] for k in sweep.SPEC_KEYS}, "figures": figures(t), "episodes": [],
                           "wall_s": 1.0, "policy": b"not a policy".hex()})
    return trials


def test_table_is_mean_and_standard_error_over_seeds(tmp_path):
    def figures(t):
        return {"success_rate": [1.0, 0.0, 1.0][t.seed], "cloud_queries": 2.0 * (t.seed + 1),
                "scan_computation": 100.0 if t.algo == "dqn" else 300.0,
                "time_to_goal": [40.0, None, 44.0][t.seed], "collisions": 0.0, "return": -1.0 * t.seed}
    trials = fake_results(tmp_path, ["--algos", "dqn", "ppo", "--seeds", "3", "--worlds", "open_room.yaml"], figures)
    results = {t.id: json.loads(sweep.result_path(tmp_path, t).read_text()) for t in trials}
    del results["ppo-balance-open_room-s2"]
    rows = sweep.summarise(trials, results)
    assert [(r["algo"], r["seeds"], r["missing"]) for r in rows] == [("dqn", "0 1 2", ""), ("ppo", "0 1", "2")]
    dqn, ppo = rows
    assert dqn["success_rate"] == pytest.approx(2 / 3)
    assert dqn["success_rate_se"] == pytest.approx(math.sqrt(1 / 3) / math.sqrt(3))   # sample sd / sqrt(n)
    assert dqn["cloud_queries"] == 4.0 and dqn["cloud_queries_se"] == pytest.approx(2 / math.sqrt(3))
    assert dqn["time_to_goal"] == 42.0 and dqn["time_to_goal_se"] == pytest.approx(2.0)   # failures left out
    assert ppo["scan_computation"] == 300.0 and ppo["scan_computation_se"] == 0.0
    assert ppo["success_rate"] == 0.5 and ppo["time_to_goal"] == 40.0 and ppo["time_to_goal_se"] == 0.0
    assert dqn["return"] == -1.0 and ppo["return"] == -0.5
    md = sweep.write_summary(tmp_path, rows, eval_seeds=3)
    assert "| dqn | balance | open_room.yaml | 0 1 2 | 0.667 ± 0.33 |" in md
    assert "| ppo | balance | open_room.yaml | 0 1 (missing 2) |" in md
    table = list(csv.DictReader(open(tmp_path / "summary.csv")))
    assert [r["trials"] for r in table] == ["3", "2"] and float(table[0]["time_to_goal_se"]) == pytest.approx(2.0)
    sweep.plot_sweep(tmp_path, rows)
    assert (tmp_path / "sweep.png").stat().st_size > 0


def test_finished_sweep_starts_no_ray_and_rewrites_no_result(tmp_path):
    """Every trial has its result: the run only tabulates. It would exit 2 if it tried to reach the
    (unreachable) cluster, and it must not even import ray."""
    out = tmp_path / "sweep"
    trials = fake_results(out, GRID, lambda t: {m: float(t.seed) for m in sweep.METRICS})
    before = {t.id: sweep.result_path(out, t).stat().st_mtime_ns for t in trials}
    code = ("import sys; from offload_nav.cli.sweep import main; rc = main(sys.argv[1:]); "
            "assert 'ray' not in sys.modules, 'ray imported'; raise SystemExit(rc)")
    proc = subprocess.run([sys.executable, "-c", code, *GRID, "--out", str(out), "--address", "127.0.0.1:1"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "4 of 4 trials already done" in proc.stderr
    assert {t.id: sweep.result_path(out, t).stat().st_mtime_ns for t in trials} == before
    assert "| dqn | balance | open_room.yaml | 0 1 |" in (out / "summary.md").read_text()
    assert (out / "sweep.png").stat().st_size > 0


def test_results_of_other_settings_are_refused(tmp_path, capsys):
    fake_results(tmp_path, GRID, lambda t: {m: 0.0 for m in sweep.METRICS})
    argv = [a if a != "100" else "200" for a in GRID]      # --steps 200 into a folder of --steps 100
    assert sweep.main(argv + ["--out", str(tmp_path), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "result.json was made with steps 100" in err and "200" in err


def trials_in_progress(out: Path):
    """(trial folder, worker pid) of the trials running now: started (worker.pid) and not committed."""
    running = []
    for pid_file in sorted((out / "trials").glob("*/worker.pid")):
        folder = pid_file.parent
        try:
            pid = int(pid_file.read_text())
            os.kill(pid, 0)
        except (OSError, ValueError):
            continue
        if not (folder / "result.json").exists():
            running.append((folder, pid))
    return running


@pytest.mark.reliability
def test_sweep_on_two_nodes_survives_a_killed_worker(tmp_path, monkeypatch):
    from ray.cluster_utils import Cluster

    from support.reliability_log import record
    # the nodes' workers import this offload_nav (the tests put src/ on sys.path only)
    import offload_nav
    root = str(Path(offload_nav.__file__).resolve().parents[1])
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([root, os.environ.get("PYTHONPATH", "")]))
    out = tmp_path / "sweep"
    cmd = SWEEP + GRID + ["--out", str(out)]
    cluster, proc = Cluster(), None
    try:
        for _ in range(2):
            cluster.add_node(num_cpus=1, include_dashboard=False, object_store_memory=100 * 1024 * 1024)
        cluster.wait_for_nodes()
        proc = subprocess.Popen(cmd + ["--address", cluster.address], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        killed, end = None, time.monotonic() + 150
        while killed is None and proc.poll() is None and time.monotonic() < end:
            for folder, pid in trials_in_progress(out):
                rows = (folder / "episodes.csv").read_text().count("\n") if (folder / "episodes.csv").exists() else 0
                if rows >= 2:            # mid-training: the header and a finished episode
                    os.kill(pid, signal.SIGKILL)
                    killed = folder
                    break
            time.sleep(0.05)
        stdout, stderr = proc.communicate(timeout=240)
        assert killed is not None, f"no trial was caught running (rc {proc.returncode}):\n{stderr[-3000:]}"
        assert proc.returncode == 0, stderr[-3000:]

        # the killed trial ran again (a second attempt, another worker), and was committed once
        attempts = [json.loads(line) for line in (killed / "attempts.log").read_text().splitlines()]
        assert len(attempts) == 2 and attempts[0]["pid"] != attempts[1]["pid"], attempts
        # and its training log has each episode once (the retry started over or resumed; nothing twice)
        train_rows = list(csv.DictReader(open(killed / "episodes.csv")))
        for phase in {r["phase"] for r in train_rows}:
            got = [int(r["episode"]) for r in train_rows if r["phase"] == phase]
            assert got == list(range(len(got))), (phase, got)
        progress = [line for line in stderr.splitlines() if line.startswith("sweep: [")]
        ids = [line.split()[2] for line in progress]
        assert sorted(ids) == sorted(t.id for t in sweep.plan_trials(sweep.parse_args(GRID))), progress
        # the table: every configuration, every seed, one trial each
        table = list(csv.DictReader(open(out / "summary.csv")))
        assert [(r["algo"], r["priority"], r["world"], r["trials"], r["seeds"], r["missing"]) for r in table] == \
            [("dqn", "balance", "open_room.yaml", "2", "0 1", ""), ("ppo", "balance", "open_room.yaml", "2", "0 1", "")]
        for r in table:
            assert 0.0 <= float(r["success_rate"]) <= 1.0 and float(r["scan_computation"]) > 0, r
        results = sorted(out.glob("trials/*/result.json"))
        assert len(results) == 4 and not list(out.glob("trials/*/.result.json.*"))
        for path in results:
            result = json.loads(path.read_text())
            assert len(result["episodes"]) == 1 and result["trial"] == path.parent.name
        assert (out / "sweep.png").stat().st_size > 0 and "4/4 trials" in stdout

        # again: everything is done, nothing runs
        mtimes = [p.stat().st_mtime_ns for p in results]
        again = subprocess.run(cmd + ["--address", cluster.address], capture_output=True, text=True, timeout=120)
        assert again.returncode == 0 and "4 of 4 trials already done" in again.stderr, again.stderr[-2000:]
        assert [p.stat().st_mtime_ns for p in results] == mtimes
        assert len((killed / "attempts.log").read_text().splitlines()) == 2
        record("sweep_killed_worker", faults=1, runs=len(results), lost=0)
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait(30)
        cluster.shutdown()


def test_a_failed_trial_is_named_by_its_own_exception():
    class TaskError(Exception):          # as Ray's RayTaskError: its text is Ray's banner, .cause the trial's
        def __init__(self, cause):
            super().__init__("ray::run_trial() (pid=1, ip=10.0.0.1)\n  Traceback ...")
            self.cause = cause
    assert sweep.failure(TaskError(RuntimeError("train --algo dqn exited 2"))) == \
        "RuntimeError: train --algo dqn exited 2"
    assert sweep.failure(ValueError("worker died\nmore")) == "ValueError: worker died"


def test_an_unreachable_cluster_exits_2_naming_it(tmp_path, capsys):
    assert sweep.main(GRID + ["--out", str(tmp_path), "--address", "127.0.0.1:1", "--quiet"]) == 2
    assert "cannot reach the Ray cluster at 127.0.0.1:1" in capsys.readouterr().err
    assert not list(tmp_path.glob("trials/*/result.json"))
