"""Training and evaluation killed with SIGKILL and started again lose nothing and redo nothing.

The CLIs run as real subprocesses and are killed at moments that depend on their progress (after a
checkpoint, in the middle of episodes); the restarted command must finish with every episode exactly
once and, since resumes are exact, the same result as a run that was never interrupted."""
import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from support.reliability_log import record

pytestmark = pytest.mark.reliability

PKG = Path(__file__).resolve().parents[1]
TRAIN = [sys.executable, str(PKG / "scripts" / "train"), "--algo", "ddqn", "--env", "OffloadNav-OpenRoom-v0",
         "--steps", "160", "--warm-start", "1", "--max-episode-time", "12", "--checkpoint-interval", "40",
         "--quiet", "--allow-untrained"]
EVALUATE = [sys.executable, str(PKG / "scripts" / "evaluate"), "--policies", "all-cloud", "heuristic",
            "--worlds", "open_room.yaml", "--seeds", "3", "--max-episode-time", "10", "--quiet"]


def rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def run_until(cmd, ready, timeout=240.0):
    """Starts ``cmd``; SIGKILLs it as soon as ``ready()`` holds. Returns True when it was killed
    (False: it finished first)."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    end = time.monotonic() + timeout
    try:
        while proc.poll() is None:
            if ready():
                proc.send_signal(signal.SIGKILL)
                proc.wait(30)
                return True
            if time.monotonic() > end:
                raise AssertionError(f"{cmd} neither got ready nor finished in {timeout} s")
            time.sleep(0.05)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(30)
    assert proc.returncode == 0, proc.stderr.read().decode(errors="replace")[-3000:]
    return False


def finish(cmd):
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    return out


def episode_keys(csv_rows):
    return [(r["phase"], int(r["episode"])) for r in csv_rows]


def assert_each_once(keys):
    for phase in {p for p, _ in keys}:
        got = sorted(e for p, e in keys if p == phase)
        assert got == list(range(len(got))), f"{phase} episodes lost or repeated: {got}"


def test_training_killed_three_times_resumes_to_the_uninterrupted_result(tmp_path):
    straight = tmp_path / "straight"
    finish(TRAIN + ["--out", str(straight)])
    reference = rows(straight / "episodes.csv")

    out = tmp_path / "killed"
    cmd = TRAIN + ["--out", str(out)]
    ckpt = out / "checkpoint.pt"
    kills, lost = 0, 0
    for after_rows in (3, 6, 9):        # each kill lands after a checkpoint, with episodes logged past it
        def ready():
            if not (ckpt.exists() and (out / "episodes.csv").exists()):
                return False
            return len((out / "episodes.csv").read_text().splitlines()) > after_rows
        if run_until(cmd, ready):
            kills += 1
            # never half-written: the checkpoint left behind loads (weights-only) every time
            state = torch.load(ckpt, weights_only=True)
            assert state["counters"]["global_step"] > 0
    assert kills >= 2, "training finished before it could be killed: make the run longer"
    finish(cmd)
    got = rows(out / "episodes.csv")
    keys = episode_keys(got)
    assert_each_once(keys)
    lost = abs(len(got) - len(reference))
    # exact resumes: the same episodes, returns and final network as the run never killed
    assert keys == episode_keys(reference)
    assert [r["episode_return"] for r in got] == [r["episode_return"] for r in reference]
    a = torch.load(out / "policy.pt", weights_only=True)["state_dict"]
    b = torch.load(straight / "policy.pt", weights_only=True)["state_dict"]
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    record("training_sigkill_resume", faults=kills, runs=1, crashes=0, lost=lost)


def test_evaluation_killed_resumes_without_redoing_or_losing_episodes(tmp_path):
    straight = tmp_path / "straight"
    finish(EVALUATE + ["--out", str(straight)])
    reference = {(r["policy"], r["seed"]): r for r in rows(straight / "episodes.csv")}

    out = tmp_path / "killed"
    cmd = EVALUATE + ["--out", str(out)]
    kills = 0
    seen_before_kill = []
    for after_rows in (1, 3):
        def ready():
            p = out / "episodes.csv"
            return p.exists() and len(p.read_text().splitlines()) > after_rows
        if run_until(cmd, ready):
            kills += 1
            seen_before_kill.append(len(rows(out / "episodes.csv")))
    assert kills >= 1, "evaluation finished before it could be killed"
    # a kill in the middle of writing: a torn last line is dropped and that episode played again
    with open(out / "episodes.csv", "a") as fh:
        fh.write("train,all-cloud,open_room.yaml,2,Tr")
    finish(cmd)
    got = rows(out / "episodes.csv")
    keys = [(r["policy"], r["seed"]) for r in got]
    assert len(keys) == len(set(keys)) == len(reference), keys
    lost = len(set(reference) - set(keys))
    for k in keys:              # same seeds, same episodes: nothing redone differently, nothing lost
        for field in ("success", "time_to_goal", "cloud_queries", "scan_computation"):
            assert got[keys.index(k)][field] == reference[k][field], (k, field)
    lines = (out / "trajectories.jsonl").read_text().splitlines()
    assert len(lines) >= len(reference)
    assert (out / "summary.csv").exists() and len(rows(out / "summary.csv")) == 2
    record("evaluation_sigkill_resume", faults=kills + 1, runs=1, crashes=0, lost=lost)


def test_torn_training_log_is_repaired_on_resume(tmp_path):
    from offload_nav.cli.train import EpisodeLog
    path = tmp_path / "episodes.csv"
    header = ",".join(EpisodeLog.FIELDS) + "\n"
    body = "".join(f"train,{i},{i}.0,5,{5 * (i + 1)},0.1,0.2,True,3.0,1,100,0,open_room\n" for i in range(4))
    path.write_text(header + body + "train,4,4.0,5")          # a row torn by a kill
    log = EpisodeLog(path, {"episodes": 2, "warm_episodes": 0})
    assert [r["episode"] for r in rows(path)] == ["0", "1"]   # the checkpoint covered two episodes
    assert log.dropped == 3 and path.read_text().endswith("\n")
    EpisodeLog(path, {"episodes": 2, "warm_episodes": 0})
    assert [r["episode"] for r in rows(path)] == ["0", "1"]   # idempotent
