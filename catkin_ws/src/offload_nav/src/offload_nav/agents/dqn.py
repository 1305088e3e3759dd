"""DQN and Double DQN (Mnih et al. 2015; van Hasselt et al. 2016), after CleanRL's ``dqn.py``.

Pieces apart, as in stable-baselines3: the network is :class:`~.networks.QNetwork`, the buffer
:class:`~.replay.ReplayBuffer`, the update :class:`DQNAgent`, the run's scaffolding
:class:`~.training.TrainingRun`, and :func:`train` is the loop, readable top to bottom. One update on a batch (s, a, r, s', done) regresses Q(s, a) onto the target

    DQN:         y = r + gamma * (1 - done) * max_a' Q_target(s', a')
    Double DQN:  y = r + gamma * (1 - done) * Q_target(s', argmax_a' Q_online(s', a'))

(the online net selects, the target net evaluates) with the Huber loss (or MSE) and the gradient
norm clipped to ``max_grad_norm``. The target net follows the online one by a soft update
``theta_target <- tau * theta + (1 - tau) * theta_target`` every ``target_update_interval`` steps
(tau = 1 is a hard copy). Exploration is epsilon-greedy with epsilon falling linearly from
``start_e`` to ``end_e`` (default 0: the end of training is greedy) over ``exploration_fraction`` of
``total_steps``. Before learning, ``warm_start_episodes`` episodes of an optional heuristic policy
fill the buffer (they are not counted in ``total_steps``); learning starts once the buffer holds
``learning_starts`` transitions, warm-start ones included.

With an operator's corrections (``feedback``) each gradient step adds DQfD's large-margin loss on a
batch of the corrected states to the TD loss, and the corrected steps with a logged outcome make up a
fixed share of every TD batch; ``init_policy`` starts from a policy file's weights with little
exploration and no warm start. See :mod:`.feedback`. What a run is apart from the algorithm (the
env or vector env, checkpoints, resume, the callback) is :mod:`.training`'s.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
import torch
import torch.nn.functional as F

from offload_nav.agents import feedback as fb
from offload_nav.agents.checkpoint import arrays_to_tensors, tensors_to_arrays
from offload_nav.agents.common import (Callback, check_hidden, check_observation, deterministic_torch, mean_or_none,
                                      seeded_init, space_sizes)
from offload_nav.agents.networks import QNetwork
from offload_nav.agents.policies import Policy
from offload_nav.agents.replay import Batch, ReplayBuffer
from offload_nav.agents.training import TrainingRun
from offload_nav.core.params import param, validate


@dataclass
class DQNConfig:
    """Hyperparameters of DQN / Double DQN; see config/dqn.yaml."""
    learning_rate: float = param(5e-4, "Adam learning rate", lo=0.0, lo_open=True, hi=1.0)
    gamma: float = param(0.99, "Discount factor", lo=0.0, hi=1.0)
    buffer_size: int = param(50000, "Replay buffer capacity, transitions (the oldest are overwritten)",
                             lo=1, hi=100_000_000)
    batch_size: int = param(64, "Transitions per gradient step", lo=1, hi=65536)
    learning_starts: int = param(1000, "Learning starts once the buffer holds this many transitions "
                                       "(warm-start ones count)", lo=1)
    train_frequency: int = param(1, "Env steps per gradient step", lo=1)
    tau: float = param(0.005, "Soft target update rate: target <- tau * online + (1 - tau) * target "
                              "(1 = hard copy)", lo=0.0, lo_open=True, hi=1.0)
    target_update_interval: int = param(1, "Env steps between target updates", lo=1)
    exploration_fraction: float = param(0.5, "Fraction of total_steps over which epsilon falls from "
                                             "start_e to end_e", lo=0.0, hi=1.0)
    start_e: float = param(1.0, "Initial exploration rate epsilon", lo=0.0, hi=1.0)
    end_e: float = param(0.0, "Final exploration rate epsilon (0: greedy at the end of training)",
                         lo=0.0, hi=1.0)
    hidden: list = param([64, 64], "Widths of the Q-network's ReLU hidden layers")
    double: bool = param(True, "Double DQN target (online net selects, target net evaluates); "
                               "false: the DQN max target")
    huber: bool = param(True, "Huber (smooth L1, delta 1) TD loss; false: squared error")
    max_grad_norm: float = param(10.0, "Clip the gradient's global L2 norm to this (0: no clipping)",
                                 lo=0.0, hi=1e6)
    warm_start_episodes: int = param(5, "Episodes of the warm-start policy (when one is given) put in "
                                        "the buffer before learning", lo=0, hi=100000)
    seed: int = param(0, "Seed of the network initialisation, exploration, sampling and env resets",
                      lo=0, hi=2**31 - 1)
    checkpoint_interval: int = param(500, "With a checkpoint_dir: write a checkpoint at the first "
                                          "episode end after this many steps since the last one (a kill "
                                          "loses at most this much work)", lo=1)

    def __post_init__(self):
        validate(self, "DQNConfig")
        check_hidden(self.hidden, "hidden", "DQNConfig")


def linear_schedule(start_e: float, end_e: float, duration: float, t: int) -> float:
    """CleanRL's schedule: start_e at t = 0, falling linearly to end_e at t = duration, then flat."""
    if duration <= 0:
        return end_e
    slope = (end_e - start_e) / duration
    return max(slope * t + start_e, end_e) if end_e <= start_e else min(slope * t + start_e, end_e)


class DQNAgent(Policy):
    """The online and target Q-networks, their optimizer and one gradient update.

    ``act(obs)`` is greedy (the policy after training); exploration lives in :func:`train`."""

    def __init__(self, obs_size: int, n_actions: int, config: Optional[DQNConfig] = None,
                 observation_names: Optional[Sequence[str]] = None):
        self.config = config or DQNConfig()
        self.obs_size, self.n_actions = int(obs_size), int(n_actions)
        self.observation_names = list(observation_names) if observation_names is not None else None
        self.hidden = tuple(self.config.hidden)
        with seeded_init(self.config.seed):
            self.q_net = QNetwork(self.obs_size, self.n_actions, self.hidden)
        self.target_net = copy.deepcopy(self.q_net)
        self.target_net.requires_grad_(False)
        self.optimizer = torch.optim.Adam(self.q_net.parameters(), lr=self.config.learning_rate)
        self.trained_steps = 0
        self.last_q_mean: Optional[float] = None
        self.last_margin_loss: Optional[float] = None
        self.outcome = None     # what the run that trained it did (training.RunOutcome), set by train()
        # a fine-tune's reference: the initial Q-network, frozen (None: no anchor; see feedback.py)
        self.anchor_net: Optional[torch.nn.Module] = None
        self.anchor_weight, self.anchor_radius = 0.0, 0.0
        self.anchor_free: Optional[torch.Tensor] = None     # the corrected states: not held near them
        self._obs = torch.zeros(1, self.obs_size)

    @property
    def algorithm(self) -> str:
        return "ddqn" if self.config.double else "dqn"

    # --- acting ---------------------------------------------------------------------------
    def q_values(self, obs) -> np.ndarray:
        """Q(obs, .) of the online net as a float32 vector."""
        x = check_observation(obs, self.obs_size, "DQNAgent")
        with torch.inference_mode():
            self._obs[0] = torch.from_numpy(x)
            return self.q_net(self._obs)[0].numpy().copy()

    def act(self, obs, info=None) -> int:
        return int(np.argmax(self.q_values(obs)))

    # --- learning -------------------------------------------------------------------------
    def td_target(self, batch: Batch) -> torch.Tensor:
        """The regression target y of every transition of ``batch`` (see the module doc)."""
        with torch.no_grad():
            q_next = self.target_net(batch.next_obs)
            if self.config.double:
                best = self.q_net(batch.next_obs).argmax(dim=1, keepdim=True)
                next_value = q_next.gather(1, best).squeeze(1)
            else:
                next_value = q_next.max(dim=1).values
            return batch.rewards + self.config.gamma * (1.0 - batch.dones) * next_value

    def train_step(self, batch: Optional[Batch], demo: Optional[tuple[torch.Tensor, torch.Tensor]] = None,
                   margin: float = 0.8, weight: float = 1.0, anchor_obs: Optional[torch.Tensor] = None) -> float:
        """One gradient step on ``batch``; returns the loss (TD, plus ``weight`` x DQfD's margin loss on
        ``demo`` = (corrected states, the operator's actions) when given; ``batch`` None: that term alone;
        plus ``anchor_weight`` x the mean squared difference of Q(s, .) from :attr:`anchor_net`'s on
        ``anchor_obs``, when an anchor is set)."""
        loss = None
        if batch is not None:
            target = self.td_target(batch)
            q = self.q_net(batch.obs).gather(1, batch.actions.unsqueeze(1)).squeeze(1)
            loss = F.smooth_l1_loss(q, target) if self.config.huber else F.mse_loss(q, target)
        if demo is not None:
            j_e = fb.margin_loss(self.q_net(demo[0]), demo[1], margin)
            self.last_margin_loss = float(j_e.detach())
            loss = weight * j_e if loss is None else loss + weight * j_e
        if anchor_obs is not None and self.anchor_net is not None and self.anchor_weight > 0:
            with torch.no_grad():
                q_ref = self.anchor_net(anchor_obs)
                held_rows = fb.anchor_mask(anchor_obs, self.anchor_free, self.anchor_radius)
            drift = ((self.q_net(anchor_obs) - q_ref) ** 2).mean(dim=1)
            held = self.anchor_weight * (held_rows * drift).mean()
            loss = held if loss is None else loss + held
        if loss is None:
            raise ValueError("train_step needs a batch or corrections")
        self.optimizer.zero_grad()
        loss.backward()
        if self.config.max_grad_norm > 0:
            torch.nn.utils.clip_grad_norm_(self.q_net.parameters(), self.config.max_grad_norm)
        self.optimizer.step()
        if batch is not None:
            self.last_q_mean = float(q.detach().mean())
        return float(loss.detach())

    def learn(self, buffer: ReplayBuffer, rng: np.random.Generator, demos: Optional[fb.DemoSet] = None,
              feedback_config: Optional[fb.FeedbackConfig] = None) -> float:
        """One gradient step on a batch of ``buffer``; with corrections (``demos``) the batch's share of
        their transitions (``demo_replay_fraction``) and the margin loss on a batch of corrected states."""
        n = self.config.batch_size
        if demos is None:
            batch = buffer.sample(n, rng)
            return self.train_step(batch, anchor_obs=batch.obs)
        fc = feedback_config
        n_demo = demos.td_count(n, fc.demo_replay_fraction)
        batch = buffer.sample(n - n_demo, rng) if n_demo < n else None
        demo_batch = demos.replay.sample(n_demo, rng) if n_demo else None
        return self.train_step(fb.mixed_batch(batch, demo_batch), demos.sample_states(fc.demo_batch_size, rng),
                               fc.margin, fc.weight, anchor_obs=None if batch is None else batch.obs)

    def pretrain(self, demos: fb.DemoSet, feedback_config: fb.FeedbackConfig, rng: np.random.Generator) -> None:
        """DQfD's pre-training: ``pretrain_steps`` gradient steps on the corrections alone (their
        transitions the whole TD batch), the target updated as in the loop."""
        fc = feedback_config
        n_td = demos.td_count(self.config.batch_size, 1.0)
        for step in range(fc.pretrain_steps):
            demo_batch = demos.replay.sample(n_td, rng) if n_td else None
            self.train_step(demo_batch, demos.sample_states(fc.demo_batch_size, rng), fc.margin, fc.weight)
            if (step + 1) % self.config.target_update_interval == 0:
                self.update_target()

    def fine_tune_from(self, learning: fb.FeedbackRun) -> None:
        """With an initial policy file: both nets start from its weights and the anchor holds the online
        one near them, except at the corrected states (see :mod:`.feedback`). Nothing without one."""
        if learning.init is None:
            return
        fb.copy_weights(learning.init, self.q_net.net)
        fb.copy_weights(learning.init, self.target_net.net)
        self.anchor_net, self.anchor_weight = fb.frozen_copy(self.q_net), learning.config.anchor_weight
        self.anchor_radius = learning.config.anchor_radius
        self.anchor_free = learning.demos.states if learning.demos is not None else None

    def update_target(self) -> None:
        """The soft update theta_target <- tau * theta + (1 - tau) * theta_target."""
        tau = self.config.tau
        with torch.no_grad():
            for target, online in zip(self.target_net.parameters(), self.q_net.parameters()):
                if tau >= 1.0:
                    target.copy_(online)
                else:
                    target.copy_(tau * online + (1.0 - tau) * target)

    # --- state ----------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {"q_net": self.q_net.state_dict(), "target_net": self.target_net.state_dict(),
                "optimizer": self.optimizer.state_dict(), "trained_steps": self.trained_steps}

    def load_state_dict(self, state: dict) -> None:
        self.q_net.load_state_dict(state["q_net"])
        self.target_net.load_state_dict(state["target_net"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.trained_steps = int(state.get("trained_steps", 0))


def train(env, total_steps: int, config: Optional[DQNConfig] = None, *, callback: Optional[Callback] = None,
          checkpoint_dir=None, warm_start_policy: Optional[Policy] = None, resume: bool = True,
          warm_start_env=None, feedback: Optional[Sequence[fb.Feedback]] = None,
          feedback_config: Optional[fb.FeedbackConfig] = None, init_policy=None) -> DQNAgent:
    """Trains a (Double) DQN agent on ``env`` (or a vector env) for ``total_steps`` env steps and returns
    it; ``callback``, ``checkpoint_dir`` and ``resume`` as :mod:`.training` says. ``warm_start_policy``:
    ``config.warm_start_episodes`` of its episodes (``act(obs, info)``, ``reset()`` before each) fill the
    buffer first, in fresh runs, played in ``warm_start_env`` (default ``env``; needed with a vector env).
    ``feedback``: an operator's corrections, ``init_policy``: a policy file (path or TorchPolicy) to
    fine-tune, ``feedback_config`` their parameters (:mod:`.feedback`)."""
    config = config or DQNConfig()
    run = TrainingRun(env, total_steps, config, "dqn", callback=callback, checkpoint_dir=checkpoint_dir,
                      counters=("warm_episodes", "gradient_steps"), feedback=feedback,
                      feedback_config=feedback_config, init_policy=init_policy, output="q_values",
                      hidden=config.hidden)
    warm_env = warm_start_env if warm_start_env is not None else run.envs.single_env
    check_warm_start_env(run, warm_env, warm_start_policy is not None and config.warm_start_episodes > 0)
    fc, demos, rng = run.learning.config, run.learning.demos, run.rng
    start_e = fc.fine_tune_start_e if run.learning.init is not None else config.start_e
    exploration_steps = config.exploration_fraction * run.total_steps
    with deterministic_torch():
        agent = DQNAgent(run.obs_size, run.n_actions, config, run.observation_names)
        agent.fine_tune_from(run.learning)
        buffer = ReplayBuffer(config.buffer_size, run.obs_size)
        ckpt = run.start(agent, resume, lambda: {"replay": arrays_to_tensors(buffer.state_dict())})
        # the pre-training's gradient steps are not counted in gradient_steps (the episodes report that)
        pretrained = fc.pretrain_steps if demos is not None else 0
        if ckpt is not None:
            buffer.load_state_dict(tensors_to_arrays(ckpt["replay"]))
            if ckpt["finished"]:
                return run.outcome(agent, run.count["gradient_steps"] + pretrained)
        elif warm_start_policy is not None and run.learning.init is None:   # a fine-tune starts from its file
            if not run.warm_start(warm_start_policy, warm_env, config.warm_start_episodes, buffer.add):
                return run.outcome(agent, 0)
        if ckpt is None and demos is not None:
            agent.pretrain(demos, fc, rng)   # a kill before the first checkpoint repeats it

        while not run.done:
            # epsilon-greedy actions; env i's step is the global step + i
            obs = run.observations()
            epsilons = [linear_schedule(start_e, config.end_e, exploration_steps, run.global_step + i)
                        for i in range(run.n_envs)]
            actions = [int(rng.integers(run.n_actions)) if rng.random() < epsilon else agent.act(o)
                       for o, epsilon in zip(obs, epsilons)]
            # each env's transition is one env step: into the buffer, then that step's learning
            for i, next_obs, reward, terminated, _ in run.step(actions):
                buffer.add(obs[i], actions[i], reward, next_obs, terminated)   # done = terminated only
                if len(buffer) < config.learning_starts:
                    continue
                if run.global_step % config.train_frequency == 0:
                    loss = agent.learn(buffer, rng, demos, fc)
                    for episode in run.running_episodes():
                        episode.losses.append(loss)
                        episode.q_means.append(agent.last_q_mean)
                    run.count["gradient_steps"] += 1
                if run.global_step % config.target_update_interval == 0:
                    agent.update_target()
            if run.report(lambda episode: dict(epsilon=float(epsilons[episode.env]), stats={
                    "q_mean": mean_or_none(episode.q_means), "gradient_steps": run.count["gradient_steps"],
                    **({"margin_loss": agent.last_margin_loss} if demos is not None else {})})):
                return run.outcome(agent, run.count["gradient_steps"] + pretrained)
        run.save(finished=True)
        return run.outcome(agent, run.count["gradient_steps"] + pretrained)


def check_warm_start_env(run: TrainingRun, warm_env, needed: bool) -> None:
    if needed and warm_env is None:
        raise ValueError("the warm start plays single-env episodes: with a vector env pass warm_start_env")
    if warm_env is not None and space_sizes(warm_env) != (run.obs_size, run.n_actions):
        raise ValueError(f"warm_start_env has spaces {space_sizes(warm_env)}, the env "
                         f"{(run.obs_size, run.n_actions)}")
