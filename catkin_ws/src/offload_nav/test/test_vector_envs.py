"""Training with N envs stepped together (``train --envs N``): two envs in their own processes learn the
toy tasks, count every step, report every episode of both, store true final observations, are
deterministic and resume from a checkpoint. (That one env gives the numbers of before, and two the
same numbers as ever: test_training_digests.py.)"""
import functools

import numpy as np
import pytest
import torch

from offload_nav.agents import CheckpointError, DQNConfig, PPOConfig, RandomPolicy, dqn, evaluate_policy, ppo
from offload_nav.agents.checkpoint import checkpoint_path, load_checkpoint
from offload_nav.core.vector_env import EnvBatch, make_vector_env
from support.toy_envs import ChainEnv, ContextBanditEnv, tagged

BANDIT = dict(payoff=((1.0, 0.0), (0.0, 1.0), (0.3, 0.7)), noise_features=3)


def vector(env_class, n=2, asynchronous=True, **kwargs):
    return make_vector_env([functools.partial(tagged, env_class, i, **kwargs) for i in range(n)], asynchronous)


@pytest.fixture(scope="module")
def bandits():
    """Two bandits in their own processes, shared by the tests that only train on them (the trainers
    reset every env at the start of a run)."""
    envs = vector(ContextBanditEnv, **BANDIT)
    yield envs
    envs.close()


def state(agent):
    """Every tensor of an agent's state (networks and optimizer) by name."""
    out = {}

    def walk(x, name):
        if isinstance(x, torch.Tensor):
            out[name] = x
        elif isinstance(x, dict):
            for k, v in x.items():
                walk(v, f"{name}/{k}")
    walk(agent.state_dict(), "")
    return out


def assert_same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k


# --- two envs ---------------------------------------------------------------------------------
class Oracle:
    def __init__(self, q_star):
        self.q_star = q_star

    def reset(self):
        pass

    def act(self, obs, info=None):
        return int(self.q_star[int(np.argmax(obs[:len(self.q_star)]))].argmax())


@pytest.mark.parametrize("double", [True, False], ids=["ddqn", "dqn"])
def test_two_envs_dqn_learns_the_bandit(bandits, double):
    env = ContextBanditEnv(**BANDIT)
    infos = []
    agent = dqn.train(bandits, 601, DQNConfig(double=double, learning_starts=100, batch_size=32, hidden=[32, 32],
                                              learning_rate=2e-3), callback=infos.append)
    assert agent.trained_steps == 601 and agent.observation_names == env.observation_names
    returns = evaluate_policy(env, agent, 100, seed=5)
    np.testing.assert_allclose(returns, evaluate_policy(env, Oracle(env.optimal_q()), 100, seed=5))
    q = np.array([agent.q_values(np.r_[np.eye(3)[c], np.zeros(3)].astype(np.float32)) for c in range(3)])
    np.testing.assert_allclose(q, env.optimal_q(), atol=0.1)
    # every step is an episode here: all 601 reported, both envs in each full vector step, env 0 alone
    # in the last one (cut at total_steps)
    assert [i.global_step for i in infos] == [2 * (k // 2 + 1) for k in range(600)] + [601]
    assert [i.env for i in infos] == [0, 1] * 300 + [0]
    assert all(i.info["tag"] == i.env for i in infos)   # each episode's own env's info
    assert [i.episode for i in infos] == list(range(601))
    eps = [i.epsilon for i in infos]
    assert eps[0] == 1.0 and eps[1] < 1.0 and eps[-1] == 0.0   # on the global step: env 1 is a step on


def test_two_envs_ppo_learns_the_bandit(bandits):
    env = ContextBanditEnv(**BANDIT)
    infos = []
    agent = ppo.train(bandits, 2048, PPOConfig(n_steps=256, batch_size=64), callback=infos.append)
    p = np.array([agent.probabilities(np.r_[np.eye(3)[c], np.zeros(3)].astype(np.float32)) for c in range(3)])
    assert (p[np.arange(3), env.optimal_q().argmax(axis=1)] > 0.9).all()
    assert len(infos) == 2048 and {i.env for i in infos} == {0, 1}
    # a rollout is 128 steps of each env: 256 transitions per update, as with one env
    assert infos[-1].stats["updates"] == 8


def test_two_envs_store_true_final_observations_and_keep_truncation_apart(tmp_path):
    envs = vector(ChainEnv, max_steps=2)
    infos = []
    try:
        dqn.train(envs, 300, DQNConfig(learning_starts=400), checkpoint_dir=tmp_path, callback=infos.append)
    finally:
        envs.close()
    assert any(i.truncated for i in infos) and any(i.terminated for i in infos)
    replay = load_checkpoint(checkpoint_path(tmp_path))["replay"]
    s, a = replay["obs"].numpy().argmax(axis=1), replay["actions"].numpy()
    s_next, done = replay["next_obs"].numpy().argmax(axis=1), replay["dones"].numpy()
    assert len(a) == 300
    right = (a == 1) & (s < 3)
    # every stored transition follows the chain (a reset observation in place of the final one would
    # put the robot in a random state); quitting or reaching the goal terminates, the time limit does not
    assert (s_next[right] == s[right] + 1).all() and (s_next[~right] == s[~right]).all()
    assert (done == ~right).all()


def test_two_envs_are_deterministic_for_a_seed(bandits):
    def run(seed):
        return state(dqn.train(bandits, 300, DQNConfig(learning_starts=50, batch_size=16, seed=seed)))
    a, b, c = run(1), run(1), run(2)
    assert_same(a, b)
    assert not all(torch.equal(a[k], c[k]) for k in a if "net" in k)


def test_two_envs_resume_from_a_checkpoint(tmp_path, bandits):
    config = DQNConfig(learning_starts=50, batch_size=16, checkpoint_interval=40)
    first, second = [], []
    dqn.train(bandits, 400, config, checkpoint_dir=tmp_path,
              callback=lambda i: (first.append(i), i.global_step < 150)[1])
    ckpt = load_checkpoint(checkpoint_path(tmp_path))
    # a stop saves at the vector step's end, after reporting both of its episodes
    assert ckpt["counters"]["global_step"] == 150 == first[-1].global_step and ckpt["envs"] == 2
    assert ckpt["counters"]["episodes"] == len(first) == 150 and not ckpt["finished"]
    agent = dqn.train(bandits, 400, config, checkpoint_dir=tmp_path, callback=second.append)
    assert second[0].global_step == 152 and second[0].episode == 150   # it continued, not from 0
    assert agent.trained_steps == 400 and len(first) + len(second) == 400
    assert load_checkpoint(checkpoint_path(tmp_path))["finished"]


def test_a_two_env_checkpoint_resumes_with_one_env_or_is_refused(tmp_path, bandits):
    dqn_dir, ppo_dir = tmp_path / "dqn", tmp_path / "ppo"
    config = DQNConfig(learning_starts=50, batch_size=16)
    dqn.train(bandits, 300, config, checkpoint_dir=dqn_dir, callback=lambda i: i.global_step < 100)
    infos = []
    agent = dqn.train(ContextBanditEnv(**BANDIT), 300, config, checkpoint_dir=dqn_dir, callback=infos.append)
    assert infos[0].global_step == 101 and agent.trained_steps == 300   # DQN: the buffer is one list
    # PPO: a partial rollout holds the steps of each env; it only continues with as many envs
    pconfig = PPOConfig(n_steps=64, batch_size=16)
    ppo.train(bandits, 300, pconfig, checkpoint_dir=ppo_dir, callback=lambda i: i.global_step < 100)
    with pytest.raises(CheckpointError, match=r"partial PPO rollout of 2 env\(s\).*--envs 2.*--no-resume"):
        ppo.train(ContextBanditEnv(**BANDIT), 300, pconfig, checkpoint_dir=ppo_dir)
    assert ppo.train(bandits, 300, pconfig, checkpoint_dir=ppo_dir).trained_steps == 300


def test_a_resumed_ppo_rollout_cuts_the_interrupted_episodes(tmp_path):
    """The episodes running at the checkpoint are not continued: their last stored step is ended as a
    time limit ends one (done, bootstrapped), not linked to the fresh episode after it."""
    config = PPOConfig(n_steps=64, batch_size=16, checkpoint_interval=10)
    envs = vector(ChainEnv, max_steps=20)
    try:
        ppo.train(envs, 200, config, checkpoint_dir=tmp_path, callback=lambda i: i.global_step < 30)
        ckpt = load_checkpoint(checkpoint_path(tmp_path))
        pos = int(ckpt["rollout"]["meta"][2])
        open_envs = [i for i in range(2) if not ckpt["rollout"]["dones"][pos - 1, i]]
        assert pos > 0 and open_envs, "no episode was running at the checkpoint: change the stop step"
        seen = {}

        def spy(self, rollout, *args, _update=ppo.PPOAgent.update):
            seen.setdefault("dones", rollout.dones[pos - 1].copy())
            seen.setdefault("rewards", rollout.rewards[pos - 1].copy())
            return _update(self, rollout, *args)
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(ppo.PPOAgent, "update", spy)
            agent = ppo.train(envs, 200, config, checkpoint_dir=tmp_path)
    finally:
        envs.close()
    assert agent.trained_steps == 200
    saved = ckpt["rollout"]["rewards"][pos - 1].numpy()
    for i in open_envs:
        assert seen["dones"][i] == 1.0 and seen["rewards"][i] != saved[i]   # + gamma * V(cut state)


def test_the_worker_processes_have_no_torch_and_one_blas_thread(bandits):
    for proc in bandits.processes:
        with open(f"/proc/{proc.pid}/maps") as fh:
            assert "libtorch" not in fh.read()
        with open(f"/proc/{proc.pid}/environ", "rb") as fh:
            environ = dict(kv.split(b"=", 1) for kv in fh.read().split(b"\0") if b"=" in kv)
        assert environ[b"OMP_NUM_THREADS"] == b"1" and environ[b"OPENBLAS_NUM_THREADS"] == b"1"


def test_env_batch_refuses_an_autoresetting_vector_env():
    import gymnasium as gym
    envs = gym.vector.SyncVectorEnv([ChainEnv, ChainEnv])   # autoreset NEXT_STEP: would hide the final obs
    with pytest.raises(ValueError, match="autoreset_mode=DISABLED"):
        EnvBatch(envs)
    with pytest.raises(ValueError, match="warm_start_env"):
        dqn.train(vector(ChainEnv, asynchronous=False), 10, warm_start_policy=RandomPolicy(2))


def test_a_vector_env_of_plain_infos_is_unbatched():
    """A vector env built without make_vector_env (gymnasium's batched infos): each episode still gets
    its own env's info."""
    import gymnasium as gym
    envs = gym.vector.SyncVectorEnv([functools.partial(tagged, ChainEnv, i) for i in range(2)],
                                    autoreset_mode=gym.vector.AutoresetMode.DISABLED)
    infos = []
    dqn.train(envs, 60, DQNConfig(learning_starts=10), callback=infos.append)
    assert {i.env for i in infos} == {0, 1} and all(i.info["tag"] == i.env and "state" in i.info for i in infos)
