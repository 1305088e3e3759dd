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

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
import torch
import torch.nn.functional as F

from offload_nav.agents import feedback as fb
from offload_nav.agents.checkpoint import CheckpointError, arrays_to_tensors, tensors_to_arrays
from offload_nav.agents.common import Callback, check_hidden, check_observation, deterministic_torch, seeded_init
from offload_nav.agents.networks import Actor, Critic
from offload_nav.agents.policies import Policy
from offload_nav.agents.replay import RolloutBuffer
from offload_nav.agents.training import TrainingRun
from offload_nav.core.params import ConfigError, param, validate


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
        self.outcome = None     # what the run that trained it did (training.RunOutcome), set by train()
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

    def pretrain(self, demos: "fb.DemoSet", feedback_config: "fb.FeedbackConfig", rng: np.random.Generator) -> None:
        """``pretrain_steps`` steps of the behaviour-cloning term alone: the actor toward the operator
        before it acts."""
        for _ in range(feedback_config.pretrain_steps):
            self.bc_step(demos, feedback_config, rng)

    def fine_tune_from(self, learning: "fb.FeedbackRun") -> None:
        """With an initial policy file: the actor starts from its weights (the critic fresh) and the anchor
        holds it near them, except at the corrected states (see :mod:`.feedback`). Nothing without one."""
        if learning.init is None:
            return
        fb.copy_weights(learning.init, self.actor.net)
        self.anchor_actor, self.anchor_weight = fb.frozen_copy(self.actor), learning.config.anchor_weight
        self.anchor_radius = learning.config.anchor_radius
        self.anchor_free = learning.demos.states if learning.demos is not None else None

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
    """Trains a PPO agent on ``env`` (or a vector env) for ``total_steps`` env steps and returns it;
    ``callback``, ``checkpoint_dir`` and ``resume`` as :mod:`.training` says. With N envs a rollout is
    ``ceil(n_steps / N)`` steps of each, so an update sees about ``n_steps`` transitions whatever N.
    ``feedback``: an operator's corrections (the behaviour-cloning term; PPO learns on-policy, so their
    logged outcomes are not used), ``init_policy``: a PPO policy file (path or TorchPolicy) the actor
    starts from, ``feedback_config`` their parameters (:mod:`.feedback`)."""
    config = config or PPOConfig()
    run = TrainingRun(env, total_steps, config, "ppo", callback=callback, checkpoint_dir=checkpoint_dir,
                      counters=("updates",), feedback=feedback, feedback_config=feedback_config,
                      init_policy=init_policy, output="logits", hidden=config.actor_hidden)
    fc, demos, rng = run.learning.config, run.learning.demos, run.rng
    with deterministic_torch():
        agent = PPOAgent(run.obs_size, run.n_actions, config, run.observation_names)
        agent.fine_tune_from(run.learning)
        rollout = RolloutBuffer(-(-config.n_steps // run.n_envs), run.obs_size, run.n_envs)
        last_stats: dict = {}
        ckpt = run.start(agent, resume, lambda: {
            "rollout": arrays_to_tensors(rollout.state_dict()), "last_stats": dict(last_stats),
            "last_obs": torch.from_numpy(run.last_observations())})   # for the cut of a resumed vector run
        pretrained = fc.pretrain_steps if demos is not None else 0   # not counted in updates
        if ckpt is not None:
            if ckpt["finished"]:
                return run.outcome(agent, run.count["updates"] + pretrained)
            resume_rollout(rollout, ckpt, agent, run)
            last_stats = dict(ckpt.get("last_stats", {}))
        elif demos is not None:
            agent.pretrain(demos, fc, rng)

        while not run.done:
            obs = run.observations()
            samples = [agent.sample(o, rng) for o in obs]   # (action, log-probability, value) per env
            actions = [a for a, _, _ in samples]
            rewards, dones = [], []
            for i, next_obs, reward, terminated, truncated in run.step(actions):
                if truncated and not terminated:   # cut by a time limit: bootstrap from the final state
                    reward += config.gamma * agent.value(next_obs)
                rewards.append(reward)
                dones.append(terminated or truncated)
            if len(rewards) == run.n_envs:   # a cut last step fills no row: it could only complete one at the end
                rollout.add(obs, actions, [lp for _, lp, _ in samples], rewards, [v for _, _, v in samples], dones)
            if rollout.full:
                last_value = np.array([0.0 if r is None else agent.value(r.obs) for r in run.running])
                last_stats = agent.update(rollout, last_value, rng, demos, fc)
                rollout.pos = 0
                run.count["updates"] += 1
                for episode in run.running_episodes() + run.ended:   # every episode the update ran in
                    episode.losses.append(last_stats["loss"])
            if run.report(lambda episode: dict(stats={**last_stats, "updates": run.count["updates"]})):
                return run.outcome(agent, run.count["updates"] + pretrained)
        run.save(finished=True)
        return run.outcome(agent, run.count["updates"] + pretrained)


def resume_rollout(rollout: RolloutBuffer, ckpt: dict, agent: PPOAgent, run: TrainingRun) -> None:
    """The checkpoint's partial rollout into ``rollout``; the episodes running then are not continued,
    so their last stored step ends as a time limit would end it. CheckpointError when it holds the steps
    of another number of envs."""
    state = tensors_to_arrays(ckpt["rollout"])
    _, _, pos, saved_envs = RolloutBuffer.shape_of(state)
    if pos == 0:
        return
    if saved_envs != run.n_envs:
        raise CheckpointError(f"checkpoint {run.checkpoint.file} holds a partial PPO rollout of {saved_envs} "
                              f"env(s): resume it with {saved_envs} env(s) (train --envs {saved_envs}), or "
                              "start afresh (train --no-resume)")
    rollout.load_state_dict(state)
    for i in range(run.n_envs):
        if not rollout.dones[pos - 1, i]:
            rollout.cut(pos - 1, i, agent.config.gamma * agent.value(ckpt["last_obs"][i].numpy()))
