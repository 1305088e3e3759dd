"""The operator's override and the corrections it records (offload_nav.offload.operator), without ROS."""
import json
import math

import pytest

from offload_nav.offload import mdp
from offload_nav.offload.actions import ActionSet, ScanRange
from offload_nav.offload.corrections import CorrectionLog, read_corrections
from offload_nav.offload.operator import (CorrectionRecorder, OperatorCommand, OperatorCommandError,
                                          OperatorOverride, action_index, check_command)

TWO = ActionSet()
THREE = ActionSet([1.2, 4.0, 12.0])


@pytest.mark.parametrize("cmd, words", [
    (OperatorCommand("fly", 10.0), "unknown action 'fly'"),
    (OperatorCommand("", 10.0), "unknown action"),
    (OperatorCommand("cloud", -1.0), "negative"),
    (OperatorCommand("cloud", math.nan), "not finite"),
    (OperatorCommand("cloud", math.inf), "not finite"),
    (OperatorCommand("cloud", 3601.0), "max_override"),
    (OperatorCommand("cloud", "soon"), "not a number"),
    (OperatorCommand("robot", 5.0, "x" * 501), "at most 500"),
])
def test_a_bad_command_is_refused_with_the_reason_and_changes_nothing(cmd, words):
    o = OperatorOverride(max_duration=3600.0)
    o.command(OperatorCommand("robot", 30.0, "keep it on board"), now=0.0)
    with pytest.raises(OperatorCommandError, match=words):
        o.command(cmd, now=1.0)
    held = o.active(2.0)
    assert held == OperatorCommand("robot", 30.0, "keep it on board") and o.until == 30.0
    assert (o.accepted, o.refused) == (1, 1)
    assert isinstance(OperatorCommandError("x"), ValueError)


def test_check_command_normalises_the_action():
    assert check_command(OperatorCommand(" Cloud ", 10, " why ")) == OperatorCommand("cloud", 10.0, "why")


def test_an_override_expires_on_sim_time_and_says_so_once():
    o = OperatorOverride()
    assert o.command(OperatorCommand("cloud", 10.0, "edge ahead"), now=100.0) == "override: cloud for 10 s (edge ahead)"
    assert o.active(109.9).action == "cloud" and o.take_ended() is None
    assert o.remaining(105.0) == pytest.approx(5.0)
    assert o.active(110.0) is None
    assert o.take_ended().startswith("expired") and o.take_ended() is None
    assert o.apply(0, TWO, 111.0) == (0, None)


def test_until_released_holds_until_release():
    o = OperatorOverride()
    o.command(OperatorCommand("robot"), now=0.0)
    assert o.active(1e6).action == "robot" and math.isinf(o.remaining(5.0))
    assert o.command(OperatorCommand("release"), now=7.0).startswith("released robot until released")
    assert o.active(7.0) is None and o.take_ended().startswith("released")
    assert o.command(OperatorCommand("release"), now=8.0) == "released: no override was held"


def test_a_new_command_replaces_the_old_one():
    o = OperatorOverride()
    o.command(OperatorCommand("robot", 30.0), now=0.0)
    assert "replacing robot" in o.command(OperatorCommand("cloud", 5.0), now=1.0)
    assert o.active(5.9).action == "cloud" and o.active(6.0) is None


def test_sim_time_going_back_keeps_what_was_left():
    o = OperatorOverride()
    o.command(OperatorCommand("cloud", 10.0), now=50.0)
    assert o.active(54.0) is not None
    assert o.active(2.0) is not None and o.until == pytest.approx(12.0)     # 10 s from the restart
    assert o.active(12.0) is None


@pytest.mark.parametrize("actions, forced, index", [
    (TWO, "cloud", 1), (TWO, "robot", 0), (THREE, "cloud", 2), (THREE, "robot", 0)])
def test_apply_takes_the_operators_action_and_the_reason_starts_with_operator(actions, forced, index):
    o = OperatorOverride()
    o.command(OperatorCommand(forced, 10.0, "my reason"), now=0.0)
    policy = 1 if forced == "robot" else 0
    choice, prefix = o.apply(policy, actions, now=2.5)
    assert choice == index
    assert prefix == (f"operator: {forced} for 7.5 s more (my reason); the policy chose "
                      f"{actions.name(policy)}")
    same, prefix = o.apply(index, actions, now=3.0)
    assert same == index and prefix.endswith("the policy agrees")


def test_apply_with_a_range_of_its_own_from_the_policy():
    o = OperatorOverride()
    o.command(OperatorCommand("robot"), now=0.0)
    choice, prefix = o.apply(ScanRange(5.0), TWO, now=1.0)
    assert choice == 0 and prefix == "operator: robot until released; the policy chose cloud 5 m"
    assert action_index(ScanRange(5.0), TWO) is None and action_index(ScanRange(12.0), TWO) == 1


def test_robot_without_a_listed_robot_range_is_the_robots_own_scan():
    actions = ActionSet([2.0, 12.0], robot_range=1.2)
    o = OperatorOverride()
    o.command(OperatorCommand("robot"), now=0.0)
    choice, _ = o.apply(1, actions, now=0.5)
    assert choice == ScanRange(1.2) and not actions.plan(choice).offloading
    assert action_index(choice, actions) is None      # not a correction a policy could learn


def state(k):
    return [0.1 * k] * mdp.STATE_SIZE


def test_the_recorder_writes_only_disagreements_and_their_outcomes(tmp_path):
    path = tmp_path / "c" / "corrections.jsonl"
    rec = CorrectionRecorder(CorrectionLog(path), world="open_room.yaml", source="ros",
                             state_names=mdp.STATE_NAMES)
    names = TWO.names()
    assert rec.decision(state(1), "all-robot", 0, [], None, names, 1.0, "no override") is None
    assert rec.decision(state(2), "all-robot", 0, [], 0, names, 2.0, "operator agrees") is None
    assert rec.outcome(0.0, 0) is None and not path.exists()           # nothing pending, nothing written
    cid = rec.decision(state(3), "ddqn", 0, [0.5, 0.2], 1, names, 3.0, "operator: cloud", episode="e/1")
    assert cid and rec.pending == cid
    assert rec.outcome(-0.3, 1, state(4), done=False) == cid and rec.pending is None
    cid2 = rec.decision(state(5), "ddqn", 1, [0.1, 0.9], 0, names, 4.0, "operator: robot", episode="e/1")
    rec.outcome(None, 0, None, done=True)
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    assert [r["type"] for r in lines] == ["correction", "outcome", "correction", "outcome"]
    c = lines[0]
    assert (c["state"], c["policy_action"], c["operator_action"], c["policy_scores"]) == (
        pytest.approx(state(3)), 0, 1, [0.5, 0.2])
    assert (c["world"], c["episode"], c["time"], c["source"], c["action_names"]) == (
        "open_room.yaml", "e/1", 3.0, "ros", names)
    assert c["state_names"] == list(mdp.STATE_NAMES)
    fb = {f.correction["id"]: f for f in read_corrections([path], state_size=mdp.STATE_SIZE, n_actions=2,
                                                            state_names=mdp.STATE_NAMES)}
    assert set(fb) == {cid, cid2}
    assert fb[cid].reward == pytest.approx(-0.3) and fb[cid].collisions == 1 and fb[cid].has_transition
    assert fb[cid2].reward is None and fb[cid2].done and not fb[cid2].has_transition
    assert (rec.corrections, rec.outcomes) == (2, 2)


def test_a_torn_log_keeps_every_complete_line(tmp_path):
    path = tmp_path / "corrections.jsonl"
    rec = CorrectionRecorder(CorrectionLog(path), world="w")
    cid = rec.decision(state(1), "p", 0, [], 1, TWO.names(), 1.0, "r")
    rec.outcome(0.1, 0, state(2))
    with open(path, "ab") as fh:         # a kill in the middle of the next line
        fh.write(b'{"type":"correction","id":"c-torn","state":[0.1,')
    warnings = []
    fb = read_corrections([path], state_size=mdp.STATE_SIZE, warn=warnings.append)
    assert [f.correction["id"] for f in fb] == [cid] and fb[0].reward == pytest.approx(0.1)
    assert len(warnings) == 1 and "torn last line" in warnings[0]
    cid2 = rec.decision(state(3), "p", 1, [], 0, TWO.names(), 2.0, "r")     # the next append starts afresh
    assert {f.correction["id"] for f in read_corrections([path], warn=warnings.append)} == {cid, cid2}


def test_without_a_log_the_recorder_only_counts():
    rec = CorrectionRecorder(None, world="w")
    assert rec.decision(state(1), "p", 0, [], 1, TWO.names(), 1.0, "r") is not None
    assert rec.outcome(0.0, 0) is not None and (rec.corrections, rec.outcomes) == (1, 1)
