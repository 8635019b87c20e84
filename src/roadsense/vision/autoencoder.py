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

    @torch.no_grad()
    def init_pca_staircase(self, sample: torch.Tensor) -> int:
        """Start from principal directions of `sample` (m, n_input) in [0, 1]; return how many are coded.

        Why: from Glorot init, the tied sigmoid model learns little more than the mean image in a
        laptop budget (13.3 dB vs the mean's 14.7 dB on the default preset). It cannot code a
        direction of large variance with one unit: with tied weights the encoder gain a is also the
        decoder gain, and a unit round-trip needs a ~ 1/sigma'(decoder) ~ 4-5, which saturates the
        encoder beyond |z| ~ 0.5. So each principal direction v with coefficient spread s gets a
        staircase of units sigma(a (v.(x - mu) - c_j)), cuts c_j spaced dc across +-2 s; their summed
        decoder contributions a v sigma(..) rise linearly in z with slope sigma' a / dc. dc = 2 sqrt(s')
        and a = 2 / sqrt(s') (s' = mean sigma'(decoder) = mean mu (1 - mu)) make that slope 1 and the
        sigmoid transition (width ~ 4 / a) as wide as a step, so the stairs are smooth. Directions are
        taken largest-variance first until the hidden units are used up. Only the start point
        changes: the model, loss and training are the paper's.
        """
        xc = sample.flatten(1).float().clone()  # one float32 copy, centred in place (512 x 228^2 x 3: 320 MB)
        mu = xc.mean(0)
        xc -= mu
        # principal directions via the m x m Gram matrix: memory stays O(m n) at 228 px
        evals, u = torch.linalg.eigh((xc @ xc.T).double())
        order = torch.argsort(evals, descending=True)[: self.n_hidden]
        evals, u = evals[order], u[:, order]
        keep = evals > evals[0] * 1e-10
        std = (evals[keep] / max(len(xc) - 1, 1)).sqrt()
        dirs = (xc.T @ u[:, keep].float()) / evals[keep].sqrt().float()   # (n, k) unit columns
        del xc
        m = mu.clamp(1e-3, 1 - 1e-3)
        slope = (m * (1 - m)).mean()
        a, dc = (2.0 / slope.sqrt()).item(), (2.0 * slope.sqrt()).item()
        rows, cuts, used, k = [], [], 0, 0
        while used < self.n_hidden and k < dirs.shape[1]:
            n_units = min(self.n_hidden - used, max(1, int(round(4 * std[k].item() / dc))))
            c = torch.linspace(-2, 2, n_units + 2)[1:-1] * std[k] if n_units > 1 else torch.zeros(1)
            rows += [dirs[:, k]] * n_units
            cuts.append(c)
            used, k = used + n_units, k + 1
        v, c = torch.stack(rows), torch.cat(cuts)
        if used < self.n_hidden:  # fewer directions than units (tiny data): leave the rest at their init
            v = torch.cat([v, self.W[used:] / a])
            c = torch.cat([c, torch.zeros(self.n_hidden - used)])
        W = a * v
        p = -a * (v @ mu + c)
        h0 = torch.sigmoid(W @ mu + p)
        q = torch.logit(m) - h0 @ W                              # decoder returns mu at x = mu
        self.W.copy_(W), self.p.copy_(p), self.q.copy_(q)
        return k

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """(B, n) or (B, C, H, W) -> h (B, n_hidden)."""
        return torch.sigmoid(x.flatten(1) @ self.W.T + self.p)

    def decode(self, h: torch.Tensor) -> torch.Tensor:
        """h (B, n_hidden) -> r (B, n_input), using W^T (row-vector form: h @ W)."""
        return torch.sigmoid(h @ self.W + self.q)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Reconstruction with the same shape as the input."""
        return self.decode(self.encode(x)).reshape(x.shape)


def reconstruction_loss(x: torch.Tensor, recon: torch.Tensor) -> torch.Tensor:
    """J's data term: half squared error summed over features, averaged over the batch."""
    return 0.5 * (recon.flatten(1) - x.flatten(1)).pow(2).sum(dim=1).mean()


def decay_term(model: TiedAutoencoder, weight_decay: float) -> torch.Tensor:
    """J's lambda/2 ||W||_F^2, as a dot product (no W-sized temporary)."""
    w = model.W.reshape(-1)
    return 0.5 * weight_decay * torch.dot(w, w)


def ae_loss(model: TiedAutoencoder, x: torch.Tensor, recon: torch.Tensor, weight_decay: float) -> torch.Tensor:
    """J: half squared error summed over features, averaged over the batch, + lambda/2 ||W||_F^2."""
    return reconstruction_loss(x, recon) + decay_term(model, weight_decay)


def psnr(x: torch.Tensor, recon: torch.Tensor) -> float:
    """Peak signal-to-noise ratio in dB for images in [0, 1] (peak 1.0); inf for a perfect match."""
    mse = (recon.detach() - x.detach()).double().pow(2).mean().item()
    return math.inf if mse == 0 else -10.0 * math.log10(mse)
