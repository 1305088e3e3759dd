"""offload_nav.ros.action_client: a goal's status that arrives before send_goal returns is not lost."""
import threading

import actionlib
from actionlib.action_client import CommState
from actionlib.simple_action_client import SimpleGoalState

from offload_nav.ros.action_client import SimpleActionClient


class Handle:
    def get_comm_state(self):
        return CommState.ACTIVE


class FastServer:
    """An ActionClient whose server answers at once: the new goal's ACTIVE reaches the transition
    callback on another thread while send_goal has not returned yet."""
    ns = "move_base"

    def send_goal(self, goal, transition_cb=None, feedback_cb=None):
        gh = Handle()
        self.status_thread = threading.Thread(target=transition_cb, args=(gh,))
        self.status_thread.start()
        self.status_thread.join(0.2)
        return gh


def client_of(cls, monkeypatch, errors):
    client = cls.__new__(cls)       # no master: only the goal-tracking part is exercised
    if cls is SimpleActionClient:
        client._sending = threading.RLock()
    client.action_client = FastServer()
    client.gh = None
    client.simple_state = SimpleGoalState.DONE
    monkeypatch.setattr("rospy.logerr", lambda *a, **k: errors.append(a))
    return client


def send(client):
    active = []
    client.send_goal("goal", active_cb=lambda: active.append(True))
    client.action_client.status_thread.join(5.0)
    return active


def test_the_first_transition_of_a_fast_server_is_taken(monkeypatch):
    errors = []
    client = client_of(SimpleActionClient, monkeypatch, errors)
    assert send(client) == [True]
    assert client.simple_state == SimpleGoalState.ACTIVE and errors == []


def test_actionlibs_own_client_drops_it(monkeypatch):
    # the race this module closes (if actionlib fixes it, this fails and the subclass can go)
    errors = []
    client = client_of(actionlib.SimpleActionClient, monkeypatch, errors)
    assert send(client) == []
    assert client.simple_state == SimpleGoalState.PENDING
    assert "not tracking" in errors[0][0]
