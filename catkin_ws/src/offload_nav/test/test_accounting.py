"""One bookkeeping for the fast env and the ROS graph (offload_nav.offload.accounting), one episode runner
(offload_nav.core.episode) and the parity comparison (offload_nav.offload.parity)."""
import math

import gymnasium as gym
import numpy as np
import pytest

from offload_nav.core.episode import run_episode
from offload_nav.core.policy import Policy
from offload_nav.offload import mdp
from offload_nav.offload.accounting import EpisodeAccounting, StepMeasures
from offload_nav.offload.costs import CostConfig, compute_energy, radio_energy, scan_computation
from offload_nav.offload.parity import compare, failures


def accounting(**kw):
    args = dict(max_episode_time=10.0, goal_tolerance=0.5, success_radius=1.0, world="w")
    args.update(kw)
    return EpisodeAccounting(mdp.RewardConfig().resolved(), mdp.StateConfig(), CostConfig(), 720, **args)


def measures(**kw):
    m = dict(action=mdp.CLOUD, dt=1.0, link_up=True, collisions=0, goal_distance_before=5.0,
             goal_distance_after=4.0, scan_computation=scan_computation(12.0, 720), cloud_result_gain_m2=2.0,
             capacity_ratio=0.8, temperature=25.0, optimal_temperature=25.0, cloud_staleness=0.5,
             distance_from_cloud_scan=0.2, nav_succeeded=False, nav_failed=False, sim_time=1.0,
             true_goal_distance=4.0, path_length=1.0, cloud_maps=1, bytes_up=3000, bytes_down=100000)
    m.update(kw)
    return StepMeasures(**m)


def test_a_step_adds_its_costs_and_the_reward_is_eq_2_6s():
    acc = accounting()
    acc.decide(mdp.CLOUD, link_up=False)
    m = measures()
    r = acc.step(m)
    c = acc.costs
    assert (c.cloud_queries, c.cloud_queries_link_down, c.steps, c.cloud_maps_received) == (1, 1, 1, 1)
    assert c.scan_computation == scan_computation(12.0, 720) and c.bytes_offloaded == 103000
    assert c.energy_radio_j == pytest.approx(radio_energy(103000, CostConfig()))
    assert c.energy_compute_j == pytest.approx(compute_energy(1.0, True, CostConfig()))
    expected, _ = mdp.compute_reward(mdp.StepOutcome(
        action=m.action, dt=1.0, collided=False, goal_distance_before=5.0, goal_distance_after=4.0,
        scan_computation=m.scan_computation, beams=720, cloud_result_gain_m2=2.0, capacity_ratio=0.8,
        temperature=25.0, optimal_temperature=25.0, cloud_staleness=0.5, distance_from_cloud_scan=0.2,
        reached_goal=False), mdp.RewardConfig().resolved(), 12.0)
    assert r.reward == pytest.approx(expected)
    assert not (r.terminated or r.truncated or r.arrived) and r.episode is None


def test_arrival_by_the_robots_estimate_ends_the_episode_and_success_is_judged_on_the_truth():
    acc = accounting()
    r = acc.step(measures(goal_distance_after=0.4, true_goal_distance=0.6, sim_time=7.0))
    assert r.arrived and r.terminated and r.success and r.episode["time_to_goal"] == 7.0
    acc.start()
    r = acc.step(measures(goal_distance_after=0.4, true_goal_distance=1.5))      # its estimate was off
    assert r.terminated and not r.success and math.isnan(r.episode["time_to_goal"])
    acc.start()
    r = acc.step(measures(nav_succeeded=True, goal_distance_after=0.8, true_goal_distance=0.3))
    assert r.arrived and r.success


def test_failure_and_truncation():
    acc = accounting()
    r = acc.step(measures(nav_failed=True))
    assert r.terminated and not r.success and r.episode["nav_failed"]
    acc.start("other")
    r = acc.step(measures(sim_time=10.0))
    assert r.truncated and not r.terminated and r.episode["world"] == "other" and acc.costs.steps == 1


class CountDown(gym.Env):
    """Terminates after `n` steps; reward = action; keeps a trajectory."""
    observation_space = gym.spaces.Box(0.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def __init__(self, n):
        self.n = n

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.left, self.trajectory = self.n, []
        return np.zeros(1, np.float32), {"seed": seed}

    def step(self, action):
        self.left -= 1
        self.trajectory.append(action)
        done = self.left == 0
        return np.zeros(1, np.float32), float(action), done, False, {"episode": {"len": self.n}} if done else {}


class Recorder(Policy):
    def __init__(self):
        self.resets, self.infos = 0, []

    def reset(self):
        self.resets += 1

    def act(self, observation, info=None):
        self.infos.append(info)
        return 1


def test_the_runner_resets_the_policy_passes_info_and_collects_the_episode():
    policy, seen = Recorder(), []
    out = run_episode(CountDown(3), policy, seed=7, on_step=lambda env, info: seen.append(env.left))
    assert policy.resets == 1 and policy.infos[0] == {"seed": 7}
    assert (out.episode_return, out.steps, out.terminated, out.summary) == (3.0, 3, True, {"len": 3})
    assert out.trajectory == [1, 1, 1] and seen == [2, 1, 0]
    with pytest.raises(NotImplementedError):
        Policy().act(None)


def test_parity_ratios_and_what_fails():
    env = [{"success": True, "cloud_queries": 4, "bytes_offloaded": 100.0, "scan_computation": 10.0,
            "path_length": 20.0, "time_to_goal": 40.0}]
    ros = [dict(env[0], cloud_queries=6, time_to_goal=42.0)]
    r = compare(env, ros)
    assert r["success_equal"] and r["cloud_queries"] == 1.5 and r["time_to_goal"] == pytest.approx(1.05)
    assert failures(r) == ["cloud_queries ratio 1.500 outside 1 +- 0.15"]
    # one decision more in one episode is timing, not a different policy
    assert failures(compare(env, [dict(env[0], cloud_queries=5)])) == []
    assert failures(compare(env * 3, [dict(env[0], cloud_queries=5)] + env * 2)) == []
    assert failures(compare(env * 3, [dict(env[0], cloud_queries=5)] * 2 + env)) != []
    r = compare(env, [dict(env[0], success=False, time_to_goal=math.nan)])
    assert not r["success_equal"] and math.isnan(r["time_to_goal"])
    assert failures(r)[0] == "success differs" and any("time_to_goal" in f for f in failures(r))
    # one cloud map fewer (6 of 7 delivered, as a slow host can deliver) is timing too; two fewer are not
    mapped = [dict(env[0], bytes_offloaded=1_789_850.0, bytes_down=1_680_700.0, cloud_maps_received=7)]
    assert failures(compare(mapped, [dict(mapped[0], bytes_offloaded=1_520_200.0)])) == []
    assert failures(compare(mapped, [dict(mapped[0], bytes_offloaded=1_250_000.0)])) != []
    assert failures(compare(env, [dict(env[0], bytes_offloaded=70.0)])) != []     # no map sizes: 15 % only
    zero = [dict(env[0], cloud_queries=0)]
    assert compare(zero, zero)["cloud_queries"] == 1.0
    with pytest.raises(ValueError):
        compare(env, [])
