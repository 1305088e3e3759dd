"""The start of every node: init, build, and a bad start (params, world, policy file) ends cleanly.

A node that cannot start logs one fatal line naming itself and what is wrong, and exits with 1 (a
traceback helps nobody who mistyped a param); roslaunch's ``respawn`` then says it died."""
from __future__ import annotations

import functools
import os
import signal
import time
from pathlib import Path
from typing import Callable, Optional

import rospy

STARTUP_ERRORS: tuple[type[BaseException], ...] = (ValueError, OSError, ImportError)
"""Errors a constructor raises for bad input: ConfigError and WorldError are ValueErrors, a missing
file an OSError, a missing compiled core an ImportError."""


def run_node(name: str, build: Callable[[], object], extra_errors: tuple[type[BaseException], ...] = ()) -> None:
    """``rospy.init_node(name)``, ``build()`` the node, then its ``spin()`` (or ``rospy.spin()``) until
    shutdown (see :func:`shutdown_safe`)."""
    rospy.init_node(name)
    try:
        node = build()
    except STARTUP_ERRORS + tuple(extra_errors) as exc:
        who, text = rospy.get_name(), str(exc)
        rospy.logfatal("%s", text if text.startswith(who) else f"{who}: {text}")
        raise SystemExit(1)
    except KeyboardInterrupt:       # Ctrl-C while it starts: the node ends, no traceback
        return
    try:
        getattr(node, "spin", rospy.spin)()
    except rospy.ROSException:      # a publish() to a topic closed by the shutdown under way
        if not rospy.is_shutdown():
            raise
    except KeyboardInterrupt:       # Ctrl-C in a node's own loop: rospy is shutting down already
        rospy.signal_shutdown("interrupted")


def shutdown_safe(callback: Callable) -> Callable:
    """A rospy.Timer callback that publishes: at shutdown rospy closes the publishers while a timer may
    still fire, and publish() then raises "publish() to a closed topic". That is the node ending, not an
    error, so it is dropped then (a traceback at every Ctrl-C would hide real ones); raised otherwise."""
    @functools.wraps(callback)
    def guarded(event=None):
        try:
            return callback(event)
        except rospy.ROSException:
            if not rospy.is_shutdown():
                raise
    return guarded


def launch_parent() -> Optional[int]:
    """The pid of the roslaunch that started this process, None when another process did (rosrun, a
    shell, a test)."""
    ppid = os.getppid()
    try:
        words = Path(f"/proc/{ppid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return None
    return ppid if any(os.path.basename(w) == b"roslaunch" for w in words[:2]) else None


def end_launch(wait: float = 30.0) -> bool:
    """Stops the roslaunch that started this node as Ctrl-C would (SIGINT: every node is shut down and
    roslaunch exits 0), and waits up to ``wait`` wall seconds for it to shut this node down too. For a
    ``required`` node that is done: exiting by itself makes roslaunch report a death in red. False
    (nothing done) when no roslaunch started it."""
    parent = launch_parent()
    if parent is None:
        return False
    os.kill(parent, signal.SIGINT)
    deadline = time.monotonic() + wait
    try:
        while not rospy.is_shutdown() and time.monotonic() < deadline:
            time.sleep(0.1)
    except KeyboardInterrupt:       # roslaunch's SIGINT to its nodes: the end asked for
        pass
    return True
