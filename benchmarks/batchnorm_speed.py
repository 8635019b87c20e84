"""BatchNorm training pass per layer of the preset's CNN: torch's kernel against roadsense.vision.batchnorm's.

For each BatchNorm layer shape of the classifier at the preset (batch, channels, side; channels_last float32,
as the CNN trains), times forward + backward of torch's nn.BatchNorm2d and of the project's own narrow-channel
pass, alternated over `--rounds` rounds (the median of `--iterations` calls each), and prints the median
milliseconds of each with their ratio. This is where vision/batchnorm.py's own_pass_width comes from; the whole
training step's share of the matmul peak is benchmarks/roofline.py --paired.

    python benchmarks/batchnorm_speed.py                      # default preset's layers, plus 4-48 channels at 64 x 64
    python benchmarks/batchnorm_speed.py --preset tiny
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from torch import nn

from paper_speed import timed
from roadsense import config
from roadsense.vision.batchnorm import BatchNorm2d, own_pass_width
from roadsense.vision.vgg import BLOCKS, _scaled


def layer_shapes(cfg) -> list[tuple[int, int, int]]:
    """(batch, channels, side) of each BatchNorm layer of the preset's classifier, distinct, in order."""
    side, shapes = cfg.data.image_size, []
    for block in BLOCKS:
        for c in block:
            shape = (cfg.classifier.batch_size, _scaled(c, cfg.classifier.width), side)
            if shape not in shapes:
                shapes.append(shape)
        side //= 2
    return shapes


def step(bn: nn.Module, x: torch.Tensor, g: torch.Tensor):
    def run():
        bn(x).backward(g)
    return run


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", default="default")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--iterations", type=int, default=10)
    ap.add_argument("--threads", type=int, default=2, help="torch.set_num_threads")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cfg = config.load([f"preset={args.preset}"])
    shapes = layer_shapes(cfg)
    b, side = cfg.classifier.batch_size, cfg.data.image_size
    shapes += [(b, c, side) for c in (4, 8, 12, 16, 20, 24, 32, 48) if (b, c, side) not in shapes]
    print(f"{args.threads} threads; torch {torch.__version__}, CPU capability {torch.backends.cpu.get_cpu_capability()}; "
          "own pass on the widths vision/batchnorm.own_pass_width picks")
    print(f"{'batch x channels x side':>24} {'torch ms':>9} {'own ms':>8} {'torch/own':>9}  used")
    gen = torch.Generator().manual_seed(0)
    for b, c, s in shapes:
        x = torch.randn(b, c, s, s, generator=gen).to(memory_format=torch.channels_last).requires_grad_()
        g = torch.randn(x.shape, generator=gen).to(memory_format=torch.channels_last)
        own = BatchNorm2d(c)
        own._own_pass = lambda _x: True   # time the own pass at every width, not only where it is used
        runs = {"torch": step(nn.BatchNorm2d(c), x, g), "own": step(own, x, g)}
        ms = {k: [] for k in runs}
        for _ in range(args.rounds):
            for k, run in runs.items():
                ms[k].append(timed(run, args.iterations, 2, lambda: None)[0] * 1e3)
        t, o = float(np.median(ms["torch"])), float(np.median(ms["own"]))
        print(f"{f'{b} x {c} x {s}²':>24} {t:9.2f} {o:8.2f} {t / o:8.2f}x  {'own' if own_pass_width(c) else 'torch'}")


if __name__ == "__main__":
    start = time.perf_counter()
    main()
    print(f"wall {time.perf_counter() - start:.1f} s")
