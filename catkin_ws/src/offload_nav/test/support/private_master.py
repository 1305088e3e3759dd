"""A ROS master of a test's own, on a free port, for tests that start nodes as processes."""
import contextlib
import os
import shutil
import socket
import subprocess
import time

import pytest

needs_ros = pytest.mark.skipif(shutil.which("rosmaster") is None or "ROS_PACKAGE_PATH" not in os.environ,
                               reason="these tests need the built workspace: run them with `make test`")


@contextlib.contextmanager
def private_master(**env_extra):
    """Starts ``rosmaster --core`` on a free port; yields the environment that points at it
    (ROS_MASTER_URI, ROS_IP and ``env_extra``); stops it afterwards."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_IP="127.0.0.1", **env_extra)
    proc = subprocess.Popen(["rosmaster", "--core", "-p", str(port)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 30
        while True:
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            if proc.poll() is not None or time.time() > deadline:
                raise RuntimeError(f"rosmaster on port {port} did not come up (exit {proc.poll()})")
            time.sleep(0.1)
        yield env
    finally:
        proc.terminate()
        proc.wait(timeout=10)
