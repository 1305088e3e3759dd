"""Benches that run a ROS graph: a launch file under its own master on a free port, and its clean stop."""
import multiprocessing
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from pathlib import Path
from queue import Empty

from _common import unpin


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for_master(port: int, launch: subprocess.Popen, timeout: float) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        if launch.poll() is not None:
            raise RuntimeError(f"roslaunch exited with {launch.returncode} before its master came up")
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return
        except OSError:
            time.sleep(0.2)
    raise RuntimeError(f"no ROS master on port {port} within {timeout:.0f} s")


def descendants(pid: int) -> set:
    """(pid, start time) of every live descendant of ``pid``, from /proc."""
    kids = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            stat = Path(f"/proc/{d}/stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()   # state ppid pgrp ... starttime (index 19)
        kids.setdefault(int(fields[1]), []).append((int(d), fields[19]))
    out, todo = set(), [pid]
    while todo:
        for kid in kids.get(todo.pop(), []):
            out.add(kid)
            todo.append(kid[0])
    return out


def running(pid: int, start: str) -> bool:
    """``pid`` is still the process that started at ``start`` and is not a zombie."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return False
    return fields[19] == start and fields[0] not in ("Z", "X")


def stop_launch(proc: subprocess.Popen, family: set) -> None:
    """Stops roslaunch as Ctrl-C does (SIGINT to its process group; it then stops its nodes, SIGTERM
    after 15 s), then ends by pid any of its processes still running: roslaunch starts every node and
    the master in a session of their own, so they are not in its group. ``family``: its descendants."""
    family = family | descendants(proc.pid)
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGINT)
        except ProcessLookupError:
            pass
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    for sig, grace in ((signal.SIGTERM, 5.0), (signal.SIGKILL, 2.0)):
        deadline = time.time() + grace
        while time.time() < deadline and any(running(*p) for p in family):
            time.sleep(0.1)
        left = [p for p in family if running(*p)]
        if not left:
            return
        print(f"[bench] {len(left)} process(es) of roslaunch still running: signal {sig.name} to {[p for p, _ in left]}")
        for pid, _ in left:
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass


def start_launch(launch_text: str, prefix: str, log_path: Path | None = None):
    """Writes ``launch_text`` to a temporary launch file and starts roslaunch with its own master on a
    free loopback port (the benches' nodes unpinned). Returns (process, master URI, environment, log path);
    stop it with :func:`stop_launch`."""
    port = free_port()
    master = f"http://127.0.0.1:{port}"
    env = dict(os.environ, ROS_MASTER_URI=master, ROS_IP="127.0.0.1")
    tmp = Path(tempfile.mkdtemp(prefix=prefix))
    launch_file = tmp / f"{prefix.strip('_')}.launch"
    launch_file.write_text(launch_text)
    log_path = log_path or tmp / "roslaunch.log"
    with open(log_path, "w") as log:
        proc = subprocess.Popen(["roslaunch", "-p", str(port), str(launch_file)], env=env, stdout=log,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True,
                                preexec_fn=unpin)
    try:
        wait_for_master(port, proc, timeout=30.0)
    except RuntimeError:
        stop_launch(proc, set())
        raise
    return proc, master, env, log_path


def measure_under_launch(launch_text: str, prefix: str, listen, listen_args: tuple, timeout: float,
                         start_method: str = "spawn", watch=None, say=print):
    """Runs ``launch_text`` under its own master and ``listen(master_uri, *listen_args, queue)`` in a
    child process, which puts its one result on the queue; returns (result, roslaunch's output).
    ``watch(output)``, called about once a second, may raise to stop early (a node died); so does
    roslaunch or the listener exiting, or no result within ``timeout`` s. On an error the last lines of
    roslaunch's output are printed with ``say``; everything started is stopped in any case."""
    ctx = multiprocessing.get_context(start_method)
    child, family = None, set()
    launch, master, _, log_path = start_launch(launch_text, prefix)
    try:
        queue = ctx.Queue()
        child = ctx.Process(target=listen, args=(master, *listen_args, queue), daemon=True)
        child.start()
        deadline, got = time.time() + timeout, None
        while got is None:
            family |= descendants(launch.pid)        # its nodes, for the clean-up (see stop_launch)
            if launch.poll() is not None:
                raise RuntimeError(f"roslaunch exited early with {launch.returncode}")
            if watch is not None:
                watch(log_path.read_text(errors="replace"))
            if not child.is_alive() and queue.empty():
                raise RuntimeError(f"the listener process died (exit code {child.exitcode})")
            if time.time() > deadline:
                raise RuntimeError(f"no result from the listener within {timeout:.0f} s")
            try:
                got = queue.get(timeout=1.0)
            except Empty:
                pass
        child.join(timeout=10)
        return got, log_path.read_text(errors="replace")
    except Exception:
        tail = log_path.read_text(errors="replace").splitlines()[-30:] if log_path.exists() else []
        say("roslaunch output (last lines):\n    " + "\n    ".join(tail))
        raise
    finally:
        if child is not None and child.is_alive():
            child.terminate()
            child.join(timeout=5)
        stop_launch(launch, family)
        shutil.rmtree(log_path.parent, ignore_errors=True)
