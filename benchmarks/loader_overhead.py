"""Input-pipeline cost at the default preset: a CNN training step on a pre-built in-memory batch vs
a step fed by the real loader (memory-mapped shards -> uint8 -> float tensor).

Needs the default preset's shards (run `snakemake -j2 decode` first). Prints ms per step for both
and the loader's share. Run: python benchmarks/loader_overhead.py [--steps 40]
"""

import argparse
import time

import torch

from roadsense import config, paths
from roadsense.vision.shards import ShardDataset
from roadsense.vision.torch_utils import setup, to_tensor
from roadsense.vision.train import build_classifier, classifier_optimiser, classifier_step


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=40)
    args = ap.parse_args()
    cfg = config.load()
    cc = cfg.classifier
    device = setup(cc.seed, cc.device)
    train = ShardDataset(paths.DEC_TRAIN if cc.input == "decoded" else paths.AUG_TRAIN)
    model = build_classifier(cc, len(train.classes), train.image_shape[0]).to(device)
    opt = classifier_optimiser(model, cc)

    def step(x, y):
        classifier_step(model, opt, x, y, cc.precision)

    xb, yb = next(train.batches(cc.batch_size, shuffle=True, seed=0, epoch=0))
    x_mem, y_mem = to_tensor(xb, device), torch.from_numpy(yb).to(device)
    for _ in range(5):
        step(x_mem, y_mem)  # warm-up
    t0 = time.perf_counter()
    for _ in range(args.steps):
        step(x_mem, y_mem)
    in_memory = (time.perf_counter() - t0) / args.steps
    t0 = time.perf_counter()
    n, epoch = 0, 0
    while n < args.steps:
        for xb, yb in train.batches(cc.batch_size, shuffle=True, seed=cc.seed, epoch=epoch):
            step(to_tensor(xb, device), torch.from_numpy(yb).to(device))
            n += 1
            if n == args.steps:
                break
        epoch += 1
    loader = (time.perf_counter() - t0) / args.steps
    print(f"batch {cc.batch_size} x {train.image_shape}, {torch.get_num_threads()} threads, device {device}")
    print(f"step on in-memory batch: {in_memory * 1e3:.1f} ms")
    print(f"step from the real loader: {loader * 1e3:.1f} ms")
    print(f"input pipeline share of a step: {max(0.0, loader - in_memory) / loader * 100:.1f} %")


if __name__ == "__main__":
    main()
