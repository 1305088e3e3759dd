"""N envs stepped together, for the trainers' ``--envs N``: one env in this process, or N in their own.

:func:`make_vector_env` builds gymnasium's ``AsyncVectorEnv`` (one process per env) with autoreset
off: the trainer resets an env whose episode ended itself, with a seed drawn from the run's generator,
so every episode is seeded as in a single-env run, and the step that ends an episode returns the true
final observation (no ``final_obs`` to fish out of the info). :class:`EnvBatch` gives the trainers one
interface over a plain env (N = 1, stepped directly, exactly as before) and such a vector env: reset
some of the envs, step all of them, and per-env lists back, with each env's own ``info`` dict.

Nothing here imports torch: the worker processes import this module and the env, never torch.
"""
from __future__ import annotations

import contextlib
import functools
import os
import sys
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

import gymnasium as gym
import numpy as np

MAX_ENVS = 64
"""More env processes than this is a mistake on any machine this runs on."""

INFO_KEY = "env_info"
"""The one key of a worker's batched info: its env's whole info dict (see :class:`WholeInfo`)."""

ONE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
"""The environment of the worker processes: one env per process, so one BLAS / OpenMP thread each
(N workers with a thread per core each would oversubscribe the cores the trainer needs too)."""


class _Info:
    """An env's info dict, kept whole through the vector env (which batches plain dicts key by key
    into arrays typed by the first env's value: a later float truncated to an int, a None made NaN)."""

    def __init__(self, info: dict):
        self.info = info


class WholeInfo(gym.Wrapper):
    """Passes the env's info as one object under :data:`INFO_KEY`, and actions as Python ints (the
    vector env hands each env a numpy integer; single-env callers pass ints)."""

    @property
    def observation_names(self):
        """The env's ``observation_names`` or None (never raises: an error in a worker closes its pipe)."""
        return getattr(self.env.unwrapped, "observation_names", getattr(self.env, "observation_names", None))

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, {INFO_KEY: _Info(info)}

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(int(action))
        return obs, reward, terminated, truncated, {INFO_KEY: _Info(info)}


def _whole_info_env(env_fn: Callable[[], gym.Env]) -> gym.Env:
    return WholeInfo(env_fn())


@contextlib.contextmanager
def package_first() -> Iterator[None]:
    """``sys.path`` with the folder this process imported ``offload_nav`` from first, for the processes
    started inside: ``spawn`` hands them this process's ``sys.path``, in which catkin's devel-space
    ``offload_nav/__init__.py`` has put the source folder first, and a child importing the package from
    there would lack the C++ modules, which live in the devel space."""
    import offload_nav
    root = str(Path(offload_nav.__file__).resolve().parent.parent)
    sys.path.insert(0, root)
    try:
        yield
    finally:
        sys.path.remove(root)


@contextlib.contextmanager
def environment(values: dict[str, str]) -> Iterator[None]:
    """``os.environ`` with ``values`` set for the duration (processes started inside inherit them)."""
    before = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in before.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def make_vector_env(env_fns: Sequence[Callable[[], gym.Env]], asynchronous: bool = True) -> gym.vector.VectorEnv:
    """A vector env of ``len(env_fns)`` envs with autoreset off, for :class:`EnvBatch`.

    ``env_fns``: picklable zero-argument factories (top-level functions or ``functools.partial`` of
    them); with ``asynchronous`` each runs in its own process, started with ``spawn`` (a fresh
    interpreter: no copy of the trainer's torch threads, locks or open files, as ``fork`` would make)
    and one BLAS thread; ``spawn`` runs the calling script's top level again in each, so a script building
    one needs the ``if __name__ == "__main__":`` guard. ``asynchronous=False``: all in this process
    (gymnasium's SyncVectorEnv)."""
    if not 1 <= len(env_fns) <= MAX_ENVS:
        raise ValueError(f"make_vector_env: {len(env_fns)} envs, expected 1 to {MAX_ENVS}")
    fns = [functools.partial(_whole_info_env, fn) for fn in env_fns]
    mode = gym.vector.AutoresetMode.DISABLED
    if not asynchronous:
        envs = gym.vector.SyncVectorEnv(fns, autoreset_mode=mode)
    else:
        with environment(ONE_THREAD), package_first():
            envs = gym.vector.AsyncVectorEnv(fns, context="spawn", autoreset_mode=mode)
    envs.whole_info = True   # every env is wrapped in WholeInfo
    return envs


def unbatch_info(infos: dict, i: int) -> dict:
    """Env ``i``'s info out of a vector env's batched info dict (arrays plus ``_key`` masks)."""
    out = {}
    for key, value in infos.items():
        if key.startswith("_") or not infos.get(f"_{key}", np.ones(i + 1, bool))[i]:
            continue
        out[key] = unbatch_info(value, i) if isinstance(value, dict) else value[i]
    return out


class EnvBatch:
    """N envs as the trainers step them: ``env`` is one gymnasium env (N = 1) or a vector env with
    autoreset off (:func:`make_vector_env`). Observations, rewards, flags and infos come back as
    per-env lists, rewards as floats and flags as bools."""

    def __init__(self, env):
        self.env = env
        self.is_vector = isinstance(env, gym.vector.VectorEnv)
        if self.is_vector:
            mode = env.metadata.get("autoreset_mode")
            if mode != gym.vector.AutoresetMode.DISABLED:
                raise ValueError(f"the trainers reset finished envs themselves: a vector env needs "
                                 f"autoreset_mode=DISABLED (make_vector_env builds one), got {mode}")
            self.n = int(env.num_envs)
            self.observation_space, self.action_space = env.single_observation_space, env.single_action_space
        else:
            self.n = 1
            self.observation_space, self.action_space = env.observation_space, env.action_space

    def reset(self, indices: Sequence[int], seeds: Sequence[int]) -> list[tuple[Any, dict]]:
        """Starts new episodes in envs ``indices`` (the others keep theirs), env ``indices[k]`` with
        ``seeds[k]``; their (observation, info) in that order."""
        if not self.is_vector:
            return [self.env.reset(seed=seeds[0])]
        mask = np.zeros(self.n, np.bool_)
        per_env: list = [None] * self.n
        for i, s in zip(indices, seeds):
            mask[i], per_env[i] = True, s
        obs, infos = self.env.reset(seed=per_env, options={"reset_mask": mask})
        return [(obs[i], self._info(infos, i)) for i in indices]

    def step(self, actions: Sequence[int]):
        """One step of every env: (observations, rewards, terminated, truncated, infos), per env."""
        if not self.is_vector:
            obs, reward, terminated, truncated, info = self.env.step(actions[0])
            return [obs], [float(reward)], [bool(terminated)], [bool(truncated)], [info]
        obs, rewards, terminated, truncated, infos = self.env.step(np.asarray(actions, np.int64))
        return (list(obs), [float(r) for r in rewards], [bool(t) for t in terminated],
                [bool(t) for t in truncated], [self._info(infos, i) for i in range(self.n)])

    @staticmethod
    def _info(infos: dict, i: int) -> dict:
        if INFO_KEY in infos:
            return infos[INFO_KEY][i].info
        return unbatch_info(infos, i)

    @property
    def single_env(self):
        """The env itself when N = 1 and not a vector env, else None."""
        return None if self.is_vector else self.env

    def observation_names(self):
        """The (first) env's ``observation_names``, or None when it has none or cannot say."""
        if not self.is_vector:
            return None   # the trainers read a single env's names themselves
        if getattr(self.env, "whole_info", False):
            return self.env.get_attr("observation_names")[0]
        return None
