"""The start of every node: init, build, and a bad start (params, world, policy file) ends cleanly.

A node that cannot start logs one fatal line naming itself and what is wrong, and exits with 1 (a
traceback helps nobody who mistyped a param); roslaunch's ``respawn`` then says it died."""
from __future__ import annotations

import functools
from typing import Callable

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
    try:
        getattr(node, "spin", rospy.spin)()
    except rospy.ROSException:      # a publish() to a topic closed by the shutdown under way
        if not rospy.is_shutdown():
            raise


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
