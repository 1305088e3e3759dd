"""Policy files: the trained network as weights only, loaded safely, and a TorchScript export.

Policy file (``save_policy``; suffix ``.pt`` by convention), written atomically by ``torch.save``::

    {"format": "offload_nav.policy", "version": 1,
     "metadata": {"algorithm": "dqn" | "ddqn" | "ppo", "output": "q_values" | "logits",
                  "obs_size": int, "n_actions": int, "hidden": [int, ...], "activation": "relu",
                  "observation_names": [str, ...] | None, "trained_steps": int, "config": {...},
                  "torch_version": str, "extra": {...}},        # JSON-serialisable, checked on save
     "state_dict": {"0.weight": Tensor, "0.bias": Tensor, "2.weight": ...}}   # the nn.Sequential MLP

Only the acting network is saved (DQN's online Q-network, PPO's actor). :func:`load_policy` reads it
with ``torch.load(weights_only=True)`` after checking it is a zip archive, so a pickle that would run
code is refused without running it; every failure (missing, truncated, corrupt, foreign, made for
another state size) is a :class:`PolicyFileError` naming the file and the problem.

:func:`export_torchscript` writes a TorchScript module for the robot (``torch.jit.load(path)``):
``forward(obs)`` returns the network outputs for a (n,) or (batch, n) float32 tensor, ``act(obs)``
the greedy action; the metadata is in the archive's extra file ``metadata.json``. TorchScript is
deprecated upstream (torch 2.13 warns) but still loads on any libtorch; the weights-only file is the
primary format and the one to load from untrusted places.
"""
from __future__ import annotations

import dataclasses
import io
import json
import os
import warnings
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np
import torch
from torch import nn

from offload_nav.agents.checkpoint import safe_torch_load, torch_save_atomic
from offload_nav.agents.errors import PolicyFileError
from offload_nav.agents.networks import mlp
from offload_nav.agents.policies import Policy
from offload_nav.core.file_io import atomic_write

POLICY_FORMAT = "offload_nav.policy"
POLICY_VERSION = 1
ALGORITHMS = ("dqn", "ddqn", "ppo")
OUTPUTS = ("q_values", "logits")


def _network_of(agent) -> tuple[nn.Sequential, str]:
    """The acting network of a DQNAgent / PPOAgent / TorchPolicy and what it outputs."""
    if isinstance(agent, TorchPolicy):
        return agent.module, agent.output
    if hasattr(agent, "q_net"):
        return agent.q_net.net, "q_values"
    if hasattr(agent, "actor"):
        return agent.actor.net, "logits"
    raise TypeError(f"cannot save a policy from {type(agent).__name__}: expected a DQNAgent, PPOAgent "
                    "or TorchPolicy")


def policy_metadata(agent, observation_names: Optional[Sequence[str]] = None,
                    extra: Optional[dict] = None) -> dict:
    if isinstance(agent, TorchPolicy):
        meta = dict(agent.metadata)
    else:
        config = getattr(agent, "config", None)
        meta = {"algorithm": agent.algorithm, "output": _network_of(agent)[1],
                "obs_size": int(agent.obs_size), "n_actions": int(agent.n_actions),
                "hidden": [int(h) for h in agent.hidden], "activation": "relu",
                "observation_names": getattr(agent, "observation_names", None),
                "trained_steps": int(getattr(agent, "trained_steps", 0)),
                "config": dataclasses.asdict(config) if dataclasses.is_dataclass(config) else {},
                "torch_version": torch.__version__, "extra": {}}
    if observation_names is not None:
        meta["observation_names"] = [str(n) for n in observation_names]
    if extra:
        meta["extra"] = {**meta.get("extra", {}), **extra}
    names = meta.get("observation_names")
    if names is not None and len(names) != meta["obs_size"]:
        raise ValueError(f"{len(names)} observation names for a state of {meta['obs_size']} values")
    try:
        meta = json.loads(json.dumps(meta))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"policy metadata is not JSON-serialisable: {exc}") from exc
    return meta


def save_policy(path: str | os.PathLike, agent, *, observation_names: Optional[Sequence[str]] = None,
                extra: Optional[dict] = None) -> Path:
    """Writes the agent's acting network and metadata to ``path`` (atomically); returns the path."""
    net, _ = _network_of(agent)
    meta = policy_metadata(agent, observation_names, extra)
    state = {k: v.detach().cpu().clone().contiguous() for k, v in net.state_dict().items()}
    return torch_save_atomic(path, {"format": POLICY_FORMAT, "version": POLICY_VERSION,
                                    "metadata": meta, "state_dict": state})


def _check_metadata(meta: Any, fail) -> dict:
    if not isinstance(meta, dict):
        fail("has no metadata dict")

    def need(key, ok, what):
        if key not in meta:
            fail(f"metadata lacks '{key}'")
        if not ok(meta[key]):
            fail(f"metadata '{key}' = {meta[key]!r}: expected {what}")

    def is_int(v, lo):
        return isinstance(v, int) and not isinstance(v, bool) and v >= lo

    need("algorithm", lambda v: v in ALGORITHMS, f"one of {list(ALGORITHMS)}")
    need("output", lambda v: v in OUTPUTS, f"one of {list(OUTPUTS)}")
    need("obs_size", lambda v: is_int(v, 1), "a positive integer")
    need("n_actions", lambda v: is_int(v, 2), "an integer >= 2")
    need("hidden", lambda v: isinstance(v, list) and v and all(is_int(h, 1) for h in v),
         "a non-empty list of positive integers")
    need("activation", lambda v: v == "relu", "'relu'")
    names = meta.get("observation_names")
    if names is not None and (not isinstance(names, list) or len(names) != meta["obs_size"]
                              or not all(isinstance(n, str) for n in names)):
        fail(f"metadata 'observation_names' = {names!r}: expected {meta['obs_size']} strings or null")
    return meta


def load_policy(path: str | os.PathLike, *, expected_obs_size: Optional[int] = None,
                expected_n_actions: Optional[int] = None,
                expected_observation_names: Optional[Sequence[str]] = None) -> "TorchPolicy":
    """Loads a :func:`save_policy` file without running any code from it. ``expected_*``: what the
    caller's state and actions look like; a file made for others raises PolicyFileError (as does a
    missing, truncated, corrupt or unsafe file). Names are compared only when the file has them."""
    path = os.fspath(path)

    def fail(problem: str):
        raise PolicyFileError(path, problem)

    obj, problem = safe_torch_load(path)
    if problem is not None:
        fail(problem)
    if not isinstance(obj, dict) or obj.get("format") != POLICY_FORMAT:
        fail(f"is not an offload_nav policy file (no format '{POLICY_FORMAT}')")
    if obj.get("version") != POLICY_VERSION:
        fail(f"has format version {obj.get('version')!r}; this code reads version {POLICY_VERSION}")
    meta = _check_metadata(obj.get("metadata"), fail)
    if expected_obs_size is not None and meta["obs_size"] != int(expected_obs_size):
        fail(f"was made for a state of {meta['obs_size']} values, but the state here has "
             f"{int(expected_obs_size)}")
    if expected_n_actions is not None and meta["n_actions"] != int(expected_n_actions):
        fail(f"was made for {meta['n_actions']} actions, but {int(expected_n_actions)} are expected here")
    names = None if expected_observation_names is None else [str(n) for n in expected_observation_names]
    if names is not None and meta.get("observation_names") is not None and meta["observation_names"] != names:
        fail(f"was made for the state {meta['observation_names']}, but the state here is {names}")
    state = obj.get("state_dict")
    if not isinstance(state, dict) or not all(isinstance(k, str) and isinstance(v, torch.Tensor)
                                              for k, v in state.items()):
        fail("has no state_dict of tensors")
    net = mlp(meta["obs_size"], meta["hidden"], meta["n_actions"])
    try:
        net.load_state_dict({k: v.float() for k, v in state.items()}, strict=True)
    except (RuntimeError, ValueError) as exc:
        fail(f"weights do not match its metadata ({meta['obs_size']} -> {meta['hidden']} -> "
             f"{meta['n_actions']}): {str(exc).splitlines()[0]} ...")
    if not all(torch.isfinite(p).all() for p in net.parameters()):
        fail("weights contain NaN or infinity")
    return TorchPolicy(net, meta, path)


class TorchPolicy(Policy):
    """A loaded policy: ``act(obs) -> int`` (greedy), ``q_values(obs)`` (DQN) or
    ``probabilities(obs)`` (PPO), ``scores(obs)`` (the raw network output: Q-values or logits).

    The decision is computed with numpy (float64) on the weights extracted once at load, which
    takes microseconds per call; ``module`` is the same network in torch (float32) for export or
    batch evaluation. ``obs`` is any sequence of ``obs_size`` finite numbers (ValueError otherwise)."""

    def __init__(self, module: nn.Sequential, metadata: dict, path: Optional[str] = None):
        self.module = module.eval().requires_grad_(False)
        self.metadata = dict(metadata)
        self.path = path
        self.algorithm: str = metadata["algorithm"]
        self.output: str = metadata["output"]
        self.obs_size: int = int(metadata["obs_size"])
        self.n_actions: int = int(metadata["n_actions"])
        self.hidden: tuple = tuple(metadata["hidden"])
        self.observation_names: Optional[list] = metadata.get("observation_names")
        linears = [m for m in module if isinstance(m, nn.Linear)]
        self._layers = [(m.weight.detach().double().numpy().copy(), m.bias.detach().double().numpy().copy())
                        for m in linears]

    def scores(self, obs) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float64)
        if x.shape != (self.obs_size,):
            x = x.reshape(-1)
            if x.shape[0] != self.obs_size:
                raise ValueError(f"observation has {x.shape[0]} values, the policy expects {self.obs_size}")
        if not np.isfinite(x).all():
            raise ValueError(f"observation is not finite: {x.tolist()}")
        *hidden, (w_out, b_out) = self._layers
        for w, b in hidden:
            x = w @ x
            x += b
            np.maximum(x, 0.0, out=x)
        return w_out @ x + b_out

    def act(self, obs, info=None) -> int:
        return int(np.argmax(self.scores(obs)))

    def q_values(self, obs) -> np.ndarray:
        if self.output != "q_values":
            raise TypeError(f"a {self.algorithm} policy has no Q-values; use probabilities()")
        return self.scores(obs)

    def probabilities(self, obs) -> np.ndarray:
        if self.output != "logits":
            raise TypeError(f"a {self.algorithm} policy has Q-values, not probabilities; use q_values()")
        z = self.scores(obs)
        e = np.exp(z - z.max())
        return e / e.sum()


class _ScriptedPolicy(nn.Module):
    def __init__(self, net: nn.Sequential):
        super().__init__()
        self.net = net

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)

    @torch.jit.export
    def act(self, obs: torch.Tensor) -> int:
        out = self.net(obs.reshape(1, -1))
        return int(torch.argmax(out[0]).item())


def export_torchscript(path: str | os.PathLike, agent, *, observation_names: Optional[Sequence[str]] = None) -> Path:
    """Writes a TorchScript module of the agent's (or TorchPolicy's) acting network, atomically."""
    import copy
    net, _ = _network_of(agent)
    meta = policy_metadata(agent, observation_names)
    module = _ScriptedPolicy(copy.deepcopy(net).cpu().eval().requires_grad_(False))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        scripted = torch.jit.script(module)
        buf = io.BytesIO()
        torch.jit.save(scripted, buf, _extra_files={"metadata.json": json.dumps(meta)})
    return atomic_write(path, lambda fh: fh.write(buf.getvalue()))
