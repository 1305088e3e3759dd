"""The start of every node: init, build, and a bad start (params, world, policy file) ends cleanly.

A node that cannot start logs one fatal line naming itself and what is wrong, and exits with 1 (a
traceback helps nobody who mistyped a param); roslaunch's ``respawn`` then says it died."""
from __future__ import annotations

from typing import Callable

import rospy

STARTUP_ERRORS: tuple[type[BaseException], ...] = (ValueError, OSError, ImportError)
"""Errors a constructor raises for bad input: ConfigError and WorldError are ValueErrors, a missing
file an OSError, a missing compiled core an ImportError."""


def run_node(name: str, build: Callable[[], object], extra_errors: tuple[type[BaseException], ...] = ()) -> None:
    """``rospy.init_node(name)``, ``build()`` the node, then its ``spin()`` (or ``rospy.spin()``)."""
    rospy.init_node(name)
    try:
        node = build()
    except STARTUP_ERRORS + tuple(extra_errors) as exc:
        who, text = rospy.get_name(), str(exc)
        rospy.logfatal("%s", text if text.startswith(who) else f"{who}: {text}")
        raise SystemExit(1)
    getattr(node, "spin", rospy.spin)()
