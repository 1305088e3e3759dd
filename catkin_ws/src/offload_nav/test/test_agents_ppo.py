"""PPO: GAE, the config, learning a trivially learnable env, determinism."""
import numpy as np
import pytest
import torch

from offload_nav.agents import PPOAgent, PPOConfig, evaluate_policy
from offload_nav.agents.ppo import RolloutBuffer, train
from support.toy_envs import ChainEnv, ContextBanditEnv
from offload_nav.core.params import ConfigError


def test_defaults_are_the_thesis_setup():
    c = PPOConfig()
    assert c.learning_rate == 1e-3 and c.actor_hidden == [64, 32] and c.critic_hidden == [64, 32]
    agent = PPOAgent(10, 2, c)
    widths = [m.out_features for m in agent.actor.net if isinstance(m, torch.nn.Linear)]
    assert widths == [64, 32, 2]
    assert [m.out_features for m in agent.critic.net if isinstance(m, torch.nn.Linear)] == [64, 32, 1]
    assert isinstance(agent.optimizer, torch.optim.Adam) and agent.optimizer.param_groups[0]["lr"] == 1e-3
    with pytest.raises(ConfigError, match="batch_size"):
        PPOConfig(n_steps=32, batch_size=64)
    with pytest.raises(ConfigError, match="actor_hidden"):
        PPOConfig(actor_hidden=[64, -1])


def test_gae_matches_a_hand_computation():
    buf = RolloutBuffer(4, 1)
    # rewards, values, done after step 1 (an episode boundary inside the rollout)
    for r, v, d in [(1.0, 0.5, False), (2.0, 0.4, True), (0.0, 0.3, False), (1.0, 0.2, False)]:
        buf.add([0.0], 0, 0.0, r, v, d)
    g, lam, last = 0.9, 0.8, 0.7
    d3 = 1.0 + g * last - 0.2
    d2 = 0.0 + g * 0.2 - 0.3
    d1 = 2.0 - 0.4                      # terminal: no bootstrap
    d0 = 1.0 + g * 0.4 - 0.5
    a3, a2, a1 = d3, d2 + g * lam * d3, d1
    a0 = d0 + g * lam * a1
    adv, ret = buf.advantages(last, g, lam)
    np.testing.assert_allclose(adv, [a0, a1, a2, a3], rtol=1e-6)
    np.testing.assert_allclose(ret, np.array([a0, a1, a2, a3]) + [0.5, 0.4, 0.3, 0.2], rtol=1e-6)


def test_ppo_learns_a_contextual_bandit():
    env = ContextBanditEnv()  # best arms 0, 1, 1
    config = PPOConfig(n_steps=256, batch_size=64)
    before = PPOAgent(3, 2, config)
    p0 = np.array([before.probabilities(s) for s in np.eye(3)])
    assert np.allclose(p0, 0.5, atol=0.01)  # starts near uniform
    infos = []
    agent = train(env, 2048, config, callback=infos.append)
    p = np.array([agent.probabilities(s) for s in np.eye(3)])
    best = env.optimal_q().argmax(axis=1)
    assert (p[np.arange(3), best] > 0.9).all()
    early = np.mean([i.episode_return for i in infos[:256]])
    late = np.mean([i.episode_return for i in infos[-256:]])
    assert late > early + 0.2
    assert evaluate_policy(env, agent, 100).mean() > evaluate_policy(env, before, 100).mean() + 0.2
    assert infos[-1].stats["updates"] == 8 and infos[-1].epsilon is None
    assert {"policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction"} <= set(infos[-1].stats)


def test_ppo_learns_the_chain():
    env = ChainEnv()
    agent = train(env, 6000, PPOConfig(gamma=0.9, n_steps=512))
    assert [agent.act(s) for s in np.eye(4, dtype=np.float32)] == list(env.optimal_q(0.9).argmax(axis=1))


def test_ppo_is_deterministic_given_the_seed():
    def run(seed):
        a = train(ChainEnv(reward_noise=0.1, max_steps=3), 300, PPOConfig(n_steps=64, batch_size=16, n_epochs=2,
                                                                       seed=seed))
        return {k: v.clone() for k, v in a.actor.state_dict().items()}
    a, b, c = run(0), run(0), run(1)
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not all(torch.equal(a[k], c[k]) for k in a)
