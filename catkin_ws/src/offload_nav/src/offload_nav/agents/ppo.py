"""PPO with a clipped objective (Schulman et al. 2017), for the comparison the thesis made.

Actor and critic are separate ReLU MLPs (default widths (64, 32)) trained by one Adam optimizer
(learning rate 1e-3). Every ``n_steps`` env steps the rollout is turned into advantages with GAE(lambda)
and used for ``n_epochs`` passes of minibatches of ``batch_size``::

    ratio = pi(a|s) / pi_old(a|s)
    loss  = -min(ratio * A, clip(ratio, 1 - clip_range, 1 + clip_range) * A)
            + vf_coef * 0.5 * (V(s) - R)^2 - ent_coef * entropy

(advantages normalized per minibatch when ``normalize_advantage``; gradient norm clipped to
``max_grad_norm``; with ``target_kl`` > 0 the epochs stop early once the policy has moved too far,
which keeps a converged policy on a near-deterministic env from being thrown off by normalized noise). A transition cut by a time limit bootstraps: its reward gets gamma * V(s_final)
added, as in stable-baselines3. Actions are sampled from pi with the run's numpy generator, so the
whole run is reproducible from ``seed``; ``act(obs)`` of the trained agent is greedy (argmax pi).

With an operator's corrections (``feedback``) each minibatch's loss also has ``weight`` x the
cross-entropy of the actor's logits on a batch of corrected states toward the operator's actions
(behaviour cloning); ``init_policy`` starts the actor from a PPO policy file (the critic starts
fresh: a policy file holds only the actor). See :mod:`.feedback`.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
import torch
import torch.nn.functional as F

from offload_nav.agents import feedback as fb
from offload_nav.agents.checkpoint import CheckpointError, RunCheckpoint, arrays_to_tensors, tensors_to_arrays
from offload_nav.agents.common import (Callback, EpisodeInfo, Running, callback_says_stop, check_hidden,
                                      check_observation, deterministic_torch, mean_or_none, seeded_init,
                                      space_sizes, start_episodes)
from offload_nav.agents.dqn import observation_names_of
from offload_nav.agents.networks import Actor, Critic
from offload_nav.agents.policies import Policy
from offload_nav.core.params import ConfigError, param, validate
from offload_nav.core.vector_env import EnvBatch


@dataclass
class PPOConfig:
    """Hyperparameters of PPO; see config/ppo.yaml."""
    learning_rate: float = param(1e-3, "Adam learning rate (actor and critic)", lo=0.0, lo_open=True, hi=1.0)
    n_steps: int = param(512, "Env steps per rollout (between updates)", lo=2, hi=10_000_000)
    batch_size: int = param(64, "Minibatch size (<= n_steps)", lo=1, hi=10_000_000)
    n_epochs: int = param(10, "Passes over each rollout", lo=1, hi=1000)
    gamma: float = param(0.99, "Discount factor", lo=0.0, hi=1.0)
    gae_lambda: float = param(0.95, "GAE lambda (1: Monte-Carlo advantages, 0: one-step TD)", lo=0.0, hi=1.0)
    clip_range: float = param(0.2, "PPO ratio clipping epsilon", lo=0.0, lo_open=True, hi=1.0)
    ent_coef: float = param(0.0, "Entropy bonus coefficient", lo=0.0, hi=10.0)
    vf_coef: float = param(0.5, "Value loss coefficient", lo=0.0, hi=100.0)
    max_grad_norm: float = param(0.5, "Clip the gradient's global L2 norm to this (0: no clipping)", lo=0.0, hi=1e6)
    target_kl: float = param(0.01, "Stop an update's epochs once a minibatch's approximate KL to the rollout "
                                  "policy exceeds 1.5 * target_kl, as SB3 (0: off, SB3's default)",
                             lo=0.0, hi=10.0)
    normalize_advantage: bool = param(True, "Normalize the advantages of each minibatch to mean 0, std 1")
    actor_hidden: list = param([64, 32], "Widths of the actor's ReLU hidden layers")
    critic_hidden: list = param([64, 32], "Widths of the critic's ReLU hidden layers")
    seed: int = param(0, "Seed of the network initialisation, action sampling, minibatches and env resets",
                      lo=0, hi=2**31 - 1)
    checkpoint_interval: int = param(500, "With a checkpoint_dir: write a checkpoint at the first "
                                          "episode end after this many steps since the last one (a kill "
                                          "loses at most this much work)", lo=1)

    def __post_init__(self):
        validate(self, "PPOConfig")
        check_hidden(self.actor_hidden, "actor_hidden", "PPOConfig")
        check_hidden(self.critic_hidden, "critic_hidden", "PPOConfig")
        if self.batch_size > self.n_steps:
            raise ConfigError(f"PPOConfig: parameter 'batch_size' = {self.batch_size}: must be <= n_steps "
                              f"({self.n_steps})")


class RolloutBuffer:
    """``n_steps`` steps of ``n_envs`` envs (numpy arrays, step-major: ``obs[t, i]`` is env i at its
    t-th step of the rollout) of the current policy, and their GAE advantages."""

    FIELDS = ("obs", "actions", "logps", "rewards", "values", "dones")

    def __init__(self, n_steps: int, obs_size: int, n_envs: int = 1):
        self.n_steps, self.obs_size, self.n_envs = n_steps, obs_size, n_envs
        self.obs = np.zeros((n_steps, n_envs, obs_size), np.float32)
        self.actions = np.zeros((n_steps, n_envs), np.int64)
        self.logps = np.zeros((n_steps, n_envs), np.float32)
        self.rewards = np.zeros((n_steps, n_envs), np.float32)
        self.values = np.zeros((n_steps, n_envs), np.float32)
        self.dones = np.zeros((n_steps, n_envs), np.float32)   # the episode ended after this step
        self.pos = 0

    @property
    def full(self) -> bool:
        return self.pos >= self.n_steps

    def add(self, obs, action, logp, reward, value, done) -> None:
        """One step of every env: per-env sequences (with one env: scalars and one observation)."""
        i = self.pos
        self.obs[i], self.actions[i], self.logps[i] = obs, action, logp
        self.rewards[i], self.values[i], self.dones[i] = reward, value, np.asarray(done, np.float32)
        self.pos += 1

    def advantages(self, last_value, gamma: float, lam: float) -> tuple[np.ndarray, np.ndarray]:
        """GAE(lambda) advantages and the returns (advantage + value) of the full rollout, flattened
        step-major; ``last_value``: V of each env's observation after the rollout (a float for one env)."""
        next_value = np.broadcast_to(np.asarray(last_value, np.float64), (self.n_envs,))
        adv = np.zeros((self.n_steps, self.n_envs), np.float64)
        gae = np.zeros(self.n_envs, np.float64)
        for t in reversed(range(self.n_steps)):
            if t < self.n_steps - 1:
                next_value = self.values[t + 1].astype(np.float64)
            nonterminal = 1.0 - self.dones[t].astype(np.float64)
            delta = self.rewards[t].astype(np.float64) + gamma * next_value * nonterminal - self.values[t]
            gae = delta + gamma * lam * nonterminal * gae
            adv[t] = gae
        return adv.reshape(-1).astype(np.float32), (adv + self.values).reshape(-1).astype(np.float32)

    def cut(self, t: int, i: int, bootstrap: float) -> None:
        """Ends env i's episode after its step t as a time limit would: no link to what follows, its
        reward plus ``bootstrap`` (gamma * V of the state it was cut in)."""
        self.rewards[t, i] += bootstrap
        self.dones[t, i] = 1.0

    def state_dict(self) -> dict:
        n = self.pos
        state = {name: getattr(self, name)[:n].copy() for name in self.FIELDS}
        state["meta"] = np.array([self.n_steps, self.obs_size, self.pos, self.n_envs], np.int64)
        return state

    @staticmethod
    def shape_of(state: dict) -> tuple[int, int, int, int]:
        """(n_steps, obs_size, pos, n_envs) of a :meth:`state_dict` (older ones: one env)."""
        meta = [int(v) for v in state["meta"]]
        return meta[0], meta[1], meta[2], meta[3] if len(meta) > 3 else 1

    def load_state_dict(self, state: dict) -> None:
        n_steps, obs_size, pos, n_envs = self.shape_of(state)
        if (n_steps, obs_size, n_envs) != (self.n_steps, self.obs_size, self.n_envs) or not 0 <= pos <= n_steps:
            raise ValueError(f"rollout state for n_steps {n_steps}, obs {obs_size}, {n_envs} env(s), pos {pos} "
                             f"does not fit n_steps {self.n_steps}, obs {self.obs_size}, {self.n_envs} env(s)")
        for name in self.FIELDS:
            target = getattr(self, name)
            target[:pos] = np.asarray(state[name]).reshape(target[:pos].shape)
        self.pos = pos


class PPOAgent(Policy):
    """Actor, critic, their optimizer and the PPO update. ``act(obs)`` is greedy."""

    def __init__(self, obs_size: int, n_actions: int, config: Optional[PPOConfig] = None,
                 observation_names: Optional[Sequence[str]] = None):
        self.config = config or PPOConfig()
        self.obs_size, self.n_actions = int(obs_size), int(n_actions)
        self.observation_names = list(observation_names) if observation_names is not None else None
        self.hidden = tuple(self.config.actor_hidden)
        with seeded_init(self.config.seed):
            self.actor = Actor(self.obs_size, self.n_actions, self.config.actor_hidden)
            self.critic = Critic(self.obs_size, self.config.critic_hidden)
        self.optimizer = torch.optim.Adam(list(self.actor.parameters()) + list(self.critic.parameters()),
                                          lr=self.config.learning_rate, eps=1e-5)
        # a fine-tune's reference: the initial actor, frozen (None: no anchor; see feedback.py)
        self.anchor_actor: Optional[torch.nn.Module] = None
        self.anchor_weight, self.anchor_radius = 0.0, 0.0
        self.anchor_free: Optional[torch.Tensor] = None     # the corrected states: not held near them
        self.trained_steps = 0
        self._obs = torch.zeros(1, self.obs_size)

    algorithm = "ppo"

    # --- acting ---------------------------------------------------------------------------
    def _one(self, obs) -> torch.Tensor:
        self._obs[0] = torch.from_numpy(check_observation(obs, self.obs_size, "PPOAgent"))
        return self._obs

    def probabilities(self, obs) -> np.ndarray:
        """pi(.|obs) as a float64 vector."""
        with torch.inference_mode():
            logits = self.actor(self._one(obs))[0].double()
            return torch.softmax(logits, dim=0).numpy().copy()

    def value(self, obs) -> float:
        with torch.inference_mode():
            return float(self.critic(self._one(obs))[0])

    def act(self, obs, info=None) -> int:
        with torch.inference_mode():
            return int(torch.argmax(self.actor(self._one(obs))[0]))

    def sample(self, obs, rng: np.random.Generator) -> tuple[int, float, float]:
        """(action drawn from pi with ``rng``, its log-probability, V(obs))."""
        with torch.inference_mode():
            x = self._one(obs)
            logp = torch.log_softmax(self.actor(x)[0], dim=0)
            value = float(self.critic(x)[0])
        cdf = np.cumsum(np.exp(logp.double().numpy()))
        action = min(int(np.searchsorted(cdf, rng.random() * cdf[-1], side="right")), self.n_actions - 1)
        return action, float(logp[action]), value

    # --- learning -------------------------------------------------------------------------
    def bc_step(self, demos: "fb.DemoSet", feedback_config: "fb.FeedbackConfig", rng: np.random.Generator) -> float:
        """One gradient step of the behaviour-cloning term alone (pre-training); returns it."""
        states, actions = demos.sample_states(feedback_config.demo_batch_size, rng)
        loss = feedback_config.weight * fb.bc_loss(self.actor(states), actions)
        self.optimizer.zero_grad()
        loss.backward()
        if self.config.max_grad_norm > 0:
            torch.nn.utils.clip_grad_norm_(self.actor.parameters(), self.config.max_grad_norm)
        self.optimizer.step()
        return float(loss.detach())

    def update(self, rollout: RolloutBuffer, last_value, rng: np.random.Generator,
               demos: Optional["fb.DemoSet"] = None, feedback_config: Optional["fb.FeedbackConfig"] = None) -> dict:
        """The PPO update on a full rollout (``last_value``: V after it, per env); returns the mean losses
        and diagnostics. With ``demos``: each minibatch's loss plus ``feedback_config.weight`` x the
        behaviour-cloning cross-entropy on a batch of the corrected states."""
        c = self.config
        adv, ret = rollout.advantages(last_value, c.gamma, c.gae_lambda)
        # every env's steps as one batch, step-major as the advantages
        obs = torch.from_numpy(rollout.obs.reshape(-1, self.obs_size))
        actions = torch.from_numpy(rollout.actions.reshape(-1))
        old_logp = torch.from_numpy(rollout.logps.reshape(-1))
        adv_t, ret_t = torch.from_numpy(adv), torch.from_numpy(ret)
        params = list(self.actor.parameters()) + list(self.critic.parameters())
        sums = dict(loss=0.0, policy_loss=0.0, value_loss=0.0, entropy=0.0, approx_kl=0.0, clip_fraction=0.0)
        if demos is not None:
            sums["bc_loss"] = 0.0
        n_batches, epochs, stop = 0, 0, False
        for _ in range(c.n_epochs):
            if stop:
                break
            epochs += 1
            order = rng.permutation(len(actions))
            for start in range(0, len(actions), c.batch_size):
                idx = torch.from_numpy(order[start:start + c.batch_size])
                logits = self.actor(obs[idx])
                logp_all = torch.log_softmax(logits, dim=1)
                logp = logp_all.gather(1, actions[idx].unsqueeze(1)).squeeze(1)
                entropy = -(logp_all.exp() * logp_all).sum(dim=1).mean()
                log_ratio = logp - old_logp[idx]
                ratio = log_ratio.exp()
                a = adv_t[idx]
                if c.normalize_advantage and len(idx) > 1:
                    a = (a - a.mean()) / (a.std() + 1e-8)
                policy_loss = torch.max(-a * ratio, -a * ratio.clamp(1 - c.clip_range, 1 + c.clip_range)).mean()
                value_loss = 0.5 * F.mse_loss(self.critic(obs[idx]), ret_t[idx])
                loss = policy_loss + c.vf_coef * value_loss - c.ent_coef * entropy
                if demos is not None:
                    states, expert = demos.sample_states(feedback_config.demo_batch_size, rng)
                    bc = fb.bc_loss(self.actor(states), expert)
                    loss = loss + feedback_config.weight * bc
                if self.anchor_actor is not None and self.anchor_weight > 0:
                    # a fine-tune held to its initial actor on the agent's own states (feedback.py)
                    with torch.no_grad():
                        ref = self.anchor_actor(obs[idx])
                        held_rows = fb.anchor_mask(obs[idx], self.anchor_free, self.anchor_radius)
                    loss = loss + self.anchor_weight * fb.anchor_kl(logits, ref, held_rows)
                with torch.no_grad():
                    approx_kl = float(((ratio - 1) - log_ratio).mean())
                if c.target_kl > 0 and approx_kl > 1.5 * c.target_kl:
                    stop = True  # the policy moved too far from the one that collected the rollout
                    break
                self.optimizer.zero_grad()
                loss.backward()
                if c.max_grad_norm > 0:
                    torch.nn.utils.clip_grad_norm_(params, c.max_grad_norm)
                self.optimizer.step()
                with torch.no_grad():
                    sums["approx_kl"] += approx_kl
                    sums["clip_fraction"] += float(((ratio - 1).abs() > c.clip_range).float().mean())
                sums["loss"] += float(loss.detach())
                sums["policy_loss"] += float(policy_loss.detach())
                sums["value_loss"] += float(value_loss.detach())
                sums["entropy"] += float(entropy.detach())
                if demos is not None:
                    sums["bc_loss"] += float(bc.detach())
                n_batches += 1
        stats = {k: v / max(n_batches, 1) for k, v in sums.items()}
        stats["epochs"] = epochs
        return stats

    # --- state ----------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {"actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
                "optimizer": self.optimizer.state_dict(), "trained_steps": self.trained_steps}

    def load_state_dict(self, state: dict) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.trained_steps = int(state.get("trained_steps", 0))


def train(env, total_steps: int, config: Optional[PPOConfig] = None, *, callback: Optional[Callback] = None,
          checkpoint_dir=None, resume: bool = True, feedback: Optional[Sequence[fb.Feedback]] = None,
          feedback_config: Optional[fb.FeedbackConfig] = None, init_policy=None) -> PPOAgent:
    """Trains a PPO agent on ``env`` for ``total_steps`` env steps and returns it.

    Same contract as :func:`offload_nav.agents.dqn.train` (env reseeded every episode, or a vector env
    with autoreset off; the callback after each episode, checkpoints between episodes (a vector env: at
    any vector step) holding the partial rollout, exact resume with one env, deterministic
    single-threaded torch), without the warm start. With N envs a rollout is ``ceil(n_steps / N)`` steps
    of each, so an update sees about ``n_steps`` transitions whatever N. A vector run resumed starts
    fresh episodes: the partial rollout's interrupted episodes end there as if cut by a time limit
    (bootstrapped from the critic). A partial rollout only resumes with the same number of envs.
    ``feedback``: an operator's corrections; every minibatch adds ``feedback_config.weight`` x the
    behaviour-cloning cross-entropy on up to ``demo_batch_size`` corrected states, and a fresh run
    starts with ``pretrain_steps`` steps of that term alone (their logged outcomes are not used: PPO
    learns on-policy). ``init_policy``: a PPO policy file (path or TorchPolicy) the actor starts from;
    the critic starts fresh. Both go into the checkpoint's config check. See :mod:`.feedback`.
    """
    config = config or PPOConfig()
    validate(config, "PPOConfig")
    if int(total_steps) < 1:
        raise ValueError(f"total_steps must be >= 1, got {total_steps}")
    total_steps = int(total_steps)
    envs = EnvBatch(env)
    obs_size, n_actions = space_sizes(envs)
    names = observation_names_of(env, obs_size)
    config_dict = dataclasses.asdict(config)
    learning = fb.prepare(feedback, feedback_config, init_policy, obs_size=obs_size, n_actions=n_actions,
                          observation_names=names, output="logits", hidden=config.actor_hidden, config_dict=config_dict)
    fcfg, demos, init = learning.config, learning.demos, learning.init
    with deterministic_torch():
        rng = np.random.default_rng(config.seed)
        agent = PPOAgent(obs_size, n_actions, config, names)
        if init is not None:
            fb.copy_weights(init, agent.actor.net)
            agent.anchor_actor, agent.anchor_weight = fb.frozen_copy(agent.actor), fcfg.anchor_weight
            agent.anchor_radius = fcfg.anchor_radius
            agent.anchor_free = demos.states if demos is not None else None
        rollout = RolloutBuffer(-(-config.n_steps // envs.n), obs_size, envs.n)
        count = {"global_step": 0, "episodes": 0, "updates": 0, "last_checkpoint_step": 0}
        last_stats: dict = {}
        run = RunCheckpoint(checkpoint_dir, "ppo", config_dict, total_steps, obs_size, n_actions,
                            config.checkpoint_interval)
        running: list[Optional[Running]] = [None] * envs.n   # the episode of each env; None: reset it

        def save(finished: bool) -> None:
            # each env's observation, for the cut of its episode when a vector run resumes
            last_obs = np.stack([r.obs if r is not None else np.zeros(obs_size, np.float32) for r in running])
            run.save(agent, rng, count, finished, rollout=arrays_to_tensors(rollout.state_dict()),
                     last_stats=dict(last_stats), envs=envs.n, last_obs=torch.from_numpy(last_obs))

        ckpt = run.resume(agent, rng, count) if resume else None
        if ckpt is not None and ckpt["finished"]:
            return agent
        if ckpt is not None:
            state = tensors_to_arrays(ckpt["rollout"])
            _, _, pos, saved_envs = RolloutBuffer.shape_of(state)
            if pos > 0 and saved_envs != envs.n:
                raise CheckpointError(f"checkpoint {run.file} holds a partial PPO rollout of {saved_envs} env(s): "
                                      f"resume it with {saved_envs} env(s) (train --envs {saved_envs}), or "
                                      "start afresh (train --no-resume)")
            if pos > 0:
                rollout.load_state_dict(state)
                for i in range(envs.n):   # the episodes running then are not continued
                    if not rollout.dones[pos - 1, i]:
                        rollout.cut(pos - 1, i, config.gamma * agent.value(ckpt["last_obs"][i].numpy()))
            last_stats = dict(ckpt.get("last_stats", {}))
        if ckpt is None and demos is not None:
            for _ in range(fcfg.pretrain_steps):   # the actor toward the operator before it acts
                agent.bc_step(demos, fcfg, rng)

        # --- the loop: all envs step together (one env: stepped directly) ----------------------
        while count["global_step"] < total_steps:
            start_episodes(envs, running, rng, obs_size)
            obs = [r.obs for r in running]
            samples = [agent.sample(o, rng) for o in obs]   # (action, log-probability, value) per env
            actions = [a for a, _, _ in samples]
            next_obs, rewards, terminated, truncated, infos = envs.step(actions)
            n_used = min(envs.n, total_steps - count["global_step"])   # the last vector step is cut
            stored, ended = [], []
            for i in range(n_used):
                r = running[i]
                obs_i = check_observation(next_obs[i], obs_size, "env.step")  # the true final one at an end
                stored_reward = rewards[i]
                if truncated[i] and not terminated[i]:  # cut by a time limit: bootstrap from the final state
                    stored_reward += config.gamma * agent.value(obs_i)
                stored.append(stored_reward)
                r.obs, r.ret, r.length = obs_i, r.ret + rewards[i], r.length + 1
                count["global_step"] += 1
                if terminated[i] or truncated[i]:
                    ended.append((i, r))
                    running[i] = None
            agent.trained_steps = count["global_step"]
            # a cut last step fills no rollout row: it could only have completed one as the run ends
            if n_used == envs.n:
                rollout.add(obs, actions, [lp for _, lp, _ in samples], stored, [v for _, _, v in samples],
                            [t or u for t, u in zip(terminated, truncated)])

            if rollout.full:
                last_value = [0.0 if r is None else agent.value(r.obs) for r in running]
                last_stats = (agent.update(rollout, np.array(last_value), rng) if demos is None
                              else agent.update(rollout, np.array(last_value), rng, demos, fcfg))
                rollout.pos = 0
                count["updates"] += 1
                for r in running + [r for _, r in ended]:   # the update counts for every episode it ran in
                    if r is not None:
                        r.losses.append(last_stats["loss"])

            # the episodes that ended: report every one, then stop or checkpoint (one env: between
            # episodes, so a resume repeats the straight run; a vector env: at any vector step)
            stop = False
            for i, r in ended:
                stop = callback_says_stop(callback, EpisodeInfo(
                    "train", count["episodes"], r.ret, r.length, count["global_step"], total_steps,
                    terminated[i], truncated[i], loss=mean_or_none(r.losses),
                    stats={**last_stats, "updates": count["updates"]}, info=dict(infos[i]), env=i)) or stop
                count["episodes"] += 1
            if stop:
                save(finished=False)
                return agent
            if (ended or envs.is_vector) and run.due(count):
                save(finished=False)
        save(finished=True)
        return agent
