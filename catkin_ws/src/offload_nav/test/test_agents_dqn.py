"""DQN / Double DQN: the target formula, the update, learning a tiny MDP with a known Q*, the loop."""
import gymnasium as gym
import numpy as np
import pytest
import torch

from offload_nav.agents import ConstantPolicy, DQNAgent, DQNConfig, RandomPolicy, evaluate_policy
from offload_nav.agents.dqn import linear_schedule, train
from offload_nav.agents.replay import Batch
from support.toy_envs import ChainEnv, ContextBanditEnv
from offload_nav.core.params import ConfigError, from_mapping
from offload_nav.core.policy import Policy


def batch(obs_size=3, n=6, seed=0):
    g = torch.Generator().manual_seed(seed)
    return Batch(obs=torch.randn(n, obs_size, generator=g), actions=torch.randint(0, 2, (n,), generator=g),
                 rewards=torch.randn(n, generator=g), next_obs=torch.randn(n, obs_size, generator=g),
                 dones=torch.tensor([0.0, 1.0, 0.0, 0.0, 1.0, 0.0][:n]))


def constant_output(net, values):
    """Makes a QNetwork output ``values`` for every input (last layer: zero weights, bias = values)."""
    with torch.no_grad():
        net.net[-1].weight.zero_()
        net.net[-1].bias.copy_(torch.tensor(values))


def test_double_dqn_target_on_a_constructed_batch():
    gamma = 0.9
    b = batch(obs_size=3, n=4)
    targets = {}
    for double in (False, True):
        agent = DQNAgent(3, 3, DQNConfig(gamma=gamma, double=double))
        constant_output(agent.q_net, [1.0, 0.0, 0.5])       # online: argmax is action 0
        constant_output(agent.target_net, [0.2, 0.9, 0.4])  # target: max is action 1
        targets[double] = agent.td_target(b)
    not_done = 1.0 - b.dones
    # DQN: r + gamma * (1 - d) * max_a Q_target(s', a) = r + 0.9 * (1 - d) * 0.9
    assert torch.allclose(targets[False], b.rewards + gamma * not_done * 0.9, atol=1e-6)
    # Double DQN: r + gamma * (1 - d) * Q_target(s', argmax_a Q_online(s', a)) = r + 0.9 * (1 - d) * 0.2
    assert torch.allclose(targets[True], b.rewards + gamma * not_done * 0.2, atol=1e-6)
    assert torch.equal(targets[False] == targets[True], b.dones == 1.0)  # differ exactly where not done


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_td_targets_follow_the_formulas_with_random_nets(seed):
    gamma = 0.97
    b = batch(obs_size=3, n=6, seed=seed)
    agent = DQNAgent(3, 4, DQNConfig(gamma=gamma, double=True, seed=seed))
    with torch.no_grad():  # a target net unlike the online one
        for p in agent.target_net.parameters():
            p.add_(torch.randn(p.shape, generator=torch.Generator().manual_seed(seed)))
        q_online, q_target = agent.q_net(b.next_obs), agent.target_net(b.next_obs)
    rows = torch.arange(6)
    ddqn = b.rewards + gamma * (1 - b.dones) * q_target[rows, q_online.argmax(dim=1)]
    dqn = b.rewards + gamma * (1 - b.dones) * q_target.max(dim=1).values
    assert torch.allclose(agent.td_target(b), ddqn, atol=1e-6)
    agent.config.double = False
    assert torch.allclose(agent.td_target(b), dqn, atol=1e-6)
    assert (dqn >= ddqn - 1e-6).all()  # max over the target net bounds any other choice


def test_train_step_is_huber_with_clipped_gradients():
    b = batch(obs_size=3, n=6)
    agent = DQNAgent(3, 2, DQNConfig(huber=True, max_grad_norm=1e-3, learning_rate=1e-3))
    with torch.no_grad():
        q = agent.q_net(b.obs).gather(1, b.actions.unsqueeze(1)).squeeze(1)
        expected = torch.nn.functional.smooth_l1_loss(q, agent.td_target(b))
    loss = agent.train_step(b)
    assert loss == pytest.approx(float(expected), rel=1e-6)
    norm = torch.sqrt(sum((p.grad ** 2).sum() for p in agent.q_net.parameters()))
    assert float(norm) <= 1e-3 * (1 + 1e-4)
    mse_agent = DQNAgent(3, 2, DQNConfig(huber=False))
    with torch.no_grad():
        q = mse_agent.q_net(b.obs).gather(1, b.actions.unsqueeze(1)).squeeze(1)
        expected = torch.nn.functional.mse_loss(q, mse_agent.td_target(b))
    assert mse_agent.train_step(b) == pytest.approx(float(expected), rel=1e-6)


def test_soft_target_update():
    agent = DQNAgent(3, 2, DQNConfig(tau=0.25))
    with torch.no_grad():
        for p in agent.q_net.parameters():
            p.add_(1.0)
    before = [p.clone() for p in agent.target_net.parameters()]
    agent.update_target()
    for t, o, b0 in zip(agent.target_net.parameters(), agent.q_net.parameters(), before):
        assert torch.allclose(t, 0.25 * o + 0.75 * b0, atol=1e-6)
    agent.config.tau = 1.0
    agent.update_target()
    for t, o in zip(agent.target_net.parameters(), agent.q_net.parameters()):
        assert torch.equal(t, o)


def test_epsilon_falls_linearly_to_zero():
    assert linear_schedule(1.0, 0.0, 100, 0) == 1.0
    assert linear_schedule(1.0, 0.0, 100, 25) == pytest.approx(0.75)
    assert linear_schedule(1.0, 0.0, 100, 100) == 0.0
    assert linear_schedule(1.0, 0.0, 100, 1000) == 0.0
    assert linear_schedule(1.0, 0.0, 0, 0) == 0.0


def test_config_validation():
    assert DQNConfig().end_e == 0.0 and DQNConfig().hidden == [64, 64] and DQNConfig().warm_start_episodes == 5
    with pytest.raises(ConfigError, match="hidden"):
        DQNConfig(hidden=[64, 0])
    with pytest.raises(ConfigError, match="hidden"):
        from_mapping(DQNConfig, {"hidden": []}, "dqn.yaml")
    with pytest.raises(ConfigError, match="tau"):
        from_mapping(DQNConfig, {"tau": 0.0}, "dqn.yaml")
    assert from_mapping(DQNConfig, {"hidden": [16, 8], "double": False}, "x").hidden == [16, 8]


CHAIN_CONFIG = dict(gamma=0.9, learning_rate=1e-3, learning_starts=200, batch_size=32, tau=0.01,
                    hidden=[32, 32], exploration_fraction=0.5)


@pytest.mark.parametrize("double", [False, True], ids=["dqn", "ddqn"])
def test_learns_the_optimal_policy_of_a_chain(double):
    env = ChainEnv()
    q_star = env.optimal_q(0.9)  # the best choice depends on the state: quit, right, quit, right
    assert list(q_star.argmax(axis=1)) == [0, 1, 0, 1]
    agent = train(env, 2500, DQNConfig(double=double, **CHAIN_CONFIG))
    eye = np.eye(env.n_states, dtype=np.float32)
    q = np.array([agent.q_values(s) for s in eye])
    assert [agent.act(s) for s in eye] == list(q_star.argmax(axis=1))
    np.testing.assert_allclose(q, q_star, atol=0.05)


def test_learns_a_contextual_bandit_despite_noise_features():
    env = ContextBanditEnv(payoff=((1.0, 0.0), (0.0, 1.0), (0.3, 0.7), (0.6, 0.2)), noise_features=6)
    agent = train(env, 1500, DQNConfig(learning_starts=100, batch_size=32, hidden=[32, 32], learning_rate=2e-3))
    returns = evaluate_policy(env, agent, 200, seed=123)
    oracle = Oracle(env.optimal_q())
    np.testing.assert_allclose(returns, evaluate_policy(env, oracle, 200, seed=123))  # optimal in every episode
    assert returns.mean() > evaluate_policy(env, RandomPolicy(2, seed=1), 200, seed=123).mean() + 0.2


class Oracle(Policy):
    """The optimal bandit policy: reads the context off the one-hot and plays its best arm."""

    def __init__(self, q_star):
        self.q_star = q_star

    def act(self, obs, info=None):
        return int(self.q_star[int(np.argmax(obs[:len(self.q_star)]))].argmax())


def test_smoke_run_reports_every_episode():
    env = ContextBanditEnv(noise_features=7)  # a 10-float state like the offloading env's
    infos = []
    agent = train(env, 300, DQNConfig(learning_starts=50), callback=infos.append)
    assert agent.obs_size == 10 and agent.observation_names == env.observation_names
    assert len(infos) == 300 and all(i.phase == "train" and i.length == 1 for i in infos)
    assert [i.episode for i in infos] == list(range(300))
    assert [i.global_step for i in infos] == list(range(1, 301))
    eps = [i.epsilon for i in infos]
    assert eps[0] == 1.0 and eps[-1] == 0.0 and all(a >= b for a, b in zip(eps, eps[1:]))
    assert infos[10].loss is None and infos[-1].loss is not None and infos[-1].stats["gradient_steps"] > 0
    row = infos[-1].as_row()
    assert {"phase", "episode", "episode_return", "length", "epsilon", "global_step", "loss"} <= set(row)


class CountingPolicy(Policy):
    def __init__(self, action):
        self.action, self.calls = action, 0

    def act(self, obs, info=None):
        self.calls += 1
        return self.action


def test_warm_start_fills_the_buffer_before_learning():
    env = ChainEnv(max_steps=8)
    heuristic = CountingPolicy(1)  # always right: 1..4 steps per episode
    infos = []
    train(env, 50, DQNConfig(learning_starts=5, batch_size=8), warm_start_policy=heuristic,
          callback=infos.append)
    warm = [i for i in infos if i.phase == "warm_start"]
    assert len(warm) == 5 and [i.episode for i in warm] == list(range(5))
    assert heuristic.calls == sum(i.length for i in warm) >= 5
    assert all(i.global_step == 0 and i.episode_return == 1.0 for i in warm)  # right always reaches the goal
    first_train = next(i for i in infos if i.phase == "train")
    assert first_train.loss is not None  # the buffer held learning_starts transitions before the agent's first step


class InfoPolicy(Policy):
    """The package's one interface (offload_nav.core.policy.Policy): act(observation, info=None) and reset()."""

    def __init__(self):
        self.infos, self.resets = [], 0

    def reset(self):
        self.resets += 1

    def act(self, observation, info=None):
        self.infos.append(info)
        return 1


def test_a_warm_start_policy_taking_info_gets_the_envs_info():
    policy = InfoPolicy()
    train(ChainEnv(), 20, DQNConfig(learning_starts=5, warm_start_episodes=3), warm_start_policy=policy)
    assert policy.resets == 3 and len(policy.infos) >= 3 and all(isinstance(i, dict) for i in policy.infos)
    assert any("state" in i for i in policy.infos)  # the info of env.step, after the reset's {}


def test_callback_returning_false_stops():
    infos = []
    agent = train(ContextBanditEnv(), 1000, DQNConfig(learning_starts=10),
                  callback=lambda i: (infos.append(i), i.episode < 9)[1])
    assert len(infos) == 10 and agent.trained_steps == 10


class BadObsEnv(gym.Env):
    observation_space = gym.spaces.Box(-1, 1, (2,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        return np.zeros(2, np.float32), {}

    def step(self, action):
        return np.array([np.nan, 0.0], np.float32), 0.0, False, False, {}


def test_rejects_unsupported_envs_and_bad_observations():
    class ImageEnv(BadObsEnv):
        observation_space = gym.spaces.Box(0, 1, (2, 2), np.float32)

    class ContinuousEnv(BadObsEnv):
        action_space = gym.spaces.Box(-1, 1, (1,), np.float32)

    with pytest.raises(TypeError, match="1-D Box"):
        train(ImageEnv(), 10)
    with pytest.raises(TypeError, match="Discrete"):
        train(ContinuousEnv(), 10)
    with pytest.raises(ValueError, match="not finite"):
        train(BadObsEnv(), 10)
    with pytest.raises(ValueError, match="outside range"):
        train(ChainEnv(), 10, warm_start_policy=ConstantPolicy(2))
    with pytest.raises(ValueError, match="3 values, expected 4"):
        DQNAgent(4, 2).act([0.0, 0.0, 0.0])


def weights(agent):
    return {k: v.clone() for k, v in agent.q_net.state_dict().items()}


def test_seeded_runs_are_identical_and_seeds_matter():
    def run(seed):
        return train(ChainEnv(reward_noise=0.1), 400, DQNConfig(learning_starts=50, batch_size=16, seed=seed),
                     warm_start_policy=RandomPolicy(2, seed=7))
    a, b, c = run(3), run(3), run(4)
    wa, wb, wc = weights(a), weights(b), weights(c)
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert not all(torch.equal(wa[k], wc[k]) for k in wa)
    assert torch.get_num_threads() >= 1 and not torch.are_deterministic_algorithms_enabled()  # restored
