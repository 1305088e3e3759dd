"""The offloading MDP: state and reward computed by hand for fixed situations; baselines; costs."""
import math

import numpy as np
import pytest

from offload_nav.offload import costs

from offload_nav.core.params import ConfigError
from offload_nav.offload import mdp
from offload_nav.offload.baselines import AllCloud, AllRobot, Heuristic, HeuristicConfig, Oracle, make_policy


def inputs(**kw):
    base = dict(front_range=0.9, scan_range=1.2, speed=1.0, temperature=30.0, optimal_temperature=25.0,
                goal_distance=10.0, goal_angle=math.pi / 2, distance_to_edge=9.0, network_range=18.0,
                known_fraction_near=0.4, information_gain_m2=2.5, cloud_staleness=15.0)
    base.update(kw)
    return mdp.StateInputs(**base)


def test_state_by_hand():
    s = mdp.build_state(inputs(), mdp.StateConfig())
    expected = [0.9 / 12.0, 1.0 / 2.0, 5.0 / 25.0, 10.0 / 25.0, 0.5, 9.0 / 18.0, 0.4, 2.5 / 10.0, 15.0 / 30.0]
    assert s.dtype == np.float32 and s.shape == (mdp.STATE_SIZE,)
    np.testing.assert_allclose(s, expected, rtol=1e-6)
    assert list(mdp.state_dict(s)) == list(mdp.STATE_NAMES)


def test_state_edge_cases_stay_in_bounds():
    # no return in front: the processed scan's range; no cloud result yet: staleness 1; outside the
    # network range: s6 negative; angles wrap; everything clipped to the declared bounds
    s = mdp.build_state(inputs(front_range=math.inf, scan_range=12.0, cloud_staleness=math.inf,
                               distance_to_edge=-40.0, goal_angle=3 * math.pi / 2, goal_distance=1e6,
                               speed=-5.0, temperature=-100.0, information_gain_m2=1e9))
    names = dict(zip(mdp.STATE_NAMES, s))
    assert names["s1_front_range"] == pytest.approx(1.0)
    assert names["cloud_staleness"] == 1.0
    assert names["s6_network_edge"] == -1.0
    assert names["s5_goal_angle"] == pytest.approx(-0.5)
    assert names["s4_goal_distance"] == 1.0 and names["s2_speed"] == -1.0 and names["s3_temperature"] == -1.0
    assert np.all(s >= mdp.STATE_LOW) and np.all(s <= mdp.STATE_HIGH)
    # a front reading beyond the processed range cannot be (robot scans are clipped to 1.2 m)
    s = mdp.build_state(inputs(front_range=5.0, scan_range=1.2))
    assert s[0] == pytest.approx(0.1)
    # NaN inputs do not leak into the state
    s = mdp.build_state(inputs(speed=math.nan, cloud_staleness=math.nan))
    assert np.all(np.isfinite(s))


def outcome(**kw):
    base = dict(action=mdp.CLOUD, dt=1.0, collided=False, goal_distance_before=10.0, goal_distance_after=9.2,
                scan_computation=1.2 * 720 + 12.0 * 720, beams=720, cloud_result_gain_m2=4.0,
                capacity_ratio=0.5, temperature=35.0, optimal_temperature=25.0, cloud_staleness=2.0,
                distance_from_cloud_scan=1.0, reached_goal=False)
    base.update(kw)
    return mdp.StepOutcome(**base)


CUSTOM = mdp.RewardConfig(priority="custom", w_collision=10, w_distance=1, w_time=0.1, w_compute=0.05,
                          w_cloud_query=0.2, w_stale=0.2, stale_after=10, stale_distance=8, k1=0.05,
                          temperature_floor=1.0, w_goal=10)


def test_reward_by_hand_cloud_step():
    r, terms = mdp.compute_reward(outcome(), CUSTOM, max_laser_range=12.0)
    expected = {
        "collision": 0.0,
        "distance_gain": 0.8,
        "time": -0.1,
        "computation": -0.05 * (13.2 * 720) / (720 * 12.0),
        "cloud_query": -0.2,
        "stale_cloud": 0.0,
        "offload_benefit": 0.05 * 4.0 / 10.0 * 0.5,
        "goal": 0.0,
    }
    assert terms == pytest.approx(expected)
    assert r == pytest.approx(sum(expected.values()))


def test_reward_at_optimal_temperature_is_finite():
    r, terms = mdp.compute_reward(outcome(temperature=25.0), CUSTOM)
    assert math.isfinite(r)
    assert terms["offload_benefit"] == pytest.approx(0.05 * 4.0 / 1.0 * 0.5)   # the floor, 1 degree


def test_reward_link_down_costs_the_attempt_and_gains_nothing():
    r, terms = mdp.compute_reward(outcome(capacity_ratio=0.0, cloud_result_gain_m2=0.0,
                                          scan_computation=1.2 * 720, goal_distance_after=10.0), CUSTOM)
    assert terms["offload_benefit"] == 0.0
    assert terms["cloud_query"] == -0.2
    assert r == pytest.approx(-0.1 - 0.05 * 0.1 - 0.2)


def test_reward_collision_stale_goal_and_robot_action():
    _, terms = mdp.compute_reward(outcome(action=mdp.ROBOT, collided=True, cloud_staleness=11.0,
                                          cloud_result_gain_m2=0.0, reached_goal=True), CUSTOM)
    assert terms["collision"] == -10.0 and terms["stale_cloud"] == -0.2 and terms["goal"] == 10.0
    assert terms["cloud_query"] == 0.0
    # leaving the cloud-scanned area also makes it stale
    _, terms = mdp.compute_reward(outcome(cloud_staleness=1.0, distance_from_cloud_scan=9.0), CUSTOM)
    assert terms["stale_cloud"] == -0.2
    # receding from the goal is a penalty
    _, terms = mdp.compute_reward(outcome(goal_distance_after=10.5), CUSTOM)
    assert terms["distance_gain"] == pytest.approx(-0.5)


def test_priority_presets_order_the_cost_of_a_query():
    q = {p: mdp.RewardConfig(priority=p).resolved().w_cloud_query for p in mdp.PRIORITY_PRESETS}
    assert q["awareness"] < q["balance"] < q["cloud_efficiency"]
    assert mdp.RewardConfig(priority="custom", w_cloud_query=3.0).resolved().w_cloud_query == 3.0
    with pytest.raises(ConfigError, match="priority"):
        mdp.RewardConfig(priority="fastest")


def test_baselines():
    obs = mdp.build_state(inputs(cloud_staleness=math.inf))
    assert AllRobot().act(obs) == mdp.ROBOT and AllCloud().act(obs) == mdp.CLOUD
    oracle = Oracle(robot_range=1.2)
    assert oracle.act(obs, {"true_front_range": 0.8}) == mdp.ROBOT
    assert oracle.act(obs, {"true_front_range": 5.0}) == mdp.CLOUD
    assert oracle.act(obs, {"true_front_range": math.inf}) == mdp.CLOUD
    with pytest.raises(ValueError, match="true_front_range"):
        oracle.act(obs)
    h = Heuristic(HeuristicConfig(staleness_threshold=0.5, min_edge_fraction=0.2))
    assert h.act(obs) == mdp.CLOUD                                               # start: no cloud map yet
    assert h.act(mdp.build_state(inputs(cloud_staleness=3.0))) == mdp.ROBOT      # fresh
    assert h.act(mdp.build_state(inputs(cloud_staleness=20.0))) == mdp.CLOUD     # stale
    assert h.act(mdp.build_state(inputs(cloud_staleness=20.0, distance_to_edge=2.0))) == mdp.ROBOT  # edge
    assert make_policy("heuristic").name == "heuristic"
    with pytest.raises(ValueError, match="unknown policy"):
        make_policy("always-maybe")


def test_energy_and_throttle_model():
    c = costs.CostConfig()
    assert costs.compute_energy(2.0, False, c) == pytest.approx(2.0 * (10 + 25 * 0.25))
    assert costs.compute_energy(2.0, True, c) == pytest.approx(2.0 * (10 + 25 * 0.35))
    assert costs.radio_energy(1000, c) == pytest.approx(8000 * 10e-9)
    assert costs.throttle_factor(27.0, 25.0, c) == 1.0
    assert costs.throttle_factor(48.0, 25.0, c) == pytest.approx(1 / (1 + 0.05 * 18))
    assert costs.scan_computation(1.2, 720) == pytest.approx(864.0)
    with pytest.raises(ConfigError, match="max_power"):
        costs.CostConfig(idle_power=20.0, max_power=10.0)
