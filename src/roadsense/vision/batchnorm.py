"""BatchNorm2d whose training pass on a narrow channels_last CPU tensor avoids torch's slow kernel.

The CNN's activations are channels_last (to_tensor's layout, kept by the convs). On the CPU, torch's
channels_last batch-norm kernel is several times slower than its NCHW one when a layer's channels are not a
multiple of 16 (8, 12, 20, 24 measured), and the default preset's first block has 8 at 64 x 64: those two layers
took about a fifth of a training step (`python benchmarks/batchnorm_speed.py` prints both per layer shape). Here such a layer's
batch statistics and gradients are computed on the storage viewed as rows of the channel vector tiled to
64 lanes: plain column sums and multiply-adds, which vectorise whatever the channel count.

Numerically it is the two-pass form (mean first, then the variance of the centred values, and the centred
values saved for the backward), so it stays accurate where a channel's mean is large against its spread.
Everything else — eval mode, other dtypes (bf16 autocast), NCHW inputs, GPUs, 16 channels, 32 and more (where the
own pass's reductions are the slower) — is torch's own BatchNorm2d, and the state dict is the same, so checkpoints load either way."""

from __future__ import annotations

import torch
from torch import nn

# benchmarks/batchnorm_speed.py: torch's kernel is the faster at 16 channels and from 32 up, the own pass below 32
# on widths that are not a multiple of 16
OWN_BELOW, TORCH_FAST_MULTIPLE = 32, 16
LANES = 64        # row length of the reduction view: the channel vector tiled to fill wide vector registers


def own_pass_width(channels: int) -> bool:
    """Whether a layer of this many channels trains on the own pass (where it was measured the faster)."""
    return channels < OWN_BELOW and channels % TORCH_FAST_MULTIPLE != 0


def _rows(x: torch.Tensor) -> tuple[torch.Tensor, int]:
    """The storage of channels_last (N, C, H, W) as (rows, k*C), k copies of the channel vector per row; a view."""
    c = x.shape[1]
    k = max(1, LANES // c)
    while x.numel() % (k * c):
        k //= 2
    return x.permute(0, 2, 3, 1).reshape(-1, k * c), k


def _per_channel(column_sums: torch.Tensor, k: int) -> torch.Tensor:
    return column_sums.view(k, -1).sum(0)


class _TrainNorm(torch.autograd.Function):
    """Batch-statistics normalisation with affine weight/bias; returns (y, batch mean, biased batch variance)."""

    @staticmethod
    def forward(ctx, x, weight, bias, eps):
        n = x.numel() // x.shape[1]
        xr, k = _rows(x)
        mean = _per_channel(xr.sum(0), k) / n
        centred = torch.empty_like(x)
        cr = _rows(centred)[0]
        torch.sub(xr, mean.repeat(k), out=cr)
        var = _per_channel(torch.linalg.vecdot(cr, cr, dim=0), k) / n
        invstd = torch.rsqrt(var + eps)
        y = torch.empty_like(x)
        torch.addcmul(bias.repeat(k), cr, (invstd * weight).repeat(k), out=_rows(y)[0])
        ctx.save_for_backward(centred, weight, invstd)
        ctx.k = k
        ctx.mark_non_differentiable(mean, var)
        return y, mean, var

    @staticmethod
    def backward(ctx, dy, _dmean, _dvar):
        centred, weight, invstd = ctx.saved_tensors
        k, n = ctx.k, centred.numel() // centred.shape[1]
        cr = _rows(centred)[0]
        dyr = _rows(dy.contiguous(memory_format=torch.channels_last))[0]
        dbias = _per_channel(dyr.sum(0), k)
        dweight = _per_channel(torch.linalg.vecdot(dyr, cr, dim=0), k) * invstd         # sum of dy * x_hat
        # dx = weight * invstd * (dy - mean(dy) - x_hat * mean(dy * x_hat)), as dy * a + centred * b + c
        a = weight * invstd
        b = -a * invstd * dweight / n
        c = -a * dbias / n
        dx = torch.empty_like(centred)
        dxr = _rows(dx)[0]
        torch.addcmul(c.repeat(k), cr, b.repeat(k), out=dxr)
        dxr.addcmul_(dyr, a.repeat(k))
        return dx, dweight, dbias, None


class BatchNorm2d(nn.BatchNorm2d):
    """nn.BatchNorm2d with the narrow channels_last training pass above; the same parameters and buffers."""

    def _own_pass(self, x: torch.Tensor) -> bool:
        return (self.training and self.track_running_stats and self.affine and own_pass_width(self.num_features)
                and x.device.type == "cpu" and x.dtype == torch.float32 and x.dim() == 4
                and x.is_contiguous(memory_format=torch.channels_last) and not x.is_contiguous()
                and x.numel() > x.shape[1])   # one value per channel: torch's own error

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self._own_pass(x):
            return super().forward(x)
        self._check_input_dim(x)
        y, mean, var = _TrainNorm.apply(x, self.weight, self.bias, self.eps)
        with torch.no_grad():   # running statistics as torch updates them (unbiased variance; momentum None: mean)
            self.num_batches_tracked.add_(1)
            f = 1.0 / float(self.num_batches_tracked) if self.momentum is None else self.momentum
            n = x.numel() // x.shape[1]
            self.running_mean.lerp_(mean, f)
            self.running_var.lerp_(var * (n / max(n - 1, 1)), f)
        return y
