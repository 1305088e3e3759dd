"""Learning from an operator's corrections: the supervised terms and the fine-tune start.

The corrections (:mod:`offload_nav.offload.corrections`, ``train --feedback LOG``) are states on which
an operator overrode the policy, with the operator's action a_E. The trainers add a supervised term
on a batch of them to their own loss at every gradient step (the RL loss stays):

* DQN / Double DQN, DQfD's large-margin loss (Hester et al. 2018, eq. 2)::

      J_E(Q) = max_a [Q(s, a) + l(a_E, a)] - Q(s, a_E),   l(a_E, a) = margin if a != a_E else 0

  zero once Q(s, a_E) exceeds every other action's Q by the margin; the loss is
  TD + ``weight`` * mean J_E. Corrected steps whose reward and next state were logged are kept in a
  small demo buffer of their own (never overwritten by the agent's experience, as DQfD keeps its
  demonstrations) and make up a fixed share, ``demo_replay_fraction``, of every TD batch.
* PPO, behaviour cloning: the cross-entropy of the actor's logits on the corrected states toward a_E,
  times ``weight``, added to each minibatch's PPO loss.

Before the first env step of a fresh run, ``pretrain_steps`` gradient steps on the corrections alone
(DQfD's pre-training phase: margin loss plus TD on the demo transitions; PPO: the BC term) can move
the policy toward the operator before it acts. Off by default: DQfD pre-trains on whole demonstrated
trajectories, but corrections are a few states near one condition, and with nothing to contrast them
the network learns the operator's action everywhere. Measured on the shipped Double DQN (36
corrections of one out_of_range episode, all "robot near the network edge", then `train --init
models/offload_ddqn.pt --feedback ... --steps 1500` on OffloadNav-Mixed-v0): with 500 pre-training
steps the fine-tuned policy took the operator's action on all 36 corrected states but chose the cloud
on none of the 149 states of one shipped-policy episode per training world (the shipped policy: on
15); without pre-training all 36 again and 16 of 149 (the shipped policy's action on 89 % of them; a
fine-tune without the corrections: 38 of 149, 81 %). The agent's own experience, gathered before
``learning_starts``, is the contrast the margin loss needs.

A fine-tune is held to where it started (``anchor_weight``, as RLHF holds a fine-tuned model to its
reference with a KL penalty): DQN adds the mean squared difference of Q(s, .) from the initial
network's on each TD batch's own transitions, PPO the KL divergence from the initial actor on each
minibatch; states within ``anchor_radius`` of a corrected state are not held, so the operator's word
counts there and nowhere else. Without it, on the shipped Double DQN, the RL fine-tune and the margin
loss's reach beyond the corrected states cut its training-world cloud queries from 3.8 to 2.9 an
episode (bench/feedback.py); with it the training worlds' figures are the shipped policy's.

``init_policy`` (``train --init POLICY.pt``) starts from a policy file's weights: DQN's online and
target nets both get them (so the first TD targets are the file's), PPO's actor gets them and its
critic starts fresh (a PPO policy file holds only the actor). The file must match the env's state and
actions and the config's hidden widths, else :class:`~.policy_io.PolicyFileError` names it. A DQN
fine-tune explores little: epsilon starts at ``fine_tune_start_e`` instead of ``start_e`` (falling to
``end_e`` as usual) and the heuristic warm start is skipped; the file's policy is already better
than the heuristic's random-ish first steps and would be diluted by them. PPO explores by sampling its
own policy, so nothing changes there.
"""
from __future__ import annotations

import hashlib
import os
from dataclasses import asdict, dataclass
from typing import Optional, Protocol, Sequence

import numpy as np
import torch
import torch.nn.functional as F

from offload_nav.agents.policy_io import PolicyFileError, TorchPolicy, load_policy
from offload_nav.agents.replay import Batch, ReplayBuffer
from offload_nav.core.params import param, validate


class Feedback(Protocol):
    """A correction as the trainers read it: :class:`offload_nav.offload.corrections.Feedback` (not
    imported: the agents depend on core only)."""
    state: np.ndarray
    operator_action: int
    reward: Optional[float]
    next_state: Optional[np.ndarray]
    done: bool

    @property
    def has_transition(self) -> bool: ...


@dataclass
class FeedbackConfig:
    """How the trainers learn from corrections and fine-tune a policy file; see config/feedback.yaml."""
    margin: float = param(0.8, "DQN: Q of the operator's action must exceed the others' by this "
                               "(DQfD's expert margin, 0.8)", lo=0.0, hi=1e6)
    weight: float = param(1.0, "lambda: weight of the supervised term (DQN's margin loss, PPO's behaviour "
                               "cloning) added to the RL loss", lo=0.0, hi=1e6)
    demo_batch_size: int = param(64, "Corrected states per gradient step for the supervised term "
                                     "(all of them when there are fewer)", lo=1, hi=65536)
    demo_replay_fraction: float = param(0.1, "DQN: share of each TD batch drawn from the corrected steps "
                                             "with a logged reward and next state (kept apart, never "
                                             "overwritten; 0: TD on the agent's own experience only)",
                                        lo=0.0, hi=1.0)
    pretrain_steps: int = param(0, "Gradient steps on the corrections alone before the first env step of a "
                                   "fresh run (DQfD's pre-training; 0: none, the default: on a few corrected "
                                   "states alone the network generalises the correction to every state)",
                                lo=0, hi=10_000_000)
    fine_tune_start_e: float = param(0.05, "DQN with an initial policy file: epsilon starts here instead "
                                           "of start_e (the file's policy explores little)", lo=0.0, hi=1.0)
    anchor_weight: float = param(10.0, "With an initial policy file: weight of a penalty holding the network to "
                                       "the initial policy on the agent's own states (DQN: mean squared "
                                       "difference of Q(s, .) on each TD batch's own transitions; PPO: KL "
                                       "divergence from the initial actor on each minibatch), as RLHF holds a "
                                       "fine-tuned model to its reference: corrections change the policy where "
                                       "they apply, not everywhere (0: no anchor)", lo=0.0, hi=1e6)
    anchor_radius: float = param(0.1, "States within this distance of a corrected state (the largest "
                                      "difference of any one feature; the state's features lie in [-1, 1]) "
                                      "are not held by the anchor: there the operator's word counts",
                                 lo=0.0, hi=10.0)

    def __post_init__(self):
        validate(self, "FeedbackConfig")


def margin_loss(q: torch.Tensor, expert_actions: torch.Tensor, margin: float) -> torch.Tensor:
    """DQfD's J_E averaged over a batch: ``q`` (B, n_actions) Q-values, ``expert_actions`` (B,) a_E."""
    l_margin = torch.full_like(q, float(margin))
    l_margin.scatter_(1, expert_actions.unsqueeze(1), 0.0)
    q_expert = q.gather(1, expert_actions.unsqueeze(1)).squeeze(1)
    return ((q + l_margin).max(dim=1).values - q_expert).mean()


def anchor_kl(logits: torch.Tensor, reference_logits: torch.Tensor,
              held_rows: Optional[torch.Tensor] = None) -> torch.Tensor:
    """KL(pi || pi_ref) averaged over a batch of states (``held_rows``: 1/0 per state, see
    :func:`anchor_mask`): how far the actor moved from the initial one."""
    logp, logp_ref = F.log_softmax(logits, dim=1), F.log_softmax(reference_logits, dim=1)
    kl = (logp.exp() * (logp - logp_ref)).sum(dim=1)
    return (kl if held_rows is None else kl * held_rows).mean()


def anchor_mask(obs: torch.Tensor, corrected: Optional[torch.Tensor], radius: float) -> torch.Tensor:
    """1 for the states of ``obs`` (B, n) the anchor holds, 0 for those within ``radius`` (max-norm) of a
    corrected state (``corrected`` (N, n); None: every state is held)."""
    if corrected is None or len(corrected) == 0:
        return torch.ones(len(obs))
    near = torch.cdist(obs, corrected, p=float("inf")).min(dim=1).values <= radius
    return (~near).float()


def frozen_copy(net: torch.nn.Module) -> torch.nn.Module:
    """The initial network as the anchor's reference: a copy that takes no gradient."""
    import copy
    return copy.deepcopy(net).requires_grad_(False)


def bc_loss(logits: torch.Tensor, expert_actions: torch.Tensor) -> torch.Tensor:
    """Behaviour cloning: the cross-entropy of the action logits (B, n_actions) toward a_E (B,)."""
    return F.cross_entropy(logits, expert_actions)


class DemoSet:
    """The corrections as tensors: every corrected state with the operator's action, and the corrected
    steps with a known reward and next state as a replay buffer of their own (sized to hold them all)."""

    def __init__(self, feedback: Sequence, obs_size: int):
        if not feedback:
            raise ValueError("DemoSet needs at least one correction")
        states = np.stack([np.asarray(f.state, np.float32).reshape(-1) for f in feedback])
        if states.shape[1] != obs_size:
            raise ValueError(f"the corrections have states of {states.shape[1]} values, the env {obs_size}")
        self.states = torch.from_numpy(states)
        self.actions = torch.tensor([int(f.operator_action) for f in feedback], dtype=torch.int64)
        steps = [f for f in feedback if f.has_transition]
        self.replay: Optional[ReplayBuffer] = None
        if steps:
            self.replay = ReplayBuffer(len(steps), obs_size)
            for f in steps:   # the step the operator's action took: (s, a_E, r, s', done)
                self.replay.add(np.asarray(f.state, np.float32), int(f.operator_action), float(f.reward),
                                np.asarray(f.next_state, np.float32), bool(f.done))
        self.n_corrections, self.n_transitions = len(feedback), len(steps)
        h = hashlib.sha256(states.tobytes())
        h.update(self.actions.numpy().tobytes())
        if self.replay is not None:
            for name in ("rewards", "next_obs", "dones"):
                h.update(getattr(self.replay, name).tobytes())
        self.digest = h.hexdigest()[:16]

    def sample_states(self, batch_size: int, rng: np.random.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        """``batch_size`` corrected states and their a_E, drawn without replacement (all when fewer)."""
        n = len(self.actions)
        if n <= batch_size:
            return self.states, self.actions
        idx = torch.from_numpy(rng.choice(n, size=batch_size, replace=False))
        return self.states[idx], self.actions[idx]

    def td_count(self, batch_size: int, fraction: float) -> int:
        """How many of a TD batch of ``batch_size`` come from the demo transitions."""
        if self.replay is None or fraction <= 0:
            return 0
        return min(batch_size, max(1, int(round(fraction * batch_size))))


def mixed_batch(agent_batch: Optional[Batch], demo_batch: Optional[Batch]) -> Batch:
    """The agent's and the demo transitions as one TD batch."""
    if agent_batch is None or demo_batch is None:
        return agent_batch if demo_batch is None else demo_batch
    return Batch(*(torch.cat([a, d]) for a, d in zip(agent_batch, demo_batch)))


def load_init_policy(init, *, obs_size: int, n_actions: int, observation_names: Optional[Sequence[str]],
                     output: str, hidden: Sequence[int]) -> TorchPolicy:
    """The initial policy of a fine-tune (a path or a loaded TorchPolicy), checked against the env and the
    network the trainer builds; PolicyFileError naming the file when it does not fit."""
    if isinstance(init, TorchPolicy):
        policy, path = init, init.path or "<TorchPolicy>"
        if policy.obs_size != obs_size or policy.n_actions != n_actions:
            raise PolicyFileError(path, f"was made for {policy.obs_size} state values and {policy.n_actions} "
                                        f"actions, the env has {obs_size} and {n_actions}")
    else:
        path = os.fspath(init)
        policy = load_policy(path, expected_obs_size=obs_size, expected_n_actions=n_actions,
                             expected_observation_names=observation_names)
    if policy.output != output:
        want = "a DQN / Double DQN (Q-values)" if output == "q_values" else "a PPO (logits)"
        raise PolicyFileError(path, f"is a {policy.algorithm} policy ({policy.output}); this trainer "
                                    f"fine-tunes {want} policy")
    if list(policy.hidden) != [int(h) for h in hidden]:
        raise PolicyFileError(path, f"has hidden layers {list(policy.hidden)}, the trainer's config "
                                    f"{[int(h) for h in hidden]} (set the config's hidden widths to the file's)")
    return policy


def copy_weights(policy: TorchPolicy, net: torch.nn.Sequential) -> None:
    """The policy's weights into ``net`` (an MLP of the same shape), in place (optimizers keep working)."""
    net.load_state_dict({k: v.detach().clone().float() for k, v in policy.module.state_dict().items()})


def run_record(config: FeedbackConfig, demos: Optional[DemoSet], init: Optional[TorchPolicy]) -> dict:
    """What a checkpoint's config check compares about the feedback: the config, the corrections' counts
    and digest, the initial policy's weights digest (not its path: the same file moved still resumes),
    so a resume with other corrections or another initial policy is refused like any config change."""
    record = {**asdict(config), "corrections": 0, "transitions": 0, "corrections_digest": None,
              "init_digest": None}
    if demos is not None:
        record.update(corrections=demos.n_corrections, transitions=demos.n_transitions,
                      corrections_digest=demos.digest)
    if init is not None:
        h = hashlib.sha256()
        for k, v in sorted(init.module.state_dict().items()):
            h.update(k.encode())
            h.update(v.detach().float().numpy().tobytes())
        record["init_digest"] = h.hexdigest()[:16]
    return record


@dataclass
class FeedbackRun:
    """A trainer's feedback set-up: the config, the corrections as tensors and the initial policy (each
    None when not given)."""
    config: FeedbackConfig
    demos: Optional[DemoSet]
    init: Optional[TorchPolicy]


def prepare(feedback: Optional[Sequence], feedback_config: Optional[FeedbackConfig], init_policy, *, obs_size: int,
            n_actions: int, observation_names: Optional[Sequence[str]], output: str, hidden: Sequence[int],
            config_dict: dict) -> FeedbackRun:
    """The trainers' common start: the config validated, the corrections read into a :class:`DemoSet`,
    the initial policy loaded and checked (:func:`load_init_policy`), and, when either is given, their
    :func:`run_record` added to ``config_dict`` (the checkpoint's config; without them it stays the one of
    before)."""
    config = feedback_config or FeedbackConfig()
    validate(config, "FeedbackConfig")
    demos = DemoSet(feedback, obs_size) if feedback else None
    init = None if init_policy is None else load_init_policy(
        init_policy, obs_size=obs_size, n_actions=n_actions, observation_names=observation_names, output=output,
        hidden=hidden)
    if demos is not None or init is not None:
        config_dict["feedback"] = run_record(config, demos, init)
    return FeedbackRun(config, demos, init)
