"""DQN and Double DQN (Mnih et al. 2015; van Hasselt et al. 2016), after CleanRL's ``dqn.py``.

Pieces apart, as in stable-baselines3: the network is :class:`~.networks.QNetwork`, the buffer
:class:`~.replay.ReplayBuffer`, the update :class:`DQNAgent`, and :func:`train` is the loop, readable
top to bottom. One update on a batch (s, a, r, s', done) regresses Q(s, a) onto the target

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
exploration and no warm start. See :mod:`.feedback`. Without either the loop is the one of before,
draw for draw.
"""
from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
import torch
import torch.nn.functional as F

from offload_nav.agents import feedback as fb
from offload_nav.agents.checkpoint import RunCheckpoint, arrays_to_tensors, tensors_to_arrays
from offload_nav.agents.common import (Callback, EpisodeInfo, Running, callback_says_stop, check_hidden,
                                      check_observation, deterministic_torch, episode_seed, mean_or_none,
                                      seeded_init, space_sizes, start_episodes)
from offload_nav.agents.networks import QNetwork
from offload_nav.agents.policies import Policy
from offload_nav.agents.replay import Batch, ReplayBuffer
from offload_nav.core.params import param, validate
from offload_nav.core.vector_env import EnvBatch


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


def observation_names_of(env, obs_size: int) -> Optional[list[str]]:
    """The env's ``observation_names`` (on it or its unwrapped env; a vector env's from its first env)
    when it has one name per value."""
    envs = EnvBatch(env)
    if envs.is_vector:
        return _names(envs.observation_names(), obs_size)
    for e in (env, getattr(env, "unwrapped", env)):
        names = getattr(e, "observation_names", None)
        if names is not None:
            return _names(names, obs_size)
    return None


def _names(names, obs_size: int) -> Optional[list[str]]:
    if names is None:
        return None
    names = [str(n) for n in names]
    return names if len(names) == obs_size else None


def _check_action(action, n_actions: int, who: str) -> int:
    a = int(action)
    if not 0 <= a < n_actions:
        raise ValueError(f"{who} returned action {action!r}, outside range({n_actions})")
    return a


def train(env, total_steps: int, config: Optional[DQNConfig] = None, *, callback: Optional[Callback] = None,
          checkpoint_dir=None, warm_start_policy: Optional[Policy] = None, resume: bool = True,
          warm_start_env=None, feedback: Optional[Sequence[fb.Feedback]] = None,
          feedback_config: Optional[fb.FeedbackConfig] = None, init_policy=None) -> DQNAgent:
    """Trains a (Double) DQN agent on ``env`` for ``total_steps`` env steps and returns it.

    ``env``: any gymnasium env with a 1-D Box observation and a Discrete action space; it is reset
    with a seed drawn from the run's generator at every episode. Or N such envs stepped together: a
    vector env with autoreset off (:func:`offload_nav.core.vector_env.make_vector_env`), each finished
    env reset the same way; the buffer takes the N transitions of a vector step one by one, each an env
    step of ``total_steps``, the epsilon schedule and ``train_frequency`` / ``target_update_interval``
    (so the gradient steps per env step are those of one env). ``callback(EpisodeInfo)`` runs after
    each episode (see :mod:`.common`); returning False stops. ``checkpoint_dir``: checkpoints go to
    ``checkpoint_dir/checkpoint.pt`` (see :mod:`.checkpoint`) every ``config.checkpoint_interval``
    steps (at the next episode end; with a vector env at the next vector step), on a stop and at the
    end; with ``resume`` and an existing checkpoint the run continues from it (CheckpointError when it is
    from another run: algorithm, config, total_steps or spaces differ). One env resumes exactly where
    it stopped; a vector env starts fresh episodes in all its envs (the interrupted ones are not
    reported; their transitions stay in the buffer). The number of envs may change across a resume.
    A finished checkpoint returns its agent at once.
    ``warm_start_policy``: anything with ``act(obs)`` (called ``act(obs, info)`` with the env's info
    when it takes a second argument; its ``reset()``, if any, before each episode);
    ``config.warm_start_episodes`` of its
    episodes go into the buffer first (fresh runs only; a stop requested during them writes no
    checkpoint), played in ``warm_start_env`` (default ``env``; a single env, needed with a vector
    env). Training runs single-threaded with
    deterministic torch: the same config and env give bit-identical weights.
    ``feedback``: an operator's corrections (:func:`offload_nav.offload.corrections.read_corrections`);
    each gradient step adds ``feedback_config.weight`` x DQfD's margin loss on up to
    ``feedback_config.demo_batch_size`` of them, the ones with a logged reward and next state make up
    ``demo_replay_fraction`` of every TD batch, and a fresh run starts with ``pretrain_steps`` gradient
    steps on them alone. ``init_policy``: a policy file (path or :class:`~.policy_io.TorchPolicy`) whose
    weights both nets start from (PolicyFileError when it does not fit the env or ``config.hidden``);
    epsilon then starts at ``feedback_config.fine_tune_start_e`` and the warm start is skipped. Both go
    into the checkpoint's config check (the corrections and the file by digest). See :mod:`.feedback`.
    """
    config = config or DQNConfig()
    validate(config, "DQNConfig")
    if int(total_steps) < 1:
        raise ValueError(f"total_steps must be >= 1, got {total_steps}")
    total_steps = int(total_steps)
    envs = EnvBatch(env)
    obs_size, n_actions = space_sizes(envs)
    warm_env = warm_start_env if warm_start_env is not None else envs.single_env
    if warm_start_policy is not None and config.warm_start_episodes > 0 and warm_env is None:
        raise ValueError("the warm start plays single-env episodes: with a vector env pass warm_start_env")
    if warm_env is not None and space_sizes(warm_env) != (obs_size, n_actions):
        raise ValueError(f"warm_start_env has spaces {space_sizes(warm_env)}, the env {(obs_size, n_actions)}")
    names = observation_names_of(env, obs_size)
    config_dict = dataclasses.asdict(config)
    learning = fb.prepare(feedback, feedback_config, init_policy, obs_size=obs_size, n_actions=n_actions,
                          observation_names=names, output="q_values", hidden=config.hidden, config_dict=config_dict)
    fcfg, demos, init = learning.config, learning.demos, learning.init
    start_e = fcfg.fine_tune_start_e if init is not None else config.start_e
    n_demo_td = demos.td_count(config.batch_size, fcfg.demo_replay_fraction) if demos is not None else 0
    with deterministic_torch():
        rng = np.random.default_rng(config.seed)
        agent = DQNAgent(obs_size, n_actions, config, names)
        if init is not None:
            fb.copy_weights(init, agent.q_net.net)
            fb.copy_weights(init, agent.target_net.net)
            agent.anchor_net, agent.anchor_weight = fb.frozen_copy(agent.q_net), fcfg.anchor_weight
            agent.anchor_radius = fcfg.anchor_radius
            agent.anchor_free = demos.states if demos is not None else None
        buffer = ReplayBuffer(config.buffer_size, obs_size)
        count = {"global_step": 0, "episodes": 0, "warm_episodes": 0, "gradient_steps": 0,
                 "last_checkpoint_step": 0}
        run = RunCheckpoint(checkpoint_dir, "dqn", config_dict, total_steps, obs_size, n_actions,
                            config.checkpoint_interval)
        exploration_steps = config.exploration_fraction * total_steps
        running: list[Optional[Running]] = [None] * envs.n   # the episode of each env; None: reset it

        def save(finished: bool) -> None:
            run.save(agent, rng, count, finished, replay=arrays_to_tensors(buffer.state_dict()), envs=envs.n)

        def demo_step(batch: Optional[Batch]) -> float:
            """One gradient step with the corrections: ``batch`` (the agent's transitions, or None) with
            the demo transitions' share, plus the margin loss on a batch of corrected states."""
            demo_batch = demos.replay.sample(n_demo_td, rng) if n_demo_td else None
            return agent.train_step(fb.mixed_batch(batch, demo_batch),
                                    demos.sample_states(fcfg.demo_batch_size, rng), fcfg.margin, fcfg.weight,
                                    anchor_obs=None if batch is None else batch.obs)

        def learn() -> None:
            """CleanRL's learning at one env step (``global_step`` counts the steps of all envs)."""
            if len(buffer) < config.learning_starts:
                return
            if count["global_step"] % config.train_frequency == 0:
                if demos is None:
                    batch = buffer.sample(config.batch_size, rng)
                    loss = agent.train_step(batch, anchor_obs=batch.obs if init is not None else None)
                else:
                    loss = demo_step(buffer.sample(config.batch_size - n_demo_td, rng)
                                     if n_demo_td < config.batch_size else None)
                for r in running:
                    if r is not None:
                        r.losses.append(loss)
                        r.q_means.append(agent.last_q_mean)
                count["gradient_steps"] += 1
            if count["global_step"] % config.target_update_interval == 0:
                agent.update_target()

        # --- resume, or warm-start the buffer --------------------------------------------------
        ckpt = run.resume(agent, rng, count) if resume else None
        if ckpt is not None:
            buffer.load_state_dict(tensors_to_arrays(ckpt["replay"]))
            if ckpt["finished"]:
                return agent
        elif warm_start_policy is not None and init is None:   # a fine-tune starts from its file instead
            for _ in range(config.warm_start_episodes):
                warm_start_policy.reset()
                obs, info = warm_env.reset(seed=episode_seed(rng))
                obs = check_observation(obs, obs_size, "env.reset")
                ret, length, done = 0.0, 0, False
                while not done:
                    action = _check_action(warm_start_policy.act(obs, info), n_actions, "warm_start_policy.act")
                    next_obs, reward, terminated, truncated, info = warm_env.step(action)
                    next_obs = check_observation(next_obs, obs_size, "env.step")
                    buffer.add(obs, action, float(reward), next_obs, terminated)
                    ret, length, done, obs = ret + float(reward), length + 1, terminated or truncated, next_obs
                stop = callback_says_stop(callback, EpisodeInfo(
                    "warm_start", count["warm_episodes"], ret, length, 0, total_steps, bool(terminated),
                    bool(truncated), info=dict(info)))
                count["warm_episodes"] += 1
                if stop:  # nothing learnt yet: no checkpoint, a new run starts afresh
                    return agent
        if ckpt is None and demos is not None:
            # DQfD's pre-training: the corrections alone (their TD share the whole batch), target updates
            # as in the loop; a kill before the first checkpoint repeats it, as the warm start
            n_td = demos.td_count(config.batch_size, 1.0)
            for step in range(fcfg.pretrain_steps):
                demo_batch = demos.replay.sample(n_td, rng) if n_td else None
                agent.train_step(demo_batch, demos.sample_states(fcfg.demo_batch_size, rng), fcfg.margin,
                                 fcfg.weight)
                if (step + 1) % config.target_update_interval == 0:
                    agent.update_target()

        # --- the loop: all envs step together (one env: stepped directly) ----------------------
        while count["global_step"] < total_steps:
            start_episodes(envs, running, rng, obs_size)
            # epsilon-greedy actions; env i's step is the global step + i
            epsilons = [linear_schedule(start_e, config.end_e, exploration_steps, count["global_step"] + i)
                        for i in range(envs.n)]
            actions = []
            for r, epsilon in zip(running, epsilons):
                if rng.random() < epsilon:
                    actions.append(int(rng.integers(n_actions)))
                else:
                    actions.append(agent.act(r.obs))
            next_obs, rewards, terminated, truncated, infos = envs.step(actions)

            # each env's transition is one env step: into the buffer, then that step's learning (the
            # last vector step is cut at total_steps; the transitions beyond it are dropped)
            ended = []
            for i in range(min(envs.n, total_steps - count["global_step"])):
                r = running[i]
                obs_i = check_observation(next_obs[i], obs_size, "env.step")  # the true final one at an end
                buffer.add(r.obs, actions[i], rewards[i], obs_i, terminated[i])  # done = terminated only
                r.obs, r.ret, r.length = obs_i, r.ret + rewards[i], r.length + 1
                count["global_step"] += 1
                agent.trained_steps = count["global_step"]
                learn()
                if terminated[i] or truncated[i]:
                    ended.append((i, r))
                    running[i] = None

            # the episodes that ended: report every one, then stop or checkpoint (one env: between
            # episodes, so a resume repeats the straight run; a vector env: at any vector step)
            stop = False
            for i, r in ended:
                stop = callback_says_stop(callback, EpisodeInfo(
                    "train", count["episodes"], r.ret, r.length, count["global_step"], total_steps,
                    terminated[i], truncated[i], epsilon=float(epsilons[i]), loss=mean_or_none(r.losses),
                    stats={"q_mean": mean_or_none(r.q_means), "gradient_steps": count["gradient_steps"],
                           **({"margin_loss": agent.last_margin_loss} if demos is not None else {})},
                    info=dict(infos[i]), env=i)) or stop
                count["episodes"] += 1
            if stop:
                save(finished=False)
                return agent
            if (ended or envs.is_vector) and run.due(count):
                save(finished=False)
        save(finished=True)
        return agent
