"""A quiet console: pybullet's own lines dropped (nothing else), Ctrl-C ends CLIs and nodes without a
traceback, and a node that is done stops the roslaunch that started it as Ctrl-C would."""
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from support.private_master import needs_ros, private_master

PKG = Path(__file__).resolve().parents[1]


def python(code: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=120, **kwargs)


def test_making_and_stepping_an_env_prints_no_pybullet_lines():
    proc = python("""
        from offload_nav.offload.env import make_env
        env = make_env("OffloadNav-OpenRoom-v0")
        env.reset(seed=0)
        print("after the env")
    """)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == "after the env\n"
    assert "pybullet build time" not in proc.stderr and "argv[0]=" not in proc.stderr


def test_the_silencer_drops_only_pybullets_lines_and_keeps_errors():
    proc = python("""
        import os
        from offload_nav.sim.quiet_c import bullet_chatter_dropped
        with bullet_chatter_dropped():
            os.write(1, b"pybullet build time: Jan 1 2000\\n")
            os.write(2, b"argv[0]=\\n")
            os.write(1, b"a line of its own\\n")
            print("a print inside")
        print("a print after", flush=True)
        with bullet_chatter_dropped():
            os.write(2, b"what it said before failing\\n")
            raise RuntimeError("the connect failed")
    """)
    assert proc.returncode == 1
    assert proc.stdout == "a print after\n"
    for kept in ("a line of its own", "a print inside", "what it said before failing", "Traceback",
                 "RuntimeError: the connect failed"):
        assert kept in proc.stderr, proc.stderr
    assert "pybullet build time" not in proc.stderr and "argv[0]=" not in proc.stderr


def test_ctrl_c_ends_train_with_one_line_and_130(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, str(PKG / "scripts" / "train"), "--algo", "ddqn", "--env",
                             "OffloadNav-OpenRoom-v0", "--steps", "5000", "--warm-start", "1", "--max-episode-time",
                             "6", "--out", str(out), "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None and \
            (not (out / "episodes.csv").exists() or "train," not in (out / "episodes.csv").read_text()):
        time.sleep(0.2)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    assert stderr.strip().splitlines()[-1].startswith("train: interrupted: started again"), stderr


@pytest.fixture
def master(tmp_path):
    with private_master(ROS_LOG_DIR=str(tmp_path / "roslog")) as env:
        yield env


@needs_ros
def test_ctrl_c_ends_the_simulator_and_the_agent_without_a_traceback(master):
    # the simulator's own loop publishes the clock and scans; the agent's timer publishes its decisions
    env = dict(master)
    subprocess.run(["rosparam", "set", "/use_sim_time", "true"], env=env, check=True, timeout=30)
    nodes = {name: subprocess.Popen([str(PKG / "scripts" / name), f"__name:={name}", *params], env=env,
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for name, params in (("jackal_sim", ["_world:=open_room.yaml"]),
                                  ("offload_agent", ["_policy:=heuristic"]))}
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            topics = subprocess.run(["rostopic", "list"], env=env, capture_output=True, text=True, timeout=30).stdout
            if "/offload_agent/decision" in topics and "/clock" in topics:
                break
            time.sleep(0.5)
        time.sleep(3.0)      # running: decisions and scans flow
        for proc in nodes.values():
            assert proc.poll() is None, proc.communicate()
            proc.send_signal(signal.SIGINT)
        for name, proc in nodes.items():
            stdout, stderr = proc.communicate(timeout=60)
            assert "Traceback" not in stdout + stderr, f"{name}:\n{stdout}\n{stderr}"
    finally:
        for proc in nodes.values():
            if proc.poll() is None:
                proc.kill()


def test_end_launch_interrupts_a_roslaunch_parent_and_nothing_else(tmp_path):
    # a stand-in parent named roslaunch: the node's helper sends it SIGINT and waits for its own shutdown
    fake = tmp_path / "roslaunch"
    fake.write_text(textwrap.dedent(f"""
        import signal, subprocess, sys, time
        child = subprocess.Popen([sys.executable, "-c", {CHILD!r}])
        try:
            child.wait(timeout=60)
            print("no SIGINT")
        except KeyboardInterrupt:
            print("SIGINT")
            child.send_signal(signal.SIGINT)     # as roslaunch stops its nodes
            child.wait(timeout=60)
        print("child", child.returncode)
    """))
    proc = subprocess.run([sys.executable, str(fake)], capture_output=True, text=True, timeout=120)
    assert proc.stdout.split() == ["SIGINT", "child", "0"], proc.stdout + proc.stderr
    # a process not started by roslaunch (this test's python): nothing sent
    proc = python("from offload_nav.ros.startup import end_launch; print(end_launch())")
    assert proc.stdout.strip() == "False", proc.stderr


CHILD = """
import sys
from offload_nav.ros import startup
assert startup.launch_parent() is not None
sys.exit(0 if startup.end_launch(wait=30.0) else 1)
"""
