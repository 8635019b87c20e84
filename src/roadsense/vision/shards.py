"""The augmented set as memory-mapped .npy shards, so writing and training stream it in bounded memory.

At the paper's size (40 000 x 228 x 228 x 3 uint8, about 6.2 GB) the set cannot sit in RAM under the
4 GB budget. Each stage maps at most one (writing) or two (reading a batch that straddles shards)
shards at a time, and unmaps them as soon as it moves on.
"""

from __future__ import annotations

import operator
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np

from roadsense.io import InputError, atomic_path, read_json, write_json


def write_shards(
    out_dir: Path,
    samples: Iterable[tuple[np.ndarray, int]],
    n_total: int,
    image_shape: tuple[int, int, int],
    shard_size: int = 1024,
    classes: list[str] | None = None,
) -> None:
    """Write out_dir/shard_00000.npy... (uint8 (n, H, W, 3)), labels.npy (int64) and index.json.

    The folder appears only once complete (a failure leaves neither it nor a temp folder). Raises
    ValueError if `samples` yields other than `n_total` items or an image of another shape or dtype.
    """
    if n_total < 1 or shard_size < 1:
        raise ValueError(f"n_total and shard_size must be positive, got {n_total} and {shard_size}")
    image_shape = tuple(int(s) for s in image_shape)
    samples = iter(samples)
    labels = np.empty(n_total, np.int64)
    shards = []
    with atomic_path(out_dir) as tmp:
        tmp.mkdir()
        for start in range(0, n_total, shard_size):
            n = min(shard_size, n_total - start)
            name = f"shard_{len(shards):05d}.npy"
            _write_shard(tmp / name, samples, labels[start : start + n], image_shape, start, n_total)
            shards.append({"file": name, "n": n})
        if next(samples, None) is not None:
            raise ValueError(f"samples yielded more than n_total={n_total} items")
        if classes is not None and not np.all((labels >= 0) & (labels < len(classes))):
            raise ValueError(f"labels outside 0..{len(classes) - 1} for classes {classes}")
        np.save(tmp / "labels.npy", labels)
        index = {"n": n_total, "shard_size": shard_size, "image_shape": list(image_shape), "classes": classes}
        write_json(tmp / "index.json", {**index, "shards": shards})


def _write_shard(
    path: Path,
    samples: Iterator[tuple[np.ndarray, int]],
    labels: np.ndarray,
    image_shape: tuple[int, ...],
    start: int,
    n_total: int,
) -> None:
    """Fill one shard (and its slice of `labels`) from `samples`; returning unmaps it."""
    shard = np.lib.format.open_memmap(path, mode="w+", dtype=np.uint8, shape=(len(labels), *image_shape))
    for i in range(len(labels)):
        sample = next(samples, None)
        if sample is None:
            raise ValueError(f"samples ended after {start + i} items, expected n_total={n_total}")
        image, label = sample
        if image.shape != image_shape or image.dtype != np.uint8:
            raise ValueError(f"sample {start + i}: {image.dtype} {image.shape}, expected uint8 {image_shape}")
        shard[i] = image
        labels[i] = label
    shard.flush()


class ShardDataset:
    """Random access and streamed batches over a folder written by write_shards; free of torch.

    Memmaps are opened lazily and dropped as soon as no batch needs them, and the object pickles
    as paths plus labels, so data-loader workers can each hold one.
    """

    def __init__(self, root: str | Path):
        self.root = Path(root)
        if not (self.root / "index.json").is_file():
            raise InputError(f"{self.root}: expected a shard folder with index.json (see write_shards)")
        index = read_json(self.root / "index.json")
        self.classes: list[str] | None = index["classes"]
        self.image_shape = tuple(index["image_shape"])
        self.labels = np.load(self.root / "labels.npy")
        self._files = [shard["file"] for shard in index["shards"]]
        self._starts = np.cumsum([0] + [shard["n"] for shard in index["shards"]])
        if not self._starts[-1] == len(self.labels) == index["n"]:
            raise InputError(f"{self.root}: index.json, labels.npy and shards disagree on the sample count")

    def __len__(self) -> int:
        return len(self.labels)

    def __getitem__(self, i: int) -> tuple[np.ndarray, int]:
        i = operator.index(i)
        if i < 0:
            i += len(self)
        if not 0 <= i < len(self):
            raise IndexError(f"index {i} out of range for {len(self)} samples")
        j = int(np.searchsorted(self._starts, i, side="right")) - 1
        return np.array(self._map(j)[i - self._starts[j]]), int(self.labels[i])

    def epoch_order(self, shuffle: bool, seed: int = 0, epoch: int = 0) -> np.ndarray:
        """Sample indices in the order batches() yields them: in storage order, or, with shuffle, shards
        in a random order and samples shuffled within each shard, deterministic by (seed, epoch)."""
        if not shuffle:
            return np.arange(len(self))
        rng = np.random.default_rng([seed, epoch])
        sizes = np.diff(self._starts)
        return np.concatenate([self._starts[j] + rng.permutation(sizes[j]) for j in rng.permutation(len(sizes))])

    def batches(
        self, batch_size: int, shuffle: bool, seed: int = 0, epoch: int = 0
    ) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """(uint8 (B, H, W, 3), int64 (B,)) batches covering every sample once; only the last may be short.

        Since epoch_order keeps each shard's samples together, a batch reads from one shard or two
        neighbours (when batch_size <= shard_size), and only those stay mapped.
        """
        order = self.epoch_order(shuffle, seed, epoch)
        mapped: dict[int, np.ndarray] = {}
        for begin in range(0, len(order), batch_size):
            idx = order[begin : begin + batch_size]
            shard_of = np.searchsorted(self._starts, idx, side="right") - 1
            needed = np.unique(shard_of)
            mapped = {j: mapped[j] if j in mapped else self._map(j) for j in needed}  # drops the rest
            batch = np.empty((len(idx), *self.image_shape), np.uint8)
            for j in needed:
                rows = shard_of == j
                batch[rows] = mapped[j][idx[rows] - self._starts[j]]
            yield batch, self.labels[idx]

    def _map(self, j: int) -> np.ndarray:
        return np.load(self.root / self._files[j], mmap_mode="r")
