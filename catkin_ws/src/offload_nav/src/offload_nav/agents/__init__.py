"""Learning agents for the offloading decision: DQN / Double DQN, PPO, policy files.

They work with any gymnasium env with a 1-D Box observation and a Discrete action space, or with N
of them stepped together in their own processes (:func:`offload_nav.core.vector_env.make_vector_env`,
``train --envs N``). The one
policy interface is ``act(observation, info=None) -> action`` (:class:`offload_nav.core.policy.Policy`). Train with
:func:`offload_nav.agents.dqn.train` / :func:`offload_nav.agents.ppo.train` (per-episode callback:
:class:`EpisodeInfo`; resumable checkpoints: :mod:`.checkpoint`), save the result with
:func:`save_policy` and load it on the robot with :func:`load_policy` (or the TorchScript export).
"""
from offload_nav.agents.checkpoint import CheckpointError, load_checkpoint
from offload_nav.agents.common import EpisodeInfo
from offload_nav.agents.dqn import DQNAgent, DQNConfig
from offload_nav.agents.dqn import train as train_dqn
from offload_nav.agents.policies import ConstantPolicy, Policy, RandomPolicy, evaluate_policy
from offload_nav.agents.policy_io import PolicyFileError, TorchPolicy, export_torchscript, load_policy, save_policy
from offload_nav.agents.ppo import PPOAgent, PPOConfig
from offload_nav.agents.ppo import train as train_ppo

__all__ = ["CheckpointError", "ConstantPolicy", "DQNAgent", "DQNConfig", "EpisodeInfo", "PPOAgent",
           "PPOConfig", "Policy", "PolicyFileError", "RandomPolicy", "TorchPolicy", "evaluate_policy",
           "export_torchscript", "load_checkpoint", "load_policy", "save_policy", "train_dqn", "train_ppo"]
