"""The scan range as the decision: the action set, the link's scan format, the thesis' oracle by hand in
a world with a known obstacle, scan computation and bytes per range, and the multi-range env under the
env checkers and the three trainers."""
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from offload_nav.core import scan_codec
from offload_nav.core.params import ConfigError
from offload_nav.core.scan import clip_ranges
from offload_nav.offload import mdp
from offload_nav.offload.actions import ActionSet, ScanPlan, ScanRange
from offload_nav.offload.baselines import Oracle, OracleRange, make_policy
from offload_nav.offload.env import EnvConfig, OffloadNavEnv

WALL_AHEAD = str(Path(__file__).parent / "worlds" / "wall_ahead.yaml")   # wall face at x = 2.95
LASER_X = 0.12                                                            # the Jackal's laser mount


# --- the action set ----------------------------------------------------------------------------

def test_default_action_set_is_the_thesis_two_actions():
    a = ActionSet()
    assert a.ranges == (1.2, 12.0) and a.is_default and a.names() == ["robot", "cloud"]
    assert a.plan(mdp.ROBOT) == ScanPlan(robot_range=1.2)
    assert a.plan(mdp.CLOUD) == ScanPlan(robot_range=1.2, cloud_range=12.0)


def test_ranges_within_the_robots_run_on_board_longer_ones_in_the_cloud():
    a = ActionSet([0.6, 1.2, 4.0, 12.0])
    plans = [a.plan(i) for i in range(a.n)]
    assert [p.offloading for p in plans] == [False, False, True, True]
    assert [p.scan_range for p in plans] == [0.6, 1.2, 4.0, 12.0]
    # a cloud query keeps the robot's own short scan running (for safety, as in the thesis)
    assert plans[2].robot_range == 1.2 and plans[3].robot_range == 1.2
    assert a.names() == ["robot 0.6 m", "robot 1.2 m", "cloud 4 m", "cloud 12 m"]
    assert a.plan(ScanRange(0.9)) == ScanPlan(robot_range=0.9)
    assert a.plan(ScanRange(30.0)).cloud_range == 12.0       # no farther than the sensor
    with pytest.raises(ValueError, match="0..3"):
        a.plan(4)
    with pytest.raises(ValueError, match="0..3"):
        a.plan(1.5)


def test_actions_are_checked_once_and_the_robot_fallback_is_the_robots_own_scan():
    a = ActionSet([0.6, 1.2, 4.0, 12.0])
    assert a.check(np.int64(2)) == 2 and a.check(np.array(3)) == 3 and a.check(ScanRange(2.0)) == ScanRange(2.0)
    for bad in (1.0, True, -1, 4, "1"):
        with pytest.raises(ValueError, match="0..3"):
            a.check(bad)
    assert a.on_board() == 1 and a.plan(a.on_board()) == ScanPlan(robot_range=1.2)
    assert ActionSet([0.6, 4.0, 12.0]).on_board() == ScanRange(1.2)


@pytest.mark.parametrize("ranges, match", [([4.0, 1.2], "increasing"), ([1.2], "two or more"),
                                           ([1.2, 20.0], r"\(0, 12\]"), ([0.0, 1.2], r"\(0, 12\]")])
def test_bad_ranges_are_refused_naming_the_parameter(ranges, match):
    with pytest.raises(ConfigError, match=match) as e:
        EnvConfig(ranges=ranges)
    assert "ranges" in str(e.value)


def test_scan_range_must_be_a_positive_range():
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="ScanRange"):
            ScanRange(bad)


# --- the link's scan format ----------------------------------------------------------------------

def test_scan_codec_round_trip_keeps_every_reading_class():
    rng = np.random.default_rng(0)
    ranges = rng.uniform(0.1, 12.0, 720).astype(np.float32)
    ranges[::7], ranges[3::11], ranges[5::13] = np.inf, np.nan, -np.inf
    data = scan_codec.encode(ranges, 12.0)
    assert len(data) == scan_codec.encoded_size(ranges, 12.0)
    for range_max in (4.0, 1.2, float(np.float32(1.2)), math.inf):    # finite readings beyond range_max too
        assert len(scan_codec.encode(ranges, range_max)) == scan_codec.encoded_size(ranges, range_max)
    out, range_max = scan_codec.decode(data)
    assert range_max == pytest.approx(12.0)
    assert np.array_equal(np.isnan(out), np.isnan(ranges))
    assert np.array_equal(np.isposinf(out), np.isposinf(ranges))
    assert np.array_equal(np.isneginf(out), np.isneginf(ranges))
    fin = np.isfinite(ranges)
    assert np.max(np.abs(out[fin] - ranges[fin])) <= scan_codec.quantum(12.0) / 2 + 1e-6
    with pytest.raises(ValueError, match="expected"):
        scan_codec.decode(data[:-2])


def test_a_shorter_scan_costs_fewer_bytes():
    rng = np.random.default_rng(1)
    full = rng.uniform(0.3, 12.0, 720).astype(np.float32)
    sizes = [scan_codec.scan_message_bytes(clip_ranges(full, r), r) for r in (1.2, 4.0, 12.0)]
    assert sizes[0] < sizes[1] < sizes[2]
    # a beam costs 2 bits, a return 2 bytes: a 12 m scan with a return on every beam
    assert sizes[2] == scan_codec.LASER_SCAN_OVERHEAD + 12 + 720 // 4 + 2 * 720


# --- the thesis' oracle ------------------------------------------------------------------------

def test_oracle_range_by_hand():
    p = OracleRange(robot_range=1.2, cloud_range=12.0, margin=0.5)
    obs = np.zeros(mdp.STATE_SIZE, np.float32)
    assert p.act(obs, {"true_front_range": 2.0}) == ScanRange(2.5)
    assert p.act(obs, {"true_front_range": 0.4}) == ScanRange(0.9)
    assert p.act(obs, {"true_front_range": math.inf}) == ScanRange(12.0)
    assert p.act(obs, {"true_front_range": 11.8}) == ScanRange(12.0)
    assert "robot scan of 0.90 m" in p.explain(obs, {"true_front_range": 0.4})[1]
    with pytest.raises(ValueError, match="true_front_range"):
        p.act(obs, {})
    assert make_policy("oracle-range", oracle_margin=0.2).act(obs, {"true_front_range": 1.0}) == ScanRange(1.2)


@pytest.fixture(scope="module")
def wall_env():
    e = OffloadNavEnv(EnvConfig(worlds=[WALL_AHEAD], ranges=[0.6, 1.2, 4.0, 12.0], sensor_noise=0.0,
                                max_episode_time=20.0))
    yield e
    e.close()


@pytest.mark.parametrize("start_x, where", [(0.0, "cloud"), (2.35, "robot")])
def test_oracle_range_scans_just_beyond_the_wall(wall_env, start_x, where):
    """The wall's face is at x = 2.95: from x = 0 the obstacle is 2.83 m ahead of the laser (a 3.33 m
    cloud scan), from x = 2.35 it is 0.48 m ahead (a 0.98 m scan on the robot)."""
    _, info = wall_env.reset(seed=0, options={"start": [start_x, 0.0, 0.0]})
    d = 2.95 - start_x - LASER_X
    assert info["true_front_range"] == pytest.approx(d, abs=0.05)
    choice = OracleRange().act(None, info)
    assert choice.metres == pytest.approx(d + 0.5, abs=0.05)
    _, _, _, _, step = wall_env.step(choice)
    assert step["scan_range"] == pytest.approx(choice.metres)
    assert step["offloading"] == (where == "cloud")
    # the binary oracle processes the whole 12 m scan from 2.83 m
    assert Oracle().act(None, info) == (mdp.CLOUD if where == "cloud" else mdp.ROBOT)


class Spy:
    """Records the range_max of every scan a SLAM processes and the size of every scan sent up."""

    def __init__(self, env):
        g = env.graph
        self.robot, self.cloud, self.sent = [], [], []
        for slam, out in ((g.robot_slam, self.robot), (g.cloud_slam, self.cloud)):
            original = slam.process

            def process(ranges, angle_min, inc, range_min, range_max, odom, stamp, _o=original, _out=out):
                _out.append(float(range_max))
                assert np.all(~np.isfinite(ranges) | (np.asarray(ranges) < range_max))   # clipped to it
                return _o(ranges, angle_min, inc, range_min, range_max, odom, stamp)
            slam.process = process
        self.graph = g

    def watch_link(self):
        link = self.graph.link
        original = link.send_scan

        def send_scan(item, size, *args, _o=original):
            self.sent.append((item[1], size, scan_codec.scan_message_bytes(item[0], item[1])))
            return _o(item, size, *args)
        link.send_scan = send_scan


@pytest.mark.parametrize("action, robot_range, cloud_range", [(0, 0.6, None), (1, 1.2, None), (2, 1.2, 4.0),
                                                              (3, 1.2, 12.0), (ScanRange(2.5), 1.2, 2.5)])
def test_scan_computation_and_bytes_follow_the_range(wall_env, action, robot_range, cloud_range):
    spy = Spy(wall_env)
    try:
        wall_env.reset(seed=1)
        spy.watch_link()
        spy.robot.clear(), spy.cloud.clear()
        up0 = wall_env.link.model.bytes_carried["up"]
        c0 = wall_env.costs.scan_computation
        for _ in range(3):
            wall_env.step(action)
        beams = wall_env.config.beams
        assert spy.robot and set(spy.robot) == {robot_range}
        assert set(spy.cloud) <= ({cloud_range} if cloud_range else set())
        assert wall_env.costs.scan_computation - c0 == pytest.approx(beams * (sum(spy.robot) + sum(spy.cloud)))
        if cloud_range is None:
            assert not spy.sent and not spy.cloud
        else:
            assert spy.cloud, "the cloud processed the offloaded scans"
            assert {r for r, _, _ in spy.sent} == {cloud_range}
            assert all(size == expected for _, size, expected in spy.sent)
            carried = wall_env.link.model.bytes_carried["up"] - up0
            assert 0 < carried <= sum(size for _, size, _ in spy.sent)
    finally:
        g = wall_env.graph
        for slam in (g.robot_slam, g.cloud_slam):
            slam.__dict__.pop("process", None)


def test_offloaded_bytes_shrink_with_the_range(wall_env):
    sizes = {}
    for action in (2, 3):         # cloud 4 m, cloud 12 m from the same start
        wall_env.reset(seed=2)
        up0 = wall_env.link.model.bytes_carried["up"]
        for _ in range(3):
            wall_env.step(action)
        sizes[action] = wall_env.link.model.bytes_carried["up"] - up0
    assert 0 < sizes[2] < sizes[3]


# --- the multi-range env ---------------------------------------------------------------------

@pytest.fixture(scope="module")
def ranged_env():
    e = gym.make("OffloadNav-Mixed-3Range-v0", worlds=["open_room.yaml"], max_episode_time=10.0).unwrapped
    yield e
    e.close()


def test_multi_range_env_passes_the_checkers(ranged_env):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env
    assert ranged_env.action_space == gym.spaces.Discrete(3)
    assert ranged_env.actions.ranges == (1.2, 4.0, 12.0)
    check_env(ranged_env, skip_render_check=True)
    sb3_check_env(ranged_env, warn=True)


def test_state_follows_the_processed_range(wall_env):
    """s1 is the front range of the scan processed, so no farther than its range."""
    for action, r in ((0, 0.6), (2, 4.0), (3, 12.0)):
        wall_env.reset(seed=3)
        obs, _, _, _, info = wall_env.step(action)
        front = obs[mdp.STATE_NAMES.index("s1_front_range")] * 12.0
        assert info["true_front_range"] < 2.9          # the wall, from the full 12 m scan
        assert front == pytest.approx(min(info["true_front_range"], r), abs=0.02), (action, front)


def test_train_takes_any_list_of_ranges(tmp_path):
    from offload_nav.cli.train import main
    out = tmp_path / "four"
    assert main(["--algo", "ppo", "--env", "OffloadNav-OpenRoom-v0", "--ranges", "0.6", "1.2", "4", "12",
                 "--steps", "8", "--max-episode-time", "4", "--out", str(out), "--quiet",
                 "--allow-untrained"]) == 0
    policy = make_policy(str(out / "policy.pt"))
    assert policy.ranges == (0.6, 1.2, 4.0, 12.0) and policy.model.n_actions == 4
    assert main(["--ranges", "4", "1.2", "--steps", "8", "--out", str(tmp_path / "bad"), "--quiet",
                 "--allow-untrained"]) == 2


@pytest.mark.parametrize("algo", ["dqn", "ddqn", "ppo"])
def test_each_trainer_trains_on_the_multi_range_env_and_the_policy_keeps_its_ranges(tmp_path, algo):
    from offload_nav.cli.train import main
    out = tmp_path / algo
    assert main(["--algo", algo, "--env", "OffloadNav-Mixed-3Range-v0", "--worlds", "open_room.yaml",
                 "--steps", "24", "--warm-start", "1", "--max-episode-time", "6", "--out", str(out),
                 "--quiet", "--allow-untrained"]) == 0
    policy = make_policy(str(out / "policy.pt"))
    assert policy.ranges == (1.2, 4.0, 12.0) and policy.model.n_actions == 3
    obs = np.zeros(mdp.STATE_SIZE, np.float32)
    assert policy.act(obs) in (0, 1, 2)
    scores, reason = policy.explain(obs)
    assert len(scores) == 3 and " m" in reason
    if algo == "ddqn":     # evaluate plays it in a three-action env, beside the thesis' oracle
        from offload_nav.cli.evaluate import main as evaluate
        ev = tmp_path / "eval"
        assert evaluate(["--policies", "all-cloud", "oracle-range", str(out / "policy.pt"), "--worlds", "open_room.yaml",
                         "--seeds", "1", "--max-episode-time", "5", "--out", str(ev), "--quiet"]) == 0
        import csv
        rows = {r["policy"]: r for r in csv.DictReader(open(ev / "episodes.csv"))}
        assert set(rows) == {"all-cloud", "oracle-range", "policy"}
        # oracle-range's computation is that of the ranges it chose: at most all-cloud's 1.2 + 12 m
        comp = {k: float(r["scan_computation"]) for k, r in rows.items()}
        assert 0 < comp["oracle-range"] <= comp["all-cloud"]
