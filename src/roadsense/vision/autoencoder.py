"""Tied-weight dense autoencoder of Sun & Cong (2021), section 3.1.

    h = sigmoid(W x + p)        (encoder)
    r = sigmoid(W^T h + q)      (decoder, the SAME W)
    J = 1/m sum_i 1/2 ||r_i - x_i||^2 + lambda/2 ||W||_F^2
"""

from __future__ import annotations

import math

import torch
from torch import nn


class TiedAutoencoder(nn.Module):
    """One weight matrix W (n_hidden x n_input) plus biases p (hidden) and q (input)."""

    def __init__(self, n_input: int, n_hidden: int, init_seed: int | None = None):
        super().__init__()
        self.n_input, self.n_hidden = n_input, n_hidden
        self.W = nn.Parameter(torch.empty(n_hidden, n_input))
        self.p = nn.Parameter(torch.zeros(n_hidden))
        self.q = nn.Parameter(torch.zeros(n_input))
        # Glorot-uniform keeps sigmoid pre-activations near 0 (steep part) at the start;
        # a private generator makes init reproducible without touching the global RNG.
        gen = torch.Generator().manual_seed(init_seed) if init_seed is not None else None
        bound = math.sqrt(6.0 / (n_input + n_hidden))
        with torch.no_grad():
            self.W.copy_(torch.rand(n_hidden, n_input, generator=gen) * (2 * bound) - bound)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """(B, n) or (B, C, H, W) -> h (B, n_hidden)."""
        return torch.sigmoid(x.flatten(1) @ self.W.T + self.p)

    def decode(self, h: torch.Tensor) -> torch.Tensor:
        """h (B, n_hidden) -> r (B, n_input), using W^T (row-vector form: h @ W)."""
        return torch.sigmoid(h @ self.W + self.q)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Reconstruction with the same shape as the input."""
        return self.decode(self.encode(x)).reshape(x.shape)


def ae_loss(model: TiedAutoencoder, x: torch.Tensor, recon: torch.Tensor, weight_decay: float) -> torch.Tensor:
    """J: half squared error summed over features, averaged over the batch, + lambda/2 ||W||_F^2."""
    err = (recon.flatten(1) - x.flatten(1)).pow(2).sum(dim=1)
    return 0.5 * err.mean() + 0.5 * weight_decay * model.W.pow(2).sum()


def psnr(x: torch.Tensor, recon: torch.Tensor) -> float:
    """Peak signal-to-noise ratio in dB for images in [0, 1] (peak 1.0); inf for a perfect match."""
    mse = (recon.detach() - x.detach()).double().pow(2).mean().item()
    return math.inf if mse == 0 else -10.0 * math.log10(mse)
