"""The training checkpoint, written atomically (:func:`offload_nav.core.file_io.atomic_write`).

A checkpoint is one file, ``<checkpoint_dir>/checkpoint.pt``, written by ``torch.save`` and read back
with ``torch.load(weights_only=True)`` (tensors and plain data only: loading never runs code). It
holds everything a run needs to continue exactly: networks, optimizer state, the replay buffer (DQN)
or the partial rollout (PPO) as tensors, numpy's generator state (as JSON), torch's RNG state, the
step and episode counters and the schedule position (the global step), plus the config, the
``total_steps`` of the run and the spaces, which a resume checks. Trainers of one env write it between
episodes, so a resumed run repeats the straight run bit for bit (the env is reseeded at every reset).
Trainers of a vector env write it between vector steps, with the number of envs (``envs``); the
resumed run starts fresh episodes in all of them.
"""
from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

from offload_nav.core.file_io import atomic_write

CHECKPOINT_NAME = "checkpoint.pt"
CHECKPOINT_FORMAT = "offload_nav.checkpoint"
CHECKPOINT_VERSION = 1


class CheckpointError(RuntimeError):
    """A checkpoint cannot be read or does not belong to the run trying to resume from it."""


def torch_save_atomic(path: str | os.PathLike, obj: Any) -> Path:
    return atomic_write(path, lambda fh: torch.save(obj, fh))


def safe_torch_load(path: str | os.PathLike) -> tuple[Any, str | None]:
    """``torch.load(path, weights_only=True)`` that never unpickles anything but tensors and plain data
    and never goes through torch's legacy (non-zip) reader. Returns (object, None) or (None, problem)."""
    path = os.fspath(path)
    try:
        if not os.path.isfile(path):
            return None, "does not exist" if not os.path.exists(path) else "is not a regular file"
        if os.path.getsize(path) == 0:
            return None, "is empty (truncated)"
        if not zipfile.is_zipfile(path):
            return None, ("is not a torch zip archive: truncated, corrupt, or a plain pickle "
                          "(which is never unpickled)")
    except OSError as exc:
        return None, f"cannot be read: {exc.strerror or exc}"
    try:
        return torch.load(path, map_location="cpu", weights_only=True), None
    except OSError as exc:
        return None, f"cannot be read: {exc.strerror or exc}"
    except Exception as exc:  # noqa: BLE001 - every failure of a foreign file is reported, not raised raw
        text = str(exc)
        if "Weights only load failed" in text:
            reason = text.split("WeightsUnpickler error:")[-1].strip().splitlines()[0] \
                if "WeightsUnpickler error:" in text else ""
            if any(w in reason for w in _FOREIGN_OBJECT_ERRORS):
                return None, ("refused: it holds objects other than tensors and plain data (a pickle that "
                              f"could run code); nothing was executed: {reason[:200]}")
            return None, f"is truncated or corrupt (its pickle is damaged: {reason[:200] or 'unreadable'})"
        return None, f"is truncated or corrupt ({type(exc).__name__}: {text.splitlines()[0] if text else ''})"


_FOREIGN_OBJECT_ERRORS = ("GLOBAL", "global", "Can only", "allowlist", "safe_globals")
"""Phrases of torch's weights-only unpickler refusing an object (as opposed to damaged bytes)."""


# --- RNG states ---------------------------------------------------------------------------
def numpy_rng_state(rng: np.random.Generator) -> str:
    return json.dumps(rng.bit_generator.state)


def set_numpy_rng_state(rng: np.random.Generator, state: str) -> None:
    rng.bit_generator.state = json.loads(state)


# --- numpy <-> tensor trees (weights_only loads tensors, not numpy arrays) -----------------
def arrays_to_tensors(d: dict) -> dict:
    return {k: torch.from_numpy(np.ascontiguousarray(v)) if isinstance(v, np.ndarray) else v for k, v in d.items()}


def tensors_to_arrays(d: dict) -> dict:
    return {k: v.numpy() if isinstance(v, torch.Tensor) else v for k, v in d.items()}


# --- checkpoint ---------------------------------------------------------------------------
def checkpoint_path(checkpoint_dir: str | os.PathLike) -> Path:
    return Path(checkpoint_dir) / CHECKPOINT_NAME


def save_checkpoint(path: str | os.PathLike, state: dict) -> Path:
    """Writes a training state dict (see the module doc) atomically."""
    return torch_save_atomic(path, {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, **state})


def load_checkpoint(path: str | os.PathLike) -> dict:
    """Reads a checkpoint; CheckpointError naming the file and the problem."""
    obj, problem = safe_torch_load(path)
    if problem is not None:
        raise CheckpointError(f"checkpoint {os.fspath(path)} {problem}")
    if not isinstance(obj, dict) or obj.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"checkpoint {os.fspath(path)} is not an offload_nav training checkpoint")
    if obj.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(f"checkpoint {os.fspath(path)} has version {obj.get('version')!r}, "
                              f"this code reads version {CHECKPOINT_VERSION}")
    return obj


def check_resumable(ckpt: dict, path: str | os.PathLike, algorithm: str, config: dict, total_steps: int,
                    obs_size: int, n_actions: int, ignore: tuple[str, ...] = ("checkpoint_interval",)) -> None:
    """CheckpointError unless ``ckpt`` was written by a run of the same algorithm, config (up to
    ``ignore``), total_steps and spaces."""
    where = f"checkpoint {os.fspath(path)}"
    if ckpt.get("algorithm") != algorithm:
        raise CheckpointError(f"{where} is from a {ckpt.get('algorithm')!r} run, not {algorithm!r}")
    if (ckpt.get("obs_size"), ckpt.get("n_actions")) != (obs_size, n_actions):
        raise CheckpointError(f"{where} is for {ckpt.get('obs_size')} observation values and "
                              f"{ckpt.get('n_actions')} actions; the env has {obs_size} and {n_actions}")
    if ckpt.get("total_steps") != total_steps:
        raise CheckpointError(f"{where} is from a run of total_steps={ckpt.get('total_steps')}, not {total_steps} "
                              "(the exploration schedule depends on it); use another checkpoint_dir")
    saved = ckpt.get("config", {})
    diff = sorted(k for k in set(saved) | set(config) if k not in ignore and saved.get(k) != config.get(k))
    if diff:
        detail = ", ".join(f"{k}: {saved.get(k)!r} -> {config.get(k)!r}" for k in diff)
        raise CheckpointError(f"{where} was written with another config ({detail}); use another checkpoint_dir")


class RunCheckpoint:
    """The checkpoint of one training run, shared by the DQN and PPO loops: where it goes, when it is
    due, what is saved (the agent, both RNGs, the counters, plus the loop's own ``extra`` entries: the
    replay buffer or the partial rollout) and the checked resume. Without a directory it does nothing."""

    def __init__(self, checkpoint_dir, algorithm: str, config: dict, total_steps: int, obs_size: int,
                 n_actions: int, interval: int):
        self.file = checkpoint_path(checkpoint_dir) if checkpoint_dir is not None else None
        self.algorithm, self.config, self.total_steps = algorithm, config, int(total_steps)
        self.obs_size, self.n_actions, self.interval = int(obs_size), int(n_actions), int(interval)

    def due(self, count: dict) -> bool:
        """Whether ``interval`` steps passed since the last checkpoint (and the run is not at its end)."""
        return (self.file is not None and count["global_step"] - count["last_checkpoint_step"] >= self.interval
                and count["global_step"] < self.total_steps)

    def save(self, agent, rng: np.random.Generator, count: dict, finished: bool, **extra) -> None:
        """Writes the run's state atomically; ``count["last_checkpoint_step"]`` becomes the global step."""
        if self.file is None:
            return
        count["last_checkpoint_step"] = count["global_step"]
        save_checkpoint(self.file, {
            "algorithm": self.algorithm, "config": self.config, "total_steps": self.total_steps,
            "obs_size": self.obs_size, "n_actions": self.n_actions, "observation_names": agent.observation_names,
            "agent": agent.state_dict(), "numpy_rng": numpy_rng_state(rng), "torch_rng": torch.get_rng_state(),
            "counters": dict(count), "finished": finished, **extra})

    def resume(self, agent, rng: np.random.Generator, count: dict) -> dict | None:
        """With a checkpoint of this run on disk: restores the agent, the RNGs and ``count`` from it and
        returns it (for the loop's own entries); None when there is none. CheckpointError when it is
        unreadable or from another run."""
        if self.file is None or not self.file.exists():
            return None
        ckpt = load_checkpoint(self.file)
        check_resumable(ckpt, self.file, self.algorithm, self.config, self.total_steps, self.obs_size,
                        self.n_actions)
        agent.load_state_dict(ckpt["agent"])
        set_numpy_rng_state(rng, ckpt["numpy_rng"])
        torch.set_rng_state(ckpt["torch_rng"])
        count.update({k: int(v) for k, v in ckpt["counters"].items()})
        return ckpt
