"""OffloadNavEnv: gymnasium's and stable-baselines3's env checkers, seeded determinism, the effect the
offloading decision exists for, the link down, and episode reports."""
import math

import gymnasium as gym
import numpy as np
import pytest

from offload_nav.core.params import ConfigError
from offload_nav.offload import mdp
from offload_nav.offload.env import ENV_IDS, EnvConfig, OffloadNavEnv, make_env, own_task_episode_seed

from support.reliability_log import record


@pytest.fixture(scope="module")
def env():
    e = make_env("OffloadNav-DeadEnd-v0", max_episode_time=20.0)
    yield e
    e.close()


def test_gymnasium_env_checker(env):
    from gymnasium.utils.env_checker import check_env
    check_env(env, skip_render_check=True)


def test_stable_baselines3_check_env(env):
    from stable_baselines3.common.env_checker import check_env
    check_env(env, warn=True)


def test_registered_ids_make_envs():
    assert {"OffloadNav-DeadEnd-v0", "OffloadNav-Mixed-v0"} <= set(ENV_IDS)
    e = gym.make("OffloadNav-OpenRoom-v0", max_episode_time=5.0)
    obs, info = e.reset(seed=0)
    assert obs.shape == (mdp.STATE_SIZE,) and info["world"] == "open_room"
    e.close()
    with pytest.raises(ValueError, match="unknown env id"):
        make_env("OffloadNav-Moon-v0")
    with pytest.raises(ConfigError, match="worlds"):
        EnvConfig(worlds=[])


def rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards), info


def test_same_seed_same_episode(env):
    actions = [1, 0, 0, 1, 0, 1, 1, 0]
    a = rollout(env, 7, actions)
    b = rollout(env, 7, actions)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert a[2]["pose"] == b[2]["pose"]
    other = make_env("OffloadNav-DeadEnd-v0", max_episode_time=20.0)   # a fresh env, same seed: same too
    c = rollout(other, 7, actions)
    other.close()
    np.testing.assert_array_equal(a[0], c[0])


def test_the_ros_envs_episode_seeds_are_the_fast_envs(env):
    """NavigationEnvROS seeds the graph's simulator with own_task_episode_seed of its own generator,
    which must follow the fast env's draws: seeded resets, unseeded ones after them, and a fresh env's
    first unseeded reset (the config's seed)."""
    from gymnasium.utils import seeding
    rng = None
    for seed in (7, None, None, 11, None):
        env.reset(seed=seed)
        if seed is not None:
            rng, _ = seeding.np_random(seed)
        assert env.episode_seed == own_task_episode_seed(rng), seed
    fresh = make_env("OffloadNav-DeadEnd-v0", max_episode_time=20.0)
    fresh.reset()
    rng, _ = seeding.np_random(fresh.config.seed)
    assert fresh.episode_seed == own_task_episode_seed(rng)
    fresh.close()


def test_cloud_step_knows_more_than_robot_step(env):
    """The offloading effect at the start of the dead end: one 12 m scan maps far more than 1.2 m ones."""
    obs_r, _, info_r = rollout(env, 3, [0, 0, 0])
    known_robot = env.graph.known_cells()
    obs_c, _, info_c = rollout(env, 3, [1, 1, 1])
    known_cloud = env.graph.known_cells()
    assert known_cloud > 5 * known_robot
    stale = mdp.STATE_NAMES.index("cloud_staleness")
    assert obs_r[-1][stale] == 1.0 and obs_c[-1][stale] < 0.2   # a cloud map arrived and is fresh
    assert env.costs.cloud_queries == 3 and env.costs.bytes_up > 0 and env.costs.bytes_down > 0
    assert info_c["reward_terms"]["cloud_query"] < 0


def test_link_down_costs_the_attempt_and_yields_nothing():
    e = make_env("OffloadNav-DeadEnd-v0", network_range=0.3, max_episode_time=10.0)  # robot starts 0.5 m away
    obs, info = e.reset(seed=1)
    for _ in range(3):
        obs, r, term, trunc, info = e.step(mdp.CLOUD)
    assert not info["link_up"]
    assert e.costs.cloud_queries == 3 and e.costs.cloud_queries_link_down == 3
    assert e.costs.bytes_up == 0 and e.costs.cloud_maps_received == 0
    assert obs[mdp.STATE_NAMES.index("cloud_staleness")] == 1.0
    assert info["reward_terms"]["offload_benefit"] == 0.0 and info["reward_terms"]["cloud_query"] < 0
    e.close()


def test_episode_reports_costs_and_truncates():
    e = make_env("OffloadNav-OpenRoom-v0", max_episode_time=4.0)
    obs, info = e.reset(seed=2)
    done, steps = False, 0
    while not done:
        obs, r, term, trunc, info = e.step(steps % 2)
        steps += 1
        done = term or trunc
    ep = info["episode"]
    for key in ("success", "time_to_goal", "path_length", "collisions", "cloud_queries", "bytes_offloaded",
                "scan_computation", "energy_j", "robot_slam_cpu_s"):
        assert key in ep
    assert steps == 4 and trunc and not ep["success"] and math.isnan(ep["time_to_goal"])
    assert ep["cloud_queries"] == 2 and ep["energy_j"] > 0 and ep["robot_slam_cpu_s"] > 0
    assert ep["scan_computation"] > 0
    e.close()


def test_random_start_goal_and_randomisation_options():
    e = make_env("OffloadNav-OpenRoom-v0", random_start_goal=True, randomize_access_point=True,
                 randomize_temperature=True, max_episode_time=2.0)
    starts = set()
    for seed in range(3):
        obs, info = e.reset(seed=seed)
        starts.add(tuple(round(v, 3) for v in e.start))
        assert math.hypot(e.goal_world[0] - e.start[0], e.goal_world[1] - e.start[1]) >= 6.0
        assert e.observation_space.contains(obs)
    assert len(starts) == 3
    e.close()


def test_bad_action_is_refused(env):
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(2)


@pytest.mark.reliability
def test_late_cloud_results_are_discarded_by_their_stamps():
    """A 5 s latency spike (base RTT 5 s) with max_cloud_age 2 s: the cloud maps arrive, but older than
    the limit by their stamps, so none is merged as if fresh."""
    from offload_nav.net.link_model import LinkConfig
    e = make_env("OffloadNav-DeadEnd-v0", max_cloud_age=2.0, max_episode_time=15.0, link=LinkConfig(base_rtt=5.0))
    e.reset(seed=4)
    for _ in range(13):
        obs, r, term, trunc, info = e.step(mdp.CLOUD)
    assert e.costs.cloud_maps_received >= 2      # they arrived ...
    assert e.graph.cloud_stamp is None           # ... and none was merged
    assert obs[mdp.STATE_NAMES.index("cloud_staleness")] == 1.0
    assert info["reward_terms"]["offload_benefit"] == 0.0
    fresh = make_env("OffloadNav-DeadEnd-v0", max_cloud_age=30.0, max_episode_time=15.0, link=LinkConfig(base_rtt=5.0))
    fresh.reset(seed=4)
    for _ in range(13):
        obs, *_ = fresh.step(mdp.CLOUD)
    assert fresh.graph.cloud_stamp is not None   # the same maps within the limit are merged
    e.close()
    fresh.close()
    record("latency_spike_in_env", faults=1, runs=2)
