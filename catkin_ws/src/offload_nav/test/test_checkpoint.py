"""Checkpoints: atomic files, the replay buffer's state, and resuming a run (after a stop, a crash
or a SIGKILL) to exactly the state of a run that was never interrupted."""
import dataclasses
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import torch

from offload_nav.agents import CheckpointError, DQNConfig, PPOConfig, RandomPolicy, load_checkpoint
from offload_nav.agents import dqn, ppo
from offload_nav.agents.checkpoint import atomic_write, checkpoint_path
from offload_nav.agents.replay import ReplayBuffer
from support.toy_envs import ChainEnv

from support.reliability_log import record

SRC = Path(__file__).resolve().parents[1] / "src"


# --- atomic files and the replay buffer -------------------------------------------------------
def test_atomic_write_keeps_the_old_file_when_writing_fails(tmp_path):
    path = tmp_path / "f.bin"
    atomic_write(path, lambda fh: fh.write(b"old"))

    def broken(fh):
        fh.write(b"half")
        raise RuntimeError("disk on fire")
    with pytest.raises(RuntimeError):
        atomic_write(path, broken)
    assert path.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["f.bin"]
    atomic_write(path, lambda fh: fh.write(b"new"))
    assert path.read_bytes() == b"new"


def test_replay_buffer_wraps_and_round_trips(tmp_path):
    buf = ReplayBuffer(5, 2)
    for i in range(7):
        buf.add([i, -i], i % 2, float(i), [i + 1, -i - 1], i == 6)
    assert len(buf) == 5 and buf.pos == 2
    assert buf.rewards.tolist() == [5.0, 6.0, 2.0, 3.0, 4.0] and buf.dones.tolist() == [0, 1, 0, 0, 0]
    buf.save(tmp_path / "replay.npz")
    again = ReplayBuffer.load(tmp_path / "replay.npz")
    for name in ("obs", "next_obs", "actions", "rewards", "dones"):
        np.testing.assert_array_equal(getattr(again, name), getattr(buf, name))
    assert (again.pos, again.size) == (2, 5)
    b1, b2 = buf.sample(8, np.random.default_rng(1)), again.sample(8, np.random.default_rng(1))
    assert all(torch.equal(x, y) for x, y in zip(b1, b2))
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(6, 2).load_state_dict(buf.state_dict())
    # a pickle in an .npz is never loaded
    np.savez(tmp_path / "evil.npz", meta=np.array([object()], dtype=object))
    with pytest.raises(ValueError):
        ReplayBuffer.load(tmp_path / "evil.npz")


# --- resuming ---------------------------------------------------------------------------------
N = 600
CONFIG = dict(learning_starts=60, batch_size=16, hidden=[16, 16], checkpoint_interval=40, seed=11)


def env():
    return ChainEnv(reward_noise=0.1, max_steps=6)  # random starts and rewards: the env's RNG matters


def dqn_state(agent):
    state = agent.state_dict()
    return {"q": state["q_net"], "target": state["target_net"], "adam": state["optimizer"]["state"]}


def assert_same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], dict):
            assert_same(a[k], b[k])
        elif isinstance(a[k], torch.Tensor):
            assert torch.equal(a[k], b[k]), k
        else:
            assert a[k] == b[k], k


def rows(infos):
    return [(i.phase, i.episode, i.episode_return, i.length, i.global_step, i.epsilon, i.loss) for i in infos]


@pytest.fixture(scope="module")
def straight_dqn():
    infos = []
    agent = dqn.train(env(), N, DQNConfig(**CONFIG), warm_start_policy=RandomPolicy(2, seed=3),
                      callback=infos.append)
    return agent, infos


def test_dqn_resumes_after_a_stop_to_the_same_state(tmp_path, straight_dqn):
    straight, straight_infos = straight_dqn
    first = []
    dqn.train(env(), N, DQNConfig(**CONFIG), warm_start_policy=RandomPolicy(2, seed=3), checkpoint_dir=tmp_path,
              callback=lambda i: (first.append(i), i.global_step < N // 2)[1])
    ckpt = load_checkpoint(checkpoint_path(tmp_path))
    assert not ckpt["finished"] and ckpt["counters"]["global_step"] == first[-1].global_step >= N // 2
    second = []
    resumed = dqn.train(env(), N, DQNConfig(**CONFIG), checkpoint_dir=tmp_path, callback=second.append)
    assert_same(dqn_state(resumed), dqn_state(straight))
    assert rows(first + second) == rows(straight_infos)
    assert load_checkpoint(checkpoint_path(tmp_path))["finished"]


@pytest.mark.reliability
def test_dqn_resumes_after_sigkill_to_the_same_state(tmp_path, straight_dqn):
    straight, straight_infos = straight_dqn
    script = textwrap.dedent(f"""
        import os, signal, sys
        sys.path.insert(0, {str(SRC)!r})
        sys.path.insert(0, {str(Path(__file__).resolve().parent)!r})
        from offload_nav.agents import DQNConfig, RandomPolicy, dqn
        from support.toy_envs import ChainEnv

        def callback(info):
            if info.global_step >= {N // 2}:
                os.kill(os.getpid(), signal.SIGKILL)  # no clean-up of any kind

        dqn.train(ChainEnv(reward_noise=0.1, max_steps=6), {N}, DQNConfig(**{CONFIG!r}),
                  warm_start_policy=RandomPolicy(2, seed=3), checkpoint_dir={str(tmp_path)!r}, callback=callback)
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    ckpt = load_checkpoint(checkpoint_path(tmp_path))
    done = ckpt["counters"]["global_step"]
    assert N // 2 - 2 * CONFIG["checkpoint_interval"] <= done < N // 2 and not ckpt["finished"]
    second = []
    resumed = dqn.train(env(), N, DQNConfig(**CONFIG), checkpoint_dir=tmp_path, callback=second.append)
    assert_same(dqn_state(resumed), dqn_state(straight))
    assert rows(second) == rows([i for i in straight_infos if i.phase == "train" and i.global_step > done])
    record("dqn_sigkill_resume", faults=1, runs=1)


def test_dqn_resumes_after_an_exception(tmp_path, straight_dqn):
    straight, _ = straight_dqn

    def crash(info):
        if info.global_step >= 450:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        dqn.train(env(), N, DQNConfig(**CONFIG), warm_start_policy=RandomPolicy(2, seed=3),
                  checkpoint_dir=tmp_path, callback=crash)
    assert not torch.are_deterministic_algorithms_enabled()  # the torch settings were restored
    resumed = dqn.train(env(), N, DQNConfig(**CONFIG), checkpoint_dir=tmp_path)
    assert_same(dqn_state(resumed), dqn_state(straight))


def test_ppo_resumes_after_a_stop_to_the_same_state(tmp_path):
    config = PPOConfig(n_steps=64, batch_size=16, n_epochs=3, checkpoint_interval=30, seed=4)
    straight_infos = []
    straight = ppo.train(env(), 500, config, callback=straight_infos.append)
    first, second = [], []
    ppo.train(env(), 500, config, checkpoint_dir=tmp_path,
              callback=lambda i: (first.append(i), i.global_step < 230)[1])
    assert load_checkpoint(checkpoint_path(tmp_path))["rollout"]["meta"][2] > 0  # a partial rollout was saved
    resumed = ppo.train(env(), 500, config, checkpoint_dir=tmp_path, callback=second.append)
    a, b = resumed.state_dict(), straight.state_dict()
    assert_same({"actor": a["actor"], "critic": a["critic"], "adam": a["optimizer"]["state"]},
                {"actor": b["actor"], "critic": b["critic"], "adam": b["optimizer"]["state"]})
    assert rows(first + second) == rows(straight_infos)


def test_a_finished_run_is_not_trained_again(tmp_path):
    class CountingEnv(ChainEnv):
        steps_taken = 0

        def step(self, action):
            CountingEnv.steps_taken += 1
            return super().step(action)
    first = dqn.train(CountingEnv(), 100, DQNConfig(learning_starts=20), checkpoint_dir=tmp_path)
    taken = CountingEnv.steps_taken
    again = dqn.train(CountingEnv(), 100, DQNConfig(learning_starts=20), checkpoint_dir=tmp_path)
    assert CountingEnv.steps_taken == taken
    assert_same(dqn_state(first), dqn_state(again))


def test_a_checkpoint_of_another_run_is_refused(tmp_path):
    dqn.train(env(), 100, DQNConfig(learning_starts=20), checkpoint_dir=tmp_path)
    with pytest.raises(CheckpointError, match="learning_rate"):
        dqn.train(env(), 100, DQNConfig(learning_starts=20, learning_rate=1e-2), checkpoint_dir=tmp_path)
    with pytest.raises(CheckpointError, match="total_steps=100"):
        dqn.train(env(), 200, DQNConfig(learning_starts=20), checkpoint_dir=tmp_path)
    with pytest.raises(CheckpointError, match="'dqn' run"):
        ppo.train(env(), 100, PPOConfig(n_steps=32, batch_size=16), checkpoint_dir=tmp_path)
    # only the checkpoint interval may change between the run and its resume
    dqn.train(env(), 100, DQNConfig(learning_starts=20, checkpoint_interval=7), checkpoint_dir=tmp_path)
    # resume=False starts afresh and overwrites
    dqn.train(env(), 200, DQNConfig(learning_starts=20), checkpoint_dir=tmp_path, resume=False)
    assert load_checkpoint(checkpoint_path(tmp_path))["total_steps"] == 200


def test_a_damaged_checkpoint_is_reported(tmp_path):
    dqn.train(env(), 100, DQNConfig(learning_starts=20), checkpoint_dir=tmp_path)
    path = checkpoint_path(tmp_path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3])
    with pytest.raises(CheckpointError, match=f"{path}.*truncated"):
        dqn.train(env(), 100, DQNConfig(learning_starts=20), checkpoint_dir=tmp_path)


def test_the_checkpoint_holds_the_whole_training_state(tmp_path):
    config = DQNConfig(learning_starts=20, checkpoint_interval=10)
    dqn.train(env(), 100, config, checkpoint_dir=tmp_path)
    ckpt = torch.load(checkpoint_path(tmp_path), weights_only=True)  # plain data: loads weights-only
    assert {"agent", "replay", "numpy_rng", "torch_rng", "counters", "config", "total_steps"} <= set(ckpt)
    assert {"q_net", "target_net", "optimizer"} <= set(ckpt["agent"])
    assert ckpt["counters"]["global_step"] == 100 and ckpt["config"] == dataclasses.asdict(config)
    assert int(ckpt["replay"]["meta"][3]) == 100 and json.loads(ckpt["numpy_rng"])["bit_generator"] == "PCG64"
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]
