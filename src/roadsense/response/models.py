"""The two response recognisers, their calibration and its measure.

- `linear`: multinomial logistic regression on the speed-normalised band powers (features.py), L2-regularised,
  fitted by L-BFGS to convergence (deterministic, no learning-rate choice).
- `cnn`: a small 1-D CNN on the raw windows (each channel scaled by sqrt(speed), see features.py): three dilated
  convolutions, then the log of each filter's mean power over the window (a learned filter bank), with log speed,
  into a linear layer; Adam.

Both output logits, calibrated by temperature scaling (roadsense.calibration).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn


class Linear(nn.Module):
    def __init__(self, n_features: int, n_classes: int, mean: np.ndarray, std: np.ndarray):
        super().__init__()
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32))
        self.register_buffer("std", torch.as_tensor(std, dtype=torch.float32))
        self.fc = nn.Linear(n_features, n_classes)

    def forward(self, feats: torch.Tensor) -> torch.Tensor:
        return self.fc((feats - self.mean) / self.std)


class Cnn1d(nn.Module):
    def __init__(self, n_channels: int, n_classes: int, scale: np.ndarray, width: int = 16):
        super().__init__()
        self.register_buffer("scale", torch.as_tensor(scale, dtype=torch.float32))
        layers, c = [], n_channels
        for dilation in (1, 2, 4):
            layers += [nn.Conv1d(c, width, 9, dilation=dilation, padding=4 * dilation), nn.ReLU()]
            c = width
        self.conv = nn.Sequential(*layers[:-1])
        self.fc = nn.Linear(width + 1, n_classes)

    def forward(self, raw: torch.Tensor) -> torch.Tensor:
        """raw: (windows, channels + speed, samples)."""
        v = raw[:, -1].mean(dim=1).clamp_min(0.1)
        x = raw[:, :-1] - raw[:, :-1].mean(dim=2, keepdim=True)
        x = x / (self.scale[None, :, None] * v.sqrt()[:, None, None])
        power = self.conv(x).pow(2).mean(dim=2)
        return self.fc(torch.cat([torch.log(power + 1e-6), torch.log(v)[:, None]], dim=1))


def fit_linear(x: np.ndarray, y: np.ndarray, n_classes: int, l2: float, seed: int) -> Linear:
    torch.manual_seed(seed)
    model = Linear(x.shape[1], n_classes, x.mean(0), x.std(0) + 1e-9)
    xt, yt = torch.as_tensor(x, dtype=torch.float32), torch.as_tensor(y)
    opt = torch.optim.LBFGS(model.parameters(), max_iter=500, tolerance_grad=1e-7, line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        loss = nn.functional.cross_entropy(model(xt), yt) + l2 * model.fc.weight.pow(2).sum()
        loss.backward()
        return loss

    opt.step(closure)
    return model


def fit_cnn(raw: np.ndarray, y: np.ndarray, n_classes: int, epochs: int, batch_size: int, lr: float, seed: int,
            progress=None) -> Cnn1d:
    torch.manual_seed(seed)
    v = np.maximum(raw[:, -1].mean(axis=1), 0.1)
    centred = raw[:, :-1] - raw[:, :-1].mean(axis=2, keepdims=True)
    scale = np.sqrt((centred ** 2).mean(axis=(0, 2)) / v.mean()) + 1e-9
    model = Cnn1d(raw.shape[1] - 1, n_classes, scale)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    xt, yt = torch.as_tensor(raw), torch.as_tensor(y)
    gen = torch.Generator().manual_seed(seed)
    for _ in range(epochs):
        model.train()
        for idx in torch.randperm(len(yt), generator=gen).split(batch_size):
            opt.zero_grad()
            nn.functional.cross_entropy(model(xt[idx]), yt[idx]).backward()
            opt.step()
        if progress:
            progress()
    return model.eval()


@torch.no_grad()
def logits(model: nn.Module, inputs: np.ndarray, batch: int = 4096) -> np.ndarray:
    model.eval()
    t = torch.as_tensor(inputs, dtype=torch.float32)
    return torch.cat([model(t[i:i + batch]) for i in range(0, len(t), batch)]).numpy() if len(t) else np.zeros((0, 0))


def from_checkpoint(ckpt: dict) -> nn.Module:
    """The recogniser the `response` stage saved (stages/response.py writes the dict)."""
    n = len(ckpt["classes"])
    if ckpt["kind"] == "linear":
        model = Linear(ckpt["n_features"], n, np.zeros(ckpt["n_features"]), np.ones(ckpt["n_features"]))
    else:
        model = Cnn1d(ckpt["n_channels"], n, np.ones(ckpt["n_channels"]))
    model.load_state_dict(ckpt["state_dict"])
    return model.eval()
