"""What a training run is apart from its algorithm, shared by :func:`.dqn.train` and :func:`.ppo.train`:
the set-up, the checkpoints and the resume, the warm start, stepping one env or several together, and
the callback after every episode. The trainers' loops are their update and little else.

The env
-------
Any gymnasium env with a 1-D Box observation and a Discrete action space, reset with a seed drawn from
the run's generator at every episode. Or N such envs stepped together: a vector env with autoreset
off (:func:`offload_nav.core.vector_env.make_vector_env`), each finished env reset the same way. Each
env's transition of a vector step is one env step of ``total_steps`` (in env order; the last vector
step is cut at ``total_steps``, the transitions beyond it dropped), so the schedules count env steps
as with one env.

Checkpoints and resume
----------------------
With a ``checkpoint_dir`` a checkpoint (:mod:`.checkpoint`, written atomically) goes to
``checkpoint_dir/checkpoint.pt`` every ``config.checkpoint_interval`` steps (one env: at the next
episode end; a vector env: at the next vector step), on a stop and at the end. With ``resume`` and a
checkpoint of the same run (algorithm, config, total_steps, spaces; CheckpointError otherwise) the run
continues from it, and a finished one returns its agent at once. One env resumes exactly where it
stopped, so a resumed run repeats the straight one bit for bit. A vector env starts fresh episodes in
all its envs (the interrupted ones are not reported; DQN keeps their transitions in the buffer, PPO
ends them in its partial rollout as a time limit would). The number of envs may change across a
resume, except for a partial PPO rollout.

What a call did (fresh or resumed, from which step, how many updates) is :class:`RunOutcome`, the
returned agent's ``outcome``: a run that ended before its first update says so there.

Training runs single-threaded with deterministic torch: the same config and env give bit-identical
weights. The corrections and initial policy of :mod:`.feedback` go into the checkpoint's config check.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Optional

import numpy as np

from offload_nav.agents import feedback as fb
from offload_nav.agents.checkpoint import RunCheckpoint
from offload_nav.agents.common import (Callback, EpisodeInfo, callback_says_stop, check_observation, episode_seed,
                                      mean_or_none, observation_names_of, space_sizes)
from offload_nav.core.params import validate
from offload_nav.core.vector_env import EnvBatch


@dataclass
class Running:
    """The episode running in one env: its current observation, what the report needs and, once it has
    ended, how."""
    obs: np.ndarray
    ret: float = 0.0
    length: int = 0
    losses: list = field(default_factory=list)
    """Losses of the gradient steps taken while it ran (with several envs: also on the others' steps)."""
    q_means: list = field(default_factory=list)
    env: int = 0
    terminated: bool = False
    truncated: bool = False
    info: dict = field(default_factory=dict)


@dataclass(frozen=True)
class RunOutcome:
    """What one call of a trainer did, for its caller to report (``agent.outcome``; not part of the
    agent's state, so weights and checkpoints are as without it)."""
    total_steps: int
    global_step: int
    """Env steps done when the call returned (``total_steps`` unless the callback stopped it)."""
    resumed_from: Optional[int]
    """The global step of the checkpoint the call resumed from; None: a fresh run."""
    already_finished: bool
    """The checkpoint was of the finished run: the call did no work."""
    updates: int
    """Gradient steps (DQN) or updates (PPO) of the whole run, resumed parts and pre-training included;
    0: the weights are the initial ones (fresh, or the initial policy file's)."""


def check_action(action, n_actions: int, who: str) -> int:
    a = int(action)
    if not 0 <= a < n_actions:
        raise ValueError(f"{who} returned action {action!r}, outside range({n_actions})")
    return a


class TrainingRun:
    """One run's env(s), generator, counters, checkpoint and the episodes running in its envs.

    ``counters``: the algorithm's own counters besides ``global_step`` and ``episodes`` (saved and
    restored with them). ``feedback``, ``feedback_config``, ``init_policy``, ``output`` and ``hidden``
    go to :func:`.feedback.prepare`; its result is :attr:`learning`."""

    def __init__(self, env, total_steps: int, config, algorithm: str, *, callback: Optional[Callback],
                 checkpoint_dir, counters: tuple[str, ...], feedback, feedback_config, init_policy, output: str,
                 hidden):
        validate(config, type(config).__name__)
        if int(total_steps) < 1:
            raise ValueError(f"total_steps must be >= 1, got {total_steps}")
        self.total_steps = int(total_steps)
        self.envs = EnvBatch(env)
        self.n_envs = self.envs.n
        self.obs_size, self.n_actions = space_sizes(self.envs)
        self.observation_names = observation_names_of(env, self.obs_size)
        config_dict = dataclasses.asdict(config)
        self.learning = fb.prepare(feedback, feedback_config, init_policy, obs_size=self.obs_size,
                                   n_actions=self.n_actions, observation_names=self.observation_names,
                                   output=output, hidden=hidden, config_dict=config_dict)
        self.rng = np.random.default_rng(config.seed)
        self.count = {"global_step": 0, "episodes": 0, **{k: 0 for k in counters}, "last_checkpoint_step": 0}
        self.checkpoint = RunCheckpoint(checkpoint_dir, algorithm, config_dict, self.total_steps, self.obs_size,
                                        self.n_actions, config.checkpoint_interval)
        self.callback = callback
        self.running: list[Optional[Running]] = [None] * self.n_envs   # None: that env is reset next
        self.ended: list[Running] = []        # the episodes the last vector step ended
        self.agent = None
        self._extra_state: Callable[[], dict] = dict
        self.resumed_from: Optional[int] = None
        self.already_finished = False

    @property
    def global_step(self) -> int:
        return self.count["global_step"]

    @property
    def done(self) -> bool:
        return self.count["global_step"] >= self.total_steps

    # --- checkpoints ----------------------------------------------------------------------
    def start(self, agent, resume: bool, extra_state: Callable[[], dict]) -> Optional[dict]:
        """Registers the agent and what the checkpoint holds besides it (``extra_state()``: the replay
        buffer, the partial rollout); with ``resume`` and this run's checkpoint on disk restores the
        agent, the generators and the counters from it and returns it, else None."""
        self.agent, self._extra_state = agent, extra_state
        ckpt = self.checkpoint.resume(agent, self.rng, self.count) if resume else None
        if ckpt is not None:
            self.resumed_from, self.already_finished = self.count["global_step"], bool(ckpt["finished"])
        return ckpt

    def outcome(self, agent, updates: int):
        """``agent`` with its :class:`RunOutcome` (``updates``: the algorithm's count of them), to return."""
        agent.outcome = RunOutcome(self.total_steps, self.count["global_step"], self.resumed_from,
                                   self.already_finished, int(updates))
        return agent

    def save(self, finished: bool = False) -> None:
        self.checkpoint.save(self.agent, self.rng, self.count, finished, **self._extra_state(), envs=self.n_envs)

    def last_observations(self) -> np.ndarray:
        """Each env's current observation (zeros where none runs), for a resumed vector run's cut."""
        return np.stack([r.obs if r is not None else np.zeros(self.obs_size, np.float32) for r in self.running])

    # --- the warm start -------------------------------------------------------------------
    def warm_start(self, policy, env, episodes: int, add: Callable) -> bool:
        """Plays ``episodes`` episodes of ``policy`` in ``env`` (one env), every transition to
        ``add(obs, action, reward, next_obs, terminated)``, each reported as a "warm_start" episode.
        False when the callback stopped it (nothing is learnt yet: no checkpoint, a new run starts afresh)."""
        for _ in range(episodes):
            policy.reset()
            obs, info = env.reset(seed=episode_seed(self.rng))
            obs = check_observation(obs, self.obs_size, "env.reset")
            ret, length, done = 0.0, 0, False
            while not done:
                action = check_action(policy.act(obs, info), self.n_actions, "warm_start_policy.act")
                next_obs, reward, terminated, truncated, info = env.step(action)
                next_obs = check_observation(next_obs, self.obs_size, "env.step")
                add(obs, action, float(reward), next_obs, terminated)
                ret, length, done, obs = ret + float(reward), length + 1, terminated or truncated, next_obs
            stop = callback_says_stop(self.callback, EpisodeInfo(
                "warm_start", self.count["warm_episodes"], ret, length, 0, self.total_steps, bool(terminated),
                bool(truncated), info=dict(info)))
            self.count["warm_episodes"] += 1
            if stop:
                return False
        return True

    # --- stepping the envs ----------------------------------------------------------------
    def observations(self) -> list[np.ndarray]:
        """Each env's observation, after starting an episode in every env that has none, each reset with a
        seed drawn from the run's generator in env order (one env: the single-env loop's reset)."""
        due = [i for i, r in enumerate(self.running) if r is None]
        if due:
            seeds = [episode_seed(self.rng) for _ in due]
            for i, (obs, _) in zip(due, self.envs.reset(due, seeds)):
                self.running[i] = Running(check_observation(obs, self.obs_size, "env.reset"), env=i)
        return [r.obs for r in self.running]

    def step(self, actions: list[int]) -> Iterator[tuple[int, np.ndarray, float, bool, bool]]:
        """Steps the envs with ``actions``; yields each env's transition (env, next observation (the true
        final one at an end), reward, terminated, truncated) once the run has counted it as a step. An
        episode that ended leaves :attr:`running` after its transition's turn, into :attr:`ended`."""
        next_obs, rewards, terminated, truncated, infos = self.envs.step(actions)
        self.ended = []
        for i in range(min(self.n_envs, self.total_steps - self.count["global_step"])):
            r = self.running[i]
            obs = check_observation(next_obs[i], self.obs_size, "env.step")
            r.obs, r.ret, r.length = obs, r.ret + rewards[i], r.length + 1
            self.count["global_step"] += 1
            self.agent.trained_steps = self.count["global_step"]
            yield i, obs, rewards[i], terminated[i], truncated[i]
            if terminated[i] or truncated[i]:
                r.terminated, r.truncated, r.info = terminated[i], truncated[i], dict(infos[i])
                self.ended.append(r)
                self.running[i] = None

    def running_episodes(self) -> list[Running]:
        return [r for r in self.running if r is not None]

    def report(self, fields: Callable[[Running], dict[str, Any]]) -> bool:
        """Reports every episode the last vector step ended (``fields(episode)``: the algorithm's
        EpisodeInfo fields), then writes a checkpoint when one is due (one env: between episodes, so a
        resume repeats the straight run; a vector env: at any vector step) or the callback asked to stop.
        True when it did."""
        stop = False
        for r in self.ended:
            stop = callback_says_stop(self.callback, EpisodeInfo(
                "train", self.count["episodes"], r.ret, r.length, self.count["global_step"], self.total_steps,
                r.terminated, r.truncated, loss=mean_or_none(r.losses), info=r.info, env=r.env,
                **fields(r))) or stop
            self.count["episodes"] += 1
        if stop or ((self.ended or self.envs.is_vector) and self.checkpoint.due(self.count)):
            self.save()
        return stop
