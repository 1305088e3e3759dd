"""Learning agents for the offloading decision: DQN / Double DQN, PPO, policy files.

They work with any gymnasium env with a 1-D Box observation and a Discrete action space. The one
policy interface is ``act(observation) -> action`` (:class:`Policy`). Train with
:func:`offload_nav.agents.dqn.train` / :func:`offload_nav.agents.ppo.train` (per-episode callback:
:class:`EpisodeInfo`; resumable checkpoints: :mod:`.checkpoint`), save the result with
:func:`save_policy` and load it on the robot with :func:`load_policy` (or the TorchScript export).
"""
from .checkpoint import CheckpointError, load_checkpoint
from .common import EpisodeInfo
from .dqn import DQNAgent, DQNConfig
from .dqn import train as train_dqn
from .policies import ConstantPolicy, Policy, RandomPolicy, evaluate_policy
from .policy_io import PolicyFileError, TorchPolicy, export_torchscript, load_policy, save_policy
from .ppo import PPOAgent, PPOConfig
from .ppo import train as train_ppo

__all__ = ["CheckpointError", "ConstantPolicy", "DQNAgent", "DQNConfig", "EpisodeInfo", "PPOAgent",
           "PPOConfig", "Policy", "PolicyFileError", "RandomPolicy", "TorchPolicy", "evaluate_policy",
           "export_torchscript", "load_checkpoint", "load_policy", "save_policy", "train_dqn", "train_ppo"]
