"""Adapting the trained CNN to a new camera or city without labels, through its BatchNorm layers.

AdaBN (Li et al. 2016): the BN layers' running statistics are re-estimated on the target photos, so each layer
normalises the target's features as it normalised the training images'; the weights stay as trained. TENT
(Wang et al. 2021): the BN affine parameters (scale, shift) also move, by minimising the entropy of the
predictions on the target photos, then the statistics are re-estimated once more as in AdaBN.

Both assume the photos are a mix of roads: BN statistics over one road only normalise that road's own look
away, and the CNN then reads it as something else (the guard in stages/predict.py refuses such a folder).
Deterministic: the photos are visited in a fixed order (TENT: a seeded shuffle), and the statistics are the
mean over the batches (momentum None), so the result does not depend on a momentum constant."""

from __future__ import annotations

from collections.abc import Callable, Iterable

import torch
from torch import nn


def _batchnorms(model: nn.Module) -> list[nn.modules.batchnorm._BatchNorm]:
    bns = [m for m in model.modules() if isinstance(m, nn.modules.batchnorm._BatchNorm)]
    if not bns:
        raise ValueError("the model has no BatchNorm layer to adapt")
    return bns


def _bn_train_only(model: nn.Module) -> list[nn.modules.batchnorm._BatchNorm]:
    """BN layers normalising with the batch's statistics, everything else (dropout) in eval mode."""
    model.eval()
    bns = _batchnorms(model)
    for m in bns:
        m.train()
    return bns


@torch.no_grad()
def adabn(model: nn.Module, batches: Callable[[], Iterable[torch.Tensor]], autocast) -> nn.Module:
    """Re-estimate every BN layer's running mean and variance on `batches()` (CNN inputs): the batches' statistics
    averaged with weights of their sizes (torch's momentum None weighs every batch alike: 100 photos at a batch of 64
    gave the last 36 half the weight); returns the model in eval mode. The momentum is restored afterwards, so the
    model saves and trains as before."""
    bns = _bn_train_only(model)
    momenta = [m.momentum for m in bns]
    for m in bns:
        m.reset_running_stats()
    seen = 0
    for x in batches():
        seen += len(x)
        for m in bns:              # a running mean weighted by batch size: a short last batch counts as its photos
            m.momentum = len(x) / seen
        with autocast():
            model(x)
    for m, mom in zip(bns, momenta):
        m.momentum = mom
    return model.eval()


def tent(model: nn.Module, batches: Callable[[], Iterable[torch.Tensor]], autocast, epochs: int, lr: float,
         log=print, final: Callable[[], Iterable[torch.Tensor]] | None = None) -> nn.Module:
    """Entropy minimisation on the BN affine parameters (Adam, `lr`), BN on batch statistics, `epochs` passes
    over `batches()`; then AdaBN on the adapted layers over `final()` (default: `batches()`). Returns the model
    in eval mode."""
    bns = _bn_train_only(model)
    for p in model.parameters():
        p.requires_grad_(False)
    affine = [p for m in bns for p in (m.weight, m.bias) if p is not None]
    for p in affine:
        p.requires_grad_(True)
    opt = torch.optim.Adam(affine, lr=lr)
    for epoch in range(epochs):
        total, n = 0.0, 0
        for x in batches():
            with autocast():
                logits = model(x)
            logp = torch.log_softmax(logits.float(), dim=1)
            entropy = -(logp.exp() * logp).sum(1).mean()
            opt.zero_grad(set_to_none=True)
            entropy.backward()
            opt.step()
            total, n = total + float(entropy.detach()) * len(x), n + len(x)
        log(f"tent: epoch {epoch + 1}/{epochs}, mean prediction entropy {total / max(n, 1):.4f} nats")
    for p in model.parameters():
        p.requires_grad_(True)
    return adabn(model, final or batches, autocast)
