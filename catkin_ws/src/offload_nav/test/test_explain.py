"""Explanations (offload/explain.py): gradient x input on hand-made ReLU networks checked against values
computed by hand, both ReLU branches, the features shown and their order, the margin, the phrases,
rule-based policies' rules, and the shipped policy files (numpy gradient against torch autograd)."""
import math

import numpy as np
import pytest

from offload_nav.agents.policy_io import TorchPolicy
from offload_nav.offload import mdp
from offload_nav.offload.baselines import LearnedPolicy, make_policy
from offload_nav.offload.explain import (Explanation, FeatureAttribution, attribution, explain_decision,
                                         feature_text, network_layers)
from offload_nav.offload.mdp import STATE_NAMES, StateConfig

I = {n: i for i, n in enumerate(STATE_NAMES)}


def state(**values) -> np.ndarray:
    x = np.zeros(len(STATE_NAMES))
    for k, v in values.items():
        x[I[k]] = v
    return x


def hand_net(bias: bool = False) -> list:
    """9 -> 2 ReLU -> 2 (robot, cloud), no biases unless asked:
    h0 = s4 + 2 s6 + 0.5 known,  h1 = 5 s1 - staleness;  robot = 0.2 h0 + 5 h1,  cloud = h0."""
    w1 = np.zeros((2, 9))
    w1[0, I["s4_goal_distance"]], w1[0, I["s6_network_edge"]], w1[0, I["known_fraction_near"]] = 1.0, 2.0, 0.5
    w1[1, I["s1_front_range"]], w1[1, I["cloud_staleness"]] = 5.0, -1.0
    w2 = np.array([[0.2, 5.0], [1.0, 0.0]])
    b1, b2 = (np.array([0.1, 0.0]), np.array([0.0, 0.3])) if bias else (np.zeros(2), np.zeros(2))
    return [(w1, b1), (w2, b2)]


# the docs' example state (docs/nodes.md): goal 9.8 m ahead, map around unknown, link strong, no cloud map yet
CLOUD_STATE = dict(s1_front_range=0.1, s4_goal_distance=0.392, s6_network_edge=0.7,
                   known_fraction_near=0.12, cloud_staleness=1.0)


def test_gradient_x_input_equals_the_hand_value_with_the_second_unit_inactive():
    x = state(**CLOUD_STATE)
    # h1 = 5 * 0.1 - 1 = -0.5 < 0: inactive, so s1 (weight 5) and the staleness contribute nothing
    h0 = 0.392 + 2 * 0.7 + 0.5 * 0.12
    cloud = attribution(hand_net(), x, 1)
    expected = state(s4_goal_distance=0.392, s6_network_edge=1.4, known_fraction_near=0.06)
    np.testing.assert_allclose(cloud, expected, atol=1e-12)
    assert cloud[I["s1_front_range"]] == 0.0 and cloud[I["cloud_staleness"]] == 0.0
    robot = attribution(hand_net(), x, 0)
    np.testing.assert_allclose(robot, 0.2 * expected, atol=1e-12)
    # bias-free: complete, the attributions sum to the score
    assert math.isclose(cloud.sum(), h0, abs_tol=1e-12) and math.isclose(robot.sum(), 0.2 * h0, abs_tol=1e-12)


def test_gradient_x_input_with_both_units_active():
    x = state(**{**CLOUD_STATE, "cloud_staleness": 0.1})      # h1 = 0.5 - 0.1 = 0.4: active
    robot = attribution(hand_net(), x, 0)
    # d robot / dx = 0.2 W1[0] + 5 W1[1]
    expected = state(s1_front_range=5 * 5 * 0.1, cloud_staleness=5 * -1 * 0.1, s4_goal_distance=0.2 * 0.392,
                     s6_network_edge=0.2 * 1.4, known_fraction_near=0.2 * 0.06)
    np.testing.assert_allclose(robot, expected, atol=1e-12)
    h0, h1 = 0.392 + 1.4 + 0.06, 0.4
    assert math.isclose(robot.sum(), 0.2 * h0 + 5 * h1, abs_tol=1e-12)
    # a baseline: the same gradient times (x - baseline)
    base = state(s1_front_range=0.05)
    np.testing.assert_allclose(attribution(hand_net(), x, 0, baseline=base),
                               expected - state(s1_front_range=25 * 0.05), atol=1e-12)


def test_biases_shift_the_score_not_the_gradient():
    x = state(**CLOUD_STATE)
    np.testing.assert_allclose(attribution(hand_net(bias=True), x, 1), attribution(hand_net(), x, 1), atol=1e-12)
    e = explain_decision(hand_net(bias=True), x)
    h0 = 0.392 + 1.4 + 0.06 + 0.1
    assert e.scores == pytest.approx([0.2 * h0, h0 + 0.3])
    # the rest of the score is the biases along the active path: 0.1 through h0, then + 0.3
    assert sum(attribution(hand_net(bias=True), x, 1)) == pytest.approx(e.scores[1] - 0.1 - 0.3)


def test_the_top_features_their_order_the_margin_and_the_text():
    x = state(**CLOUD_STATE)
    e = explain_decision(hand_net(), x)
    assert isinstance(e, Explanation) and e.action_name == "cloud"
    h0 = 0.392 + 1.4 + 0.06
    assert e.scores == pytest.approx([0.2 * h0, h0]) and e.margin == pytest.approx(0.8 * h0)
    assert [f.name for f in e.features] == ["s6_network_edge", "s4_goal_distance", "known_fraction_near"]
    assert all(isinstance(f, FeatureAttribution) for f in e.features)
    assert [f.attribution for f in e.features] == pytest.approx([1.4, 0.392, 0.06])
    assert [f.value for f in e.features] == pytest.approx([0.7, 0.392, 0.12])
    assert e.text == ("cloud: link strong (edge 0.7), goal 9.8 m ahead, map ahead unknown (known 0.12) "
                      f"(margin {0.8 * h0:.2f})")
    # the robot wins once the cloud map is fresh and h1 wakes up: s1 pushed it most
    e = explain_decision(hand_net(), state(**{**CLOUD_STATE, "cloud_staleness": 0.1}))
    assert e.action_name == "robot" and [f.name for f in e.features] == \
        ["s1_front_range", "s6_network_edge", "s4_goal_distance"]
    assert e.text.startswith("robot: nothing within 1.2 m ahead, link strong (edge 0.7), goal 9.8 m ahead")
    assert e.margin == pytest.approx((0.2 * h0 + 5 * 0.4) - h0)
    assert len(explain_decision(hand_net(), x, top=1).features) == 1


def test_fewer_positive_contributions_than_three_fill_with_the_largest_magnitudes():
    # cloud = relu(s4 - s2 - 0.1 s3); robot = 0: only s4 pushes the cloud up
    w1 = np.zeros((1, 9))
    w1[0, I["s4_goal_distance"]], w1[0, I["s2_speed"]], w1[0, I["s3_temperature"]] = 1.0, -1.0, -0.1
    layers = [(w1, np.zeros(1)), (np.array([[0.0], [1.0]]), np.zeros(2))]
    x = state(s4_goal_distance=0.8, s2_speed=0.25, s3_temperature=0.3, s6_network_edge=0.9)
    e = explain_decision(layers, x, action_names=["here", "there"])
    assert e.action_name == "there" and e.margin == pytest.approx(0.8 - 0.25 - 0.03)
    assert [f.name for f in e.features] == ["s4_goal_distance", "s2_speed", "s3_temperature"]
    assert [f.attribution for f in e.features] == pytest.approx([0.8, -0.25, -0.03])
    assert e.text == ("there: goal 20.0 m ahead, despite moving at 0.5 m/s, despite 7.5 deg C above the "
                      "optimal temperature (margin 0.52)")


@pytest.mark.parametrize("name,value,others,text", [
    ("s4_goal_distance", 0.392, {}, "goal 9.8 m ahead"),
    ("s4_goal_distance", 0.392, {"s5_goal_angle": 0.5}, "goal 9.8 m to the left"),
    ("s4_goal_distance", 0.392, {"s5_goal_angle": -0.4}, "goal 9.8 m to the right"),
    ("s4_goal_distance", 0.392, {"s5_goal_angle": 0.95}, "goal 9.8 m behind"),
    ("s4_goal_distance", 1.0, {}, "goal 25 m or more ahead"),
    ("s5_goal_angle", 0.25, {}, "goal to the left (45 deg)"),
    ("known_fraction_near", 0.12, {}, "map ahead unknown (known 0.12)"),
    ("known_fraction_near", 0.5, {}, "map ahead partly known (known 0.5)"),
    ("known_fraction_near", 0.9, {}, "map ahead known (known 0.9)"),
    ("s6_network_edge", 0.7, {}, "link strong (edge 0.7)"),
    ("s6_network_edge", 0.25, {}, "link weak (edge 0.25)"),
    ("s6_network_edge", 0.08, {}, "near the network edge (edge 0.08)"),
    ("s6_network_edge", -0.3, {}, "out of network range"),
    ("s1_front_range", 0.075, {}, "obstacle 0.9 m ahead"),
    ("s1_front_range", 0.1, {}, "nothing within 1.2 m ahead"),
    ("s1_front_range", 1.0, {}, "nothing within 12 m ahead"),
    ("cloud_staleness", 0.4, {}, "cloud map 12 s old"),
    ("cloud_staleness", 1.0, {}, "no cloud map yet"),
    ("s2_speed", 0.25, {}, "moving at 0.5 m/s"),
    ("s2_speed", -0.1, {}, "backing off at 0.2 m/s"),
    ("s2_speed", 0.0, {}, "stopped"),
    ("s3_temperature", -0.2, {}, "5.0 deg C below the optimal temperature"),
    ("s3_temperature", 0.0, {}, "at the optimal temperature"),
    ("information_gain", 0.32, {}, "map gained 3.2 m^2 this step"),
    ("information_gain", 0.0, {}, "no new map this step"),
])
def test_the_phrases(name, value, others, text):
    x = state(**{name: value, **others})
    assert feature_text(name, value, StateConfig(), x) == text


def test_the_phrases_follow_the_state_config():
    c = StateConfig(goal_distance_scale=50.0, staleness_scale=60.0, max_laser_range=20.0)
    assert feature_text("s4_goal_distance", 0.392, c) == "goal 19.6 m away"
    assert feature_text("cloud_staleness", 0.5, c) == "cloud map 30 s old"
    assert feature_text("s1_front_range", 0.05, c) == "obstacle 1 m ahead"
    assert explain_decision(hand_net(), state(**CLOUD_STATE), config=c).features[1].text == "goal 19.6 m ahead"


@pytest.mark.parametrize("name,info,action,text", [
    ("all-robot", None, "robot", "robot: always robot"),
    ("all-cloud", None, "cloud", "cloud: always cloud"),
    ("oracle", {"true_front_range": 3.0}, "cloud", "cloud: obstacle ahead at 3.00 m: beyond the robot's range"),
    ("oracle-range", {"true_front_range": 0.4}, "robot 0.9 m", "robot 0.9 m: obstacle ahead at 0.40 m: robot scan of 0.90 m"),
    ("heuristic", None, "cloud", "cloud: cloud map stale (1.00)"),
])
def test_rule_based_policies_give_their_rule(name, info, action, text):
    e = explain_decision(make_policy(name), state(**CLOUD_STATE), info)
    assert (e.action_name, e.text, e.scores) == (action, text, []) and math.isnan(e.margin)
    if name == "heuristic":     # the two features its rule reads, no gradient
        assert [(f.name, f.text) for f in e.features] == [("cloud_staleness", "no cloud map yet"),
                                                         ("s6_network_edge", "link strong (edge 0.7)")]
        assert all(math.isnan(f.attribution) for f in e.features)
    else:
        assert e.features == []


def test_a_policy_that_cannot_explain_itself_does_not_raise():
    e = explain_decision(make_policy("oracle-range"), state(**CLOUD_STATE))     # no info: no true range
    assert e.action_name == "" and "oracle-range: no explanation" in e.text and math.isnan(e.margin)
    assert network_layers(make_policy("heuristic")) is None
    with pytest.raises(TypeError):
        attribution(make_policy("heuristic"), state(), 0)


def _affine_constant(layers, x):
    """The network's value at 0 along the linear piece active at x: the biases' share of the score."""
    masks, h = [], x
    for w, b in layers[:-1]:
        z = w @ h + b
        masks.append(z > 0)
        h = np.maximum(z, 0)
    c = np.zeros(0)
    for (w, b), m in zip(layers[:-1], masks):
        c = np.where(m, (w @ c if c.size else 0.0) + b, 0.0)
    return layers[-1][0] @ c + layers[-1][1]


@pytest.mark.parametrize("name", ["offload_ddqn.pt", "offload_dqn.pt", "offload_ppo.pt", "offload_ddqn_3range.pt"])
def test_a_shipped_policy_explains_with_three_features_and_torch_autograd_agrees(name):
    import torch
    policy = make_policy(name)
    assert isinstance(policy, LearnedPolicy) and isinstance(policy.model, TorchPolicy)
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = rng.uniform(mdp.STATE_LOW, mdp.STATE_HIGH).astype(np.float64)
        e = explain_decision(policy, x)
        a = int(np.argmax(e.scores))
        assert e.action_name == policy.explain(x)[1].split(":")[0] and len(e.features) == 3
        assert e.scores == pytest.approx(policy.model.scores(x).tolist())
        assert e.margin == pytest.approx(e.scores[a] - max(s for i, s in enumerate(e.scores) if i != a)) and e.margin >= 0
        attr = attribution(policy, x, a)
        # gradient x input plus the biases' share is the score (the net is affine on its piece)
        assert attr.sum() + _affine_constant(policy.model._layers, x)[a] == pytest.approx(e.scores[a], abs=1e-9)
        shown = {f.name: f.attribution for f in e.features}
        assert shown == {STATE_NAMES[i]: pytest.approx(attr[i]) for i in map(STATE_NAMES.index, shown)}
        t = torch.tensor(x, dtype=torch.float32, requires_grad=True)
        policy.model.module(t)[a].backward()
        np.testing.assert_allclose(attr, (t.grad * t).detach().numpy(), rtol=1e-4, atol=1e-5)
    # the layers are the same whether given the wrapper, the TorchPolicy or the torch module
    for source in (policy.model, policy.model.module):
        np.testing.assert_allclose(attribution(source, x, a), attr, atol=1e-6)


def test_learned_policy_explain_returns_its_scores_and_the_explanation():
    x = state(**CLOUD_STATE)
    ddqn = make_policy("offload_ddqn.pt")
    scores, reason = ddqn.explain(x)
    e = explain_decision(ddqn, x)
    assert scores == pytest.approx(ddqn.model.q_values(x).tolist()) and reason == e.text
    assert reason.startswith(f"{e.action_name}: ") and f"(ddqn, margin {e.margin:.2f})" in reason
    ppo = make_policy("offload_ppo.pt")
    scores, reason = ppo.explain(x)      # probabilities as before; the margin in logits
    assert sum(scores) == pytest.approx(1.0) and "ppo, margin" in reason
    e = explain_decision(ppo, x)
    assert e.scores == pytest.approx(ppo.model.scores(x).tolist())
    assert abs(e.margin) == pytest.approx(abs(math.log(scores[1] / scores[0])))


def test_distance_and_bearing_together_say_the_direction_once():
    from offload_nav.offload.explain import explain_decision as explain
    w1 = np.zeros((2, len(STATE_NAMES)))
    for n in ("s4_goal_distance", "s5_goal_angle", "s6_network_edge"):
        w1[0, STATE_NAMES.index(n)] = 1.0
    layers = [(w1, np.zeros(2)), (np.array([[1.0, 0.0], [0.0, 0.0]]), np.zeros(2))]
    x = np.zeros(len(STATE_NAMES))
    x[STATE_NAMES.index("s4_goal_distance")] = 0.4      # 10 m
    x[STATE_NAMES.index("s5_goal_angle")] = 0.25        # 45 deg to the left
    x[STATE_NAMES.index("s6_network_edge")] = 0.7
    e = explain(layers, x, action_names=["robot", "cloud"])
    texts = {f.name: f.text for f in e.features}
    assert texts["s4_goal_distance"] == "goal 10.0 m away"
    assert "left" in texts["s5_goal_angle"]
    assert e.text.count("left") == 1
