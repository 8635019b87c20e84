"""VGG16 with batch norm, written from Sun & Cong (2021) Table 1.

13 3x3 convs (pad 1) in five blocks, each conv -> BatchNorm2d -> ReLU, a 2x2/2 max-pool after
each block, then FC 4096-4096-N. forward returns logits; softmax is applied in predict_proba.
"""

from __future__ import annotations

import torch
from torch import nn

from roadsense.vision.batchnorm import BatchNorm2d

# Table 1 conv channels per block at width 1.0.
BLOCKS: tuple[tuple[int, ...], ...] = ((64, 64), (128, 128), (256, 256, 256), (512, 512, 512), (512, 512, 512))
N_POOLS = len(BLOCKS)


def _scaled(c: int, width: float) -> int:
    return max(1, round(c * width))


def _pooled_size(input_size: int) -> int:
    """Spatial side after five floor-halving 2x2/2 pools (228 -> 114 -> 57 -> 28 -> 14 -> 7)."""
    s = input_size
    for _ in range(N_POOLS):
        s //= 2
    if s < 1:
        raise ValueError(f"input_size {input_size} too small for {N_POOLS} pools (need >= 32)")
    return s


class VGG16BN(nn.Module):
    def __init__(self, n_classes: int, input_size: int = 228, width: float = 1.0,
                 fc_width: int | None = None, dropout: float = 0.5):
        super().__init__()
        self.input_size = input_size
        layers: list[nn.Module] = []
        c_in = 3
        for block in BLOCKS:
            for c in block:
                c_out = _scaled(c, width)
                # Conv bias kept (as in the standard VGG16-BN) so the count matches the usual 14.7 M.
                layers += [nn.Conv2d(c_in, c_out, 3, padding=1), BatchNorm2d(c_out), nn.ReLU(inplace=True)]
                c_in = c_out
            layers.append(nn.MaxPool2d(2, 2))
        self.features = nn.Sequential(*layers)
        side = _pooled_size(input_size)
        fc = fc_width if fc_width is not None else _scaled(4096, width)
        # Dropout between the hidden FC layers: the usual VGG choice (p=0.5); the paper is silent.
        self.classifier = nn.Sequential(
            nn.Linear(c_in * side * side, fc), nn.ReLU(inplace=True), nn.Dropout(dropout),
            nn.Linear(fc, fc), nn.ReLU(inplace=True), nn.Dropout(dropout),
            nn.Linear(fc, n_classes),
        )
        self._init_weights()

    def _init_weights(self) -> None:
        # Standard VGG init: He for ReLU convs, unit BN, small-normal FCs; helps training from scratch.
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
                nn.init.zeros_(m.bias)
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)
            elif isinstance(m, nn.Linear):
                nn.init.normal_(m.weight, 0.0, 0.01)
                nn.init.zeros_(m.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 3, S, S) -> logits (B, n_classes)."""
        return self.classifier(torch.flatten(self.features(x), 1))

    @torch.no_grad()
    def predict_proba(self, x: torch.Tensor) -> torch.Tensor:
        """Softmax class probabilities, computed in eval mode (BN running stats, no dropout)."""
        was_training = self.training
        self.eval()
        try:
            return torch.softmax(self(x), dim=1)
        finally:
            self.train(was_training)


def count_parameters(model: nn.Module) -> dict:
    """Trainable parameter counts: total and split into conv / fc / bn (BN affine only, no buffers)."""
    counts = {"total": 0, "conv": 0, "fc": 0, "bn": 0}
    kinds = ((nn.Conv2d, "conv"), (nn.Linear, "fc"), (nn.BatchNorm2d, "bn"))
    for m in model.modules():
        kind = next((k for t, k in kinds if isinstance(m, t)), None)
        if kind:
            counts[kind] += sum(p.numel() for p in m.parameters(recurse=False))
    counts["total"] = sum(p.numel() for p in model.parameters())
    return counts


def layer_table(model: VGG16BN, input_size: int | None = None) -> list[dict]:
    """Table-1-style rows (conv / pool / fc) with kernel, out channels and output shape (C, H, W) or (N,).

    BN, ReLU and dropout are folded into the preceding layer as in the paper's table.
    Shapes are derived from each module's own kernel/stride/padding, not assumed.
    """
    size = input_size if input_size is not None else model.input_size
    c, s = 3, size
    rows: list[dict] = []
    block, idx = 1, 0
    for m in model.features:
        if isinstance(m, nn.Conv2d):
            idx += 1
            k, p, st = m.kernel_size[0], m.padding[0], m.stride[0]
            s = (s + 2 * p - k) // st + 1
            rows.append({"name": f"conv{block}-{idx}", "type": "conv",
                         "kernel": (k, k, m.in_channels), "out": m.out_channels,
                         "shape": (m.out_channels, s, s)})
            c = m.out_channels
        elif isinstance(m, nn.MaxPool2d):
            k, st = m.kernel_size, m.stride
            s = (s - k) // st + 1
            rows.append({"name": f"pool{block}", "type": "pool", "kernel": (k, k), "out": c, "shape": (c, s, s)})
            block, idx = block + 1, 0
    fcs = [m for m in model.classifier if isinstance(m, nn.Linear)]
    for i, m in enumerate(fcs, 1):
        rows.append({"name": f"fc{i}", "type": "fc", "kernel": None, "out": m.out_features,
                     "shape": (m.out_features,)})
    return rows
