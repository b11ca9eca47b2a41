"""The networks of MAPPO as its official implementation builds them (docs/model.md#learning).

Actor and critic alike: input LayerNorm, two ReLU layers of 128, one GRU layer of 128, a linear
head. Orthogonal initialisation: gain sqrt(2) for hidden layers, 0.01 for the policy head (a
near-uniform first policy), 1 for the value head; zero biases.
"""

from __future__ import annotations

import math

import torch
from torch import nn


def _orthogonal(layer: nn.Linear, gain: float) -> nn.Linear:
    nn.init.orthogonal_(layer.weight, gain)
    nn.init.zeros_(layer.bias)
    return layer


class RecurrentMLP(nn.Module):
    """LayerNorm -> Linear -> ReLU -> Linear -> ReLU -> GRU -> Linear."""

    def __init__(self, inputs: int, outputs: int, hidden: int = 128, head_gain: float = 1.0):
        super().__init__()
        self.inputs, self.outputs, self.hidden = inputs, outputs, hidden
        relu = math.sqrt(2.0)
        self.norm = nn.LayerNorm(inputs)
        self.mlp = nn.Sequential(_orthogonal(nn.Linear(inputs, hidden), relu), nn.ReLU(),
                                 _orthogonal(nn.Linear(hidden, hidden), relu), nn.ReLU())
        self.gru = nn.GRU(hidden, hidden, batch_first=True)
        for name, parameter in self.gru.named_parameters():
            if "weight" in name:
                nn.init.orthogonal_(parameter)
            else:
                nn.init.zeros_(parameter)
        self.head = _orthogonal(nn.Linear(hidden, outputs), head_gain)

    def forward(self, x: torch.Tensor, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """x: (B, T, inputs), h: (B, hidden) -> outputs (B, T, outputs), last hidden (B, hidden)."""
        z = self.mlp(self.norm(x))
        out, h = self.gru(z, h.unsqueeze(0).contiguous())
        return self.head(out), h.squeeze(0)

    def step(self, x: torch.Tensor, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """One step for a batch: x (B, inputs) -> (B, outputs), (B, hidden)."""
        out, h = self.forward(x.unsqueeze(1), h)
        return out.squeeze(1), h


def masked_logits(logits: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Forbidden actions get a logit so low that they are never sampled."""
    return logits.masked_fill(mask <= 0, -1e9)


class ValueNorm(nn.Module):
    """Running mean and variance of the value targets, debiased (MAPPO's ValueNorm).

    The critic predicts normalised values; targets are normalised before the loss and values
    denormalised before GAE. Its statistics are buffers, so they live in checkpoints.
    """

    def __init__(self, beta: float = 0.99999, epsilon: float = 1e-5):
        super().__init__()
        self.beta, self.epsilon = beta, epsilon
        self.register_buffer("mean", torch.zeros(()))
        self.register_buffer("mean_sq", torch.zeros(()))
        self.register_buffer("debias", torch.zeros(()))

    def _stats(self) -> tuple[torch.Tensor, torch.Tensor]:
        debias = self.debias.clamp(min=self.epsilon)
        mean, mean_sq = self.mean / debias, self.mean_sq / debias
        return mean, (mean_sq - mean ** 2).clamp(min=1e-2)

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        """Fold a batch of targets into the running statistics."""
        self.mean.mul_(self.beta).add_(x.mean() * (1 - self.beta))
        self.mean_sq.mul_(self.beta).add_((x ** 2).mean() * (1 - self.beta))
        self.debias.mul_(self.beta).add_(1 - self.beta)

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        """Targets to the critic's scale."""
        mean, var = self._stats()
        return (x - mean) / var.sqrt()

    def denormalize(self, x: torch.Tensor) -> torch.Tensor:
        """The critic's outputs back to returns."""
        mean, var = self._stats()
        return x * var.sqrt() + mean
