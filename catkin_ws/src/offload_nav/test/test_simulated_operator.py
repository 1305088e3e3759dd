"""The scripted operator of the feedback bench, in the fast env: it corrects only what its rule forbids,
through the node's own override, and writes a corrections log train --feedback can read."""
import numpy as np
import pytest

from offload_nav.core.episode import run_episode
from offload_nav.core.policy import Policy
from offload_nav.offload.actions import ActionSet
from offload_nav.offload.corrections import CorrectionLog, read_corrections
from offload_nav.offload.env import EnvConfig, OffloadNavEnv
from offload_nav.offload.mdp import CLOUD, ROBOT, STATE_NAMES, STATE_SIZE
from offload_nav.offload.simulated_operator import EdgeOperator, EdgeOperatorConfig, OperatorInTheLoop

S6 = STATE_NAMES.index("s6_network_edge")


class AlwaysCloud(Policy):
    name = "always-cloud"

    def act(self, observation, info=None):
        return CLOUD


def state(s6):
    x = np.zeros(STATE_SIZE, dtype=np.float32)
    x[S6] = s6
    return x


@pytest.mark.parametrize("ranges", [(), (1.2, 4.0, 12.0)])
def test_the_rule_corrects_only_queries_at_the_edge(ranges):
    op, actions = EdgeOperator(EdgeOperatorConfig(min_edge=0.1)), ActionSet(ranges)
    cloud = actions.n - 1
    assert op.correct(state(-0.5), cloud, actions) == "robot"       # out of range
    assert op.correct(state(0.05), cloud, actions) == "robot"       # the outer band
    assert op.correct(state(0.5), cloud, actions) is None           # well inside: the policy decides
    assert op.correct(state(-0.5), ROBOT, actions) is None          # already on board: nothing to correct


@pytest.fixture(scope="module")
def corrected_run(tmp_path_factory):
    """An always-cloud policy in out_of_range (it leaves the network's range), the operator correcting."""
    path = tmp_path_factory.mktemp("corr") / "log.jsonl"
    env = OffloadNavEnv(EnvConfig(worlds=["out_of_range.yaml"], max_episode_time=60.0))
    policy = AlwaysCloud()
    wrapped = OperatorInTheLoop(env, EdgeOperator(), policy, CorrectionLog(path))
    steps = []
    result = run_episode(wrapped, policy, seed=0, on_step=lambda e, info: steps.append(dict(info)))
    yield wrapped, result, steps, path
    env.close()


def test_the_env_takes_the_operators_action_where_it_corrects(corrected_run):
    wrapped, result, steps, _ = corrected_run
    assert wrapped.corrections > 0, "out_of_range leaves the network: the operator must have corrected"
    assert wrapped.decisions == result.steps == len(steps)
    # the step after a state with s6 < 0.1 was processed on the robot; elsewhere always-cloud's query
    taken = [info["action"] for info in steps]
    assert taken.count(ROBOT) == wrapped.corrections
    assert result.summary["operator_corrections"] == wrapped.corrections
    assert result.summary["cloud_queries"] == result.steps - wrapped.corrections


def test_the_log_holds_each_correction_with_its_outcome(corrected_run):
    wrapped, result, _, path = corrected_run
    feedback = read_corrections([path], state_size=STATE_SIZE, n_actions=2, state_names=STATE_NAMES)
    assert len(feedback) == wrapped.corrections
    for f in feedback:
        assert f.policy_action == CLOUD and f.operator_action == ROBOT
        assert f.state[S6] < 0.1
        assert f.has_transition and np.isfinite(f.reward)
        assert f.correction["source"] == "simulated" and f.correction["world"] == "out_of_range"
        assert f.correction["reason"].startswith("operator: robot")
    assert sum(f.done for f in feedback) <= 1
