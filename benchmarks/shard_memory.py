"""Time and peak memory of writing and streaming the augmented set as shards (not a test).

    python benchmarks/shard_memory.py --n 4000

Generates --n random 228x228x3 images on the fly, writes them with write_shards into a temp folder,
reads every batch of --batch-size once (shuffled), and prints wall time, images/s and peak RSS
(ru_maxrss: the process high-water mark, so the read figure includes the write stage).
The read runs straight after the write, so it mostly hits the page cache (a warm read).
"""

from __future__ import annotations

import argparse
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from roadsense.vision.shards import ShardDataset, write_shards

SHAPE = (228, 228, 3)


def random_samples(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    for i in range(n):
        yield rng.integers(0, 256, SHAPE, dtype=np.uint8), i % 4


def peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=40000)
    parser.add_argument("--shard-size", type=int, default=1024)
    parser.add_argument("--batch-size", type=int, default=128)
    parser.add_argument("--dir", default=None, help="where the temp folder goes (default: the system temp dir)")
    args = parser.parse_args()

    need = args.n * int(np.prod(SHAPE))
    free = shutil.disk_usage(args.dir or tempfile.gettempdir()).free
    if need * 1.1 > free:
        sys.exit(f"needs {need / 2**30:.1f} GiB of disk, only {free / 2**30:.1f} GiB free; lower --n")
    print(f"n={args.n} shard_size={args.shard_size} batch_size={args.batch_size} data={need / 2**30:.2f} GiB")
    print(f"start:  peak RSS {peak_rss_mib():7.0f} MiB")

    with tempfile.TemporaryDirectory(dir=args.dir) as tmp:
        out = Path(tmp) / "shards"
        start = time.perf_counter()
        write_shards(out, random_samples(args.n), args.n, SHAPE, args.shard_size, classes=list("abcd"))
        report("write (incl. generation)", args.n, time.perf_counter() - start)

        data = ShardDataset(out)
        start, seen = time.perf_counter(), 0
        for images, _ in data.batches(args.batch_size, shuffle=True, seed=0, epoch=0):
            seen += len(images)
        assert seen == args.n
        report("read", seen, time.perf_counter() - start)


def report(stage: str, n: int, seconds: float) -> None:
    print(f"{stage}: {seconds:7.2f} s, {n / seconds:8.0f} images/s, peak RSS {peak_rss_mib():7.0f} MiB")


if __name__ == "__main__":
    main()
