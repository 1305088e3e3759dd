"""Learning agents for the offloading decision: DQN / Double DQN, PPO, policy files.

They work with any gymnasium env with a 1-D Box observation and a Discrete action space, or with N
of them stepped together in their own processes (:func:`offload_nav.core.vector_env.make_vector_env`,
``train --envs N``). The one
policy interface is ``act(observation, info=None) -> action`` (:class:`offload_nav.core.policy.Policy`). Train with
:func:`offload_nav.agents.dqn.train` / :func:`offload_nav.agents.ppo.train` (per-episode callback:
:class:`EpisodeInfo`; resumable checkpoints: :mod:`.checkpoint`), save the result with
:func:`save_policy` and load it on the robot with :func:`load_policy` (or the TorchScript export).
"""
# Exports are imported on first use (PEP 562): a node that runs a baseline policy imports
# offload_nav.agents.errors without loading torch (2.5 s idle, 17 s on a loaded core: the offload
# agent's respawn).
_EXPORTS = {
    "CheckpointError": ("checkpoint", "CheckpointError"), "load_checkpoint": ("checkpoint", "load_checkpoint"),
    "EpisodeInfo": ("common", "EpisodeInfo"),
    "DQNAgent": ("dqn", "DQNAgent"), "DQNConfig": ("dqn", "DQNConfig"), "train_dqn": ("dqn", "train"),
    "ConstantPolicy": ("policies", "ConstantPolicy"), "Policy": ("policies", "Policy"),
    "RandomPolicy": ("policies", "RandomPolicy"), "evaluate_policy": ("policies", "evaluate_policy"),
    "PolicyFileError": ("errors", "PolicyFileError"), "TorchPolicy": ("policy_io", "TorchPolicy"),
    "export_torchscript": ("policy_io", "export_torchscript"), "load_policy": ("policy_io", "load_policy"),
    "save_policy": ("policy_io", "save_policy"),
    "PPOAgent": ("ppo", "PPOAgent"), "PPOConfig": ("ppo", "PPOConfig"), "train_ppo": ("ppo", "train"),
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib
    module, attr = _EXPORTS[name]
    value = getattr(importlib.import_module(f"{__name__}.{module}"), attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
