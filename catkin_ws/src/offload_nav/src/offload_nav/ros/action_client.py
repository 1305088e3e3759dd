"""A SimpleActionClient that never misses its own goal's first transitions.

actionlib's SimpleActionClient assigns ``self.gh`` only after ``ActionClient.send_goal`` returns, but
the server's status for the new goal can arrive (on the subscriber's thread) before that: the
transition is then dropped with the red "Got a transition callback on a goal handle that we're not
tracking", and the client misses the goal's ACTIVE. Here sending and assigning are one step that the
transition callbacks wait for. actionlib calls them outside its own locks, so the wait cannot deadlock.
"""
from __future__ import annotations

import threading

import actionlib


class SimpleActionClient(actionlib.SimpleActionClient):
    def __init__(self, ns, ActionSpec):
        self._sending = threading.RLock()
        super().__init__(ns, ActionSpec)

    def send_goal(self, goal, done_cb=None, active_cb=None, feedback_cb=None):
        with self._sending:
            super().send_goal(goal, done_cb, active_cb, feedback_cb)

    def _handle_transition(self, gh):
        with self._sending:
            pass
        super()._handle_transition(gh)
