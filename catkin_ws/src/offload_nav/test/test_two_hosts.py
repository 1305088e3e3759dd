"""Two hosts: the robot side (master, simulator, robot SLAM, link, fusion) in one network namespace,
cloud_slam in another, joined by a veth pair with an address each; the cloud map crosses between
them. Needs root and iproute2 (network namespaces); skipped without them."""
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
def can_make_netns() -> bool:
    if os.geteuid() != 0 or shutil.which("ip") is None or shutil.which("roslaunch") is None:
        return False
    probe = f"onprobe{os.getpid() % 100000}"
    ok = subprocess.run(["ip", "netns", "add", probe], capture_output=True).returncode == 0
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return ok


needs_netns = pytest.mark.skipif(not can_make_netns(),
                                 reason="needs root, iproute2 network namespaces and the built workspace")


def sh(*args, check=True):
    return subprocess.run(args, check=check, capture_output=True, text=True)


@needs_netns
def test_cloud_slam_on_another_host(tmp_path):
    tag = str(os.getpid() % 100000)
    robot_ns, cloud_ns = f"onr{tag}", f"onc{tag}"
    veth_r, veth_c = f"vr{tag}", f"vc{tag}"
    robot_ip, cloud_ip, port = "10.213.0.1", "10.213.0.2", "11711"
    master = f"http://{robot_ip}:{port}"
    procs = []
    try:
        sh("ip", "netns", "add", robot_ns)
        sh("ip", "netns", "add", cloud_ns)
        sh("ip", "link", "add", veth_r, "type", "veth", "peer", "name", veth_c)
        sh("ip", "link", "set", veth_r, "netns", robot_ns)
        sh("ip", "link", "set", veth_c, "netns", cloud_ns)
        for ns, dev, ip in ((robot_ns, veth_r, robot_ip), (cloud_ns, veth_c, cloud_ip)):
            sh("ip", "-n", ns, "addr", "add", f"{ip}/24", "dev", dev)
            sh("ip", "-n", ns, "link", "set", dev, "up")
            sh("ip", "-n", ns, "link", "set", "lo", "up")

        def start(ns, ip, cmd, log):
            env = dict(os.environ, ROS_MASTER_URI=master, ROS_IP=ip, ROS_LOG_DIR=str(tmp_path / "ros"))
            return subprocess.Popen(["ip", "netns", "exec", ns] + cmd, env=env, stdout=open(log, "w"),
                                    stderr=subprocess.STDOUT, start_new_session=True)
        procs.append(start(robot_ns, robot_ip, ["roslaunch", "-p", port, "offload_nav", "mapping.launch",
                                                "cloud_slam:=false", "link:=auto", "world:=dead_end.yaml"],
                           tmp_path / "robot.log"))
        time.sleep(5.0)
        procs.append(start(cloud_ns, cloud_ip, ["rosrun", "offload_nav", "grid_slam", "__name:=cloud_slam",
                                                "scan:=cloud/scan", "_publish_tf:=false",
                                                "_private_topics:=true", "_map_encoding:=probabilistic"], tmp_path / "cloud.log"))
        check = start(robot_ns, robot_ip, [sys.executable, str(HERE / "two_hosts" / "cloud_map_check.py")],
                      tmp_path / "check.log")
        code = check.wait(timeout=120)
        out = (tmp_path / "check.log").read_text()
        print(out)
        assert code == 0, out + "\n--- robot ---\n" + (tmp_path / "robot.log").read_text()[-3000:] + \
            "\n--- cloud ---\n" + (tmp_path / "cloud.log").read_text()[-3000:]
        assert f"http://{cloud_ip}:" in out, "cloud_slam did not run on the cloud host"
    finally:
        for p in procs:
            try:
                os.killpg(p.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
        for p in procs:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
        # processes left in a namespace would keep it: kill them, then delete the namespaces (and veths)
        for ns in (robot_ns, cloud_ns):
            pids = sh("ip", "netns", "pids", ns, check=False).stdout.split()
            for pid in pids:
                try:
                    os.kill(int(pid), signal.SIGKILL)
                except (ProcessLookupError, ValueError):
                    pass
            sh("ip", "netns", "del", ns, check=False)
