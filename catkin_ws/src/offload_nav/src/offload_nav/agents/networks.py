"""The networks: plain ReLU MLPs (a Q-network for DQN, an actor and a critic for PPO).

Every network is an ``nn.Sequential`` of ``Linear, ReLU, ..., Linear`` (state-dict keys ``0.weight``,
``0.bias``, ``2.weight``, ...), so a policy file only needs the layer widths to rebuild it.
"""
from __future__ import annotations

from typing import Sequence

import torch
from torch import nn


def mlp(in_size: int, hidden: Sequence[int], out_size: int) -> nn.Sequential:
    """``in_size -> hidden[0] -> ReLU -> ... -> hidden[-1] -> ReLU -> out_size`` (linear output)."""
    layers: list[nn.Module] = []
    width = in_size
    for h in hidden:
        layers += [nn.Linear(width, int(h)), nn.ReLU()]
        width = int(h)
    layers.append(nn.Linear(width, out_size))
    return nn.Sequential(*layers)


class QNetwork(nn.Module):
    """Q(s, .): one output per action."""

    def __init__(self, obs_size: int, n_actions: int, hidden: Sequence[int] = (64, 64)):
        super().__init__()
        self.obs_size, self.n_actions, self.hidden = obs_size, n_actions, tuple(int(h) for h in hidden)
        self.net = mlp(obs_size, self.hidden, n_actions)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)


class Actor(nn.Module):
    """The policy pi(.|s) as action logits."""

    def __init__(self, obs_size: int, n_actions: int, hidden: Sequence[int] = (64, 32)):
        super().__init__()
        self.obs_size, self.n_actions, self.hidden = obs_size, n_actions, tuple(int(h) for h in hidden)
        self.net = mlp(obs_size, self.hidden, n_actions)
        with torch.no_grad():  # small last layer: a near-uniform initial policy (as in SB3 / CleanRL PPO)
            self.net[-1].weight.mul_(0.01)
            self.net[-1].bias.zero_()

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)


class Critic(nn.Module):
    """The state value V(s) (a scalar per observation)."""

    def __init__(self, obs_size: int, hidden: Sequence[int] = (64, 32)):
        super().__init__()
        self.obs_size, self.hidden = obs_size, tuple(int(h) for h in hidden)
        self.net = mlp(obs_size, self.hidden, 1)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs).squeeze(-1)
