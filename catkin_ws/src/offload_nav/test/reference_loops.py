"""The single-env training loops as they were before ``train --envs`` (commit 290e08f, issue 15), frozen
here verbatim (only renamed) so a test can check that the loops of today, given one env, still repeat
them step for step and weight for weight. Not used by the package."""
from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np

from offload_nav.agents.checkpoint import RunCheckpoint, arrays_to_tensors, tensors_to_arrays
from offload_nav.agents.common import (Callback, EpisodeInfo, callback_says_stop, check_observation,
                                      deterministic_torch, episode_seed, mean_or_none, space_sizes)
from offload_nav.agents.dqn import DQNAgent, DQNConfig, _check_action, linear_schedule, observation_names_of
from offload_nav.agents.policies import Policy
from offload_nav.agents.ppo import PPOAgent, PPOConfig
from offload_nav.agents.replay import ReplayBuffer
from offload_nav.core.params import validate


def train_dqn(env, total_steps: int, config: Optional[DQNConfig] = None, *, callback: Optional[Callback] = None,
          checkpoint_dir=None, warm_start_policy: Optional[Policy] = None, resume: bool = True) -> DQNAgent:
    """Trains a (Double) DQN agent on ``env`` for ``total_steps`` env steps and returns it.

    ``env``: any gymnasium env with a 1-D Box observation and a Discrete action space; it is reset
    with a seed drawn from the run's generator at every episode. ``callback(EpisodeInfo)`` runs after
    each episode (see :mod:`.common`); returning False stops. ``checkpoint_dir``: checkpoints go to
    ``checkpoint_dir/checkpoint.pt`` (see :mod:`.checkpoint`) every ``config.checkpoint_interval``
    steps (at the next episode end), on a stop and at the end; with ``resume`` and an existing
    checkpoint the run continues from it (CheckpointError when it is from another run: algorithm,
    config, total_steps or spaces differ). A finished checkpoint returns its agent at once.
    ``warm_start_policy``: anything with ``act(obs)`` (called ``act(obs, info)`` with the env's info
    when it takes a second argument; its ``reset()``, if any, before each episode);
    ``config.warm_start_episodes`` of its
    episodes go into the buffer first (fresh runs only; a stop requested during them writes no
    checkpoint). Training runs single-threaded with
    deterministic torch: the same config and env give bit-identical weights.
    """
    config = config or DQNConfig()
    validate(config, "DQNConfig")
    if int(total_steps) < 1:
        raise ValueError(f"total_steps must be >= 1, got {total_steps}")
    total_steps = int(total_steps)
    obs_size, n_actions = space_sizes(env)
    config_dict = dataclasses.asdict(config)
    with deterministic_torch():
        rng = np.random.default_rng(config.seed)
        agent = DQNAgent(obs_size, n_actions, config, observation_names_of(env, obs_size))
        buffer = ReplayBuffer(config.buffer_size, obs_size)
        count = {"global_step": 0, "episodes": 0, "warm_episodes": 0, "gradient_steps": 0,
                 "last_checkpoint_step": 0}
        run = RunCheckpoint(checkpoint_dir, "dqn", config_dict, total_steps, obs_size, n_actions,
                            config.checkpoint_interval)
        exploration_steps = config.exploration_fraction * total_steps

        def save(finished: bool) -> None:
            run.save(agent, rng, count, finished, replay=arrays_to_tensors(buffer.state_dict()))

        # --- resume, or warm-start the buffer --------------------------------------------------
        ckpt = run.resume(agent, rng, count) if resume else None
        if ckpt is not None:
            buffer.load_state_dict(tensors_to_arrays(ckpt["replay"]))
            if ckpt["finished"]:
                return agent
        elif warm_start_policy is not None:
            for _ in range(config.warm_start_episodes):
                warm_start_policy.reset()
                obs, info = env.reset(seed=episode_seed(rng))
                obs = check_observation(obs, obs_size, "env.reset")
                ret, length, done = 0.0, 0, False
                while not done:
                    action = _check_action(warm_start_policy.act(obs, info), n_actions, "warm_start_policy.act")
                    next_obs, reward, terminated, truncated, info = env.step(action)
                    next_obs = check_observation(next_obs, obs_size, "env.step")
                    buffer.add(obs, action, float(reward), next_obs, terminated)
                    ret, length, done, obs = ret + float(reward), length + 1, terminated or truncated, next_obs
                stop = callback_says_stop(callback, EpisodeInfo(
                    "warm_start", count["warm_episodes"], ret, length, 0, total_steps, bool(terminated),
                    bool(truncated), info=dict(info)))
                count["warm_episodes"] += 1
                if stop:  # nothing learnt yet: no checkpoint, a new run starts afresh
                    return agent

        # --- the loop --------------------------------------------------------------------------
        obs = None
        while count["global_step"] < total_steps:
            if obs is None:  # a new episode
                obs, _ = env.reset(seed=episode_seed(rng))
                obs = check_observation(obs, obs_size, "env.reset")
                ret, length, losses, q_means = 0.0, 0, [], []
            # epsilon-greedy action
            epsilon = linear_schedule(config.start_e, config.end_e, exploration_steps, count["global_step"])
            if rng.random() < epsilon:
                action = int(rng.integers(n_actions))
            else:
                action = agent.act(obs)
            next_obs, reward, terminated, truncated, info = env.step(action)
            next_obs = check_observation(next_obs, obs_size, "env.step")
            buffer.add(obs, action, float(reward), next_obs, terminated)  # done = terminated only
            obs = next_obs
            ret, length = ret + float(reward), length + 1
            count["global_step"] += 1
            agent.trained_steps = count["global_step"]

            # learning
            if len(buffer) >= config.learning_starts:
                if count["global_step"] % config.train_frequency == 0:
                    losses.append(agent.train_step(buffer.sample(config.batch_size, rng)))
                    q_means.append(agent.last_q_mean)
                    count["gradient_steps"] += 1
                if count["global_step"] % config.target_update_interval == 0:
                    agent.update_target()

            # end of an episode: report, maybe checkpoint (between episodes, so resumes are exact)
            if terminated or truncated:
                obs = None
                stop = callback_says_stop(callback, EpisodeInfo(
                    "train", count["episodes"], ret, length, count["global_step"], total_steps,
                    bool(terminated), bool(truncated), epsilon=float(epsilon), loss=mean_or_none(losses),
                    stats={"q_mean": mean_or_none(q_means), "gradient_steps": count["gradient_steps"]},
                    info=dict(info)))
                count["episodes"] += 1
                if stop:
                    save(finished=False)
                    return agent
                if run.due(count):
                    save(finished=False)
        save(finished=True)
        return agent


class OldRolloutBuffer:
    """``n_steps`` transitions of the current policy (numpy arrays) and their GAE advantages."""

    FIELDS = ("obs", "actions", "logps", "rewards", "values", "dones")

    def __init__(self, n_steps: int, obs_size: int):
        self.n_steps, self.obs_size = n_steps, obs_size
        self.obs = np.zeros((n_steps, obs_size), np.float32)
        self.actions = np.zeros(n_steps, np.int64)
        self.logps = np.zeros(n_steps, np.float32)
        self.rewards = np.zeros(n_steps, np.float32)
        self.values = np.zeros(n_steps, np.float32)
        self.dones = np.zeros(n_steps, np.float32)   # the episode ended after this step
        self.pos = 0

    @property
    def full(self) -> bool:
        return self.pos >= self.n_steps

    def add(self, obs, action: int, logp: float, reward: float, value: float, done: bool) -> None:
        i = self.pos
        self.obs[i], self.actions[i], self.logps[i] = obs, action, logp
        self.rewards[i], self.values[i], self.dones[i] = reward, value, float(done)
        self.pos += 1

    def advantages(self, last_value: float, gamma: float, lam: float) -> tuple[np.ndarray, np.ndarray]:
        """GAE(lambda) advantages and the returns (advantage + value) of the full rollout."""
        adv = np.zeros(self.n_steps, np.float64)
        gae = 0.0
        for t in reversed(range(self.n_steps)):
            next_value = last_value if t == self.n_steps - 1 else float(self.values[t + 1])
            nonterminal = 1.0 - float(self.dones[t])
            delta = float(self.rewards[t]) + gamma * next_value * nonterminal - float(self.values[t])
            gae = delta + gamma * lam * nonterminal * gae
            adv[t] = gae
        return adv.astype(np.float32), (adv + self.values).astype(np.float32)

    def state_dict(self) -> dict:
        n = self.pos
        state = {name: getattr(self, name)[:n].copy() for name in self.FIELDS}
        state["meta"] = np.array([self.n_steps, self.obs_size, self.pos], np.int64)
        return state

    def load_state_dict(self, state: dict) -> None:
        n_steps, obs_size, pos = (int(v) for v in state["meta"])
        if (n_steps, obs_size) != (self.n_steps, self.obs_size) or not 0 <= pos <= n_steps:
            raise ValueError(f"rollout state for n_steps {n_steps}, obs {obs_size}, pos {pos} does not fit")
        for name in self.FIELDS:
            getattr(self, name)[:pos] = state[name]
        self.pos = pos


def train_ppo(env, total_steps: int, config: Optional[PPOConfig] = None, *, callback: Optional[Callback] = None,
          checkpoint_dir=None, resume: bool = True) -> PPOAgent:
    """Trains a PPO agent on ``env`` for ``total_steps`` env steps and returns it.

    Same contract as :func:`offload_nav.agents.dqn.train` (env reseeded every episode, the callback
    after each episode, checkpoints between episodes holding the partial rollout, exact resume,
    deterministic single-threaded torch), without the warm start.
    """
    config = config or PPOConfig()
    validate(config, "PPOConfig")
    if int(total_steps) < 1:
        raise ValueError(f"total_steps must be >= 1, got {total_steps}")
    total_steps = int(total_steps)
    obs_size, n_actions = space_sizes(env)
    config_dict = dataclasses.asdict(config)
    with deterministic_torch():
        rng = np.random.default_rng(config.seed)
        agent = PPOAgent(obs_size, n_actions, config, observation_names_of(env, obs_size))
        rollout = OldRolloutBuffer(config.n_steps, obs_size)
        count = {"global_step": 0, "episodes": 0, "updates": 0, "last_checkpoint_step": 0}
        last_stats: dict = {}
        run = RunCheckpoint(checkpoint_dir, "ppo", config_dict, total_steps, obs_size, n_actions,
                            config.checkpoint_interval)

        def save(finished: bool) -> None:
            run.save(agent, rng, count, finished, rollout=arrays_to_tensors(rollout.state_dict()),
                     last_stats=dict(last_stats))

        ckpt = run.resume(agent, rng, count) if resume else None
        if ckpt is not None:
            rollout.load_state_dict(tensors_to_arrays(ckpt["rollout"]))
            last_stats = dict(ckpt.get("last_stats", {}))
            if ckpt["finished"]:
                return agent

        obs = None
        while count["global_step"] < total_steps:
            if obs is None:  # a new episode
                obs, _ = env.reset(seed=episode_seed(rng))
                obs = check_observation(obs, obs_size, "env.reset")
                ret, length, losses = 0.0, 0, []
            action, logp, value = agent.sample(obs, rng)
            next_obs, reward, terminated, truncated, info = env.step(action)
            next_obs = check_observation(next_obs, obs_size, "env.step")
            stored_reward = float(reward)
            if truncated and not terminated:  # cut by a time limit: bootstrap from the final state
                stored_reward += config.gamma * agent.value(next_obs)
            rollout.add(obs, action, logp, stored_reward, value, terminated or truncated)
            ret, length = ret + float(reward), length + 1
            count["global_step"] += 1
            agent.trained_steps = count["global_step"]
            obs = None if (terminated or truncated) else next_obs

            if rollout.full:
                last_value = 0.0 if obs is None else agent.value(obs)
                last_stats = agent.update(rollout, last_value, rng)
                rollout.pos = 0
                count["updates"] += 1
                losses.append(last_stats["loss"])

            if obs is None:  # the episode ended: report, maybe checkpoint
                stop = callback_says_stop(callback, EpisodeInfo(
                    "train", count["episodes"], ret, length, count["global_step"], total_steps,
                    bool(terminated), bool(truncated), loss=mean_or_none(losses),
                    stats={**last_stats, "updates": count["updates"]}, info=dict(info)))
                count["episodes"] += 1
                if stop:
                    save(finished=False)
                    return agent
                if run.due(count):
                    save(finished=False)
        save(finished=True)
        return agent
