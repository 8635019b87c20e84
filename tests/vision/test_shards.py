"""write_shards / ShardDataset: round trip, atomicity, and epoch coverage of streamed batches."""

import json
from pathlib import Path

import numpy as np
import pytest

from roadsense.io import InputError
from roadsense.vision.shards import ShardDataset, write_shards

SHAPE = (6, 5, 3)
N = 23


def _samples(n=N):
    """Image i holds i in every pixel, so a read-back image names its index."""
    for i in range(n):
        yield np.full(SHAPE, i, np.uint8), i % 3


@pytest.fixture
def shard_dir(tmp_path: Path) -> Path:
    out = tmp_path / "train"
    write_shards(out, _samples(), N, SHAPE, shard_size=5, classes=["a", "b", "c"])
    return out


def test_round_trip_and_layout(shard_dir):
    assert sorted(p.name for p in shard_dir.iterdir()) == [
        "index.json", "labels.npy", *(f"shard_{j:05d}.npy" for j in range(5))
    ]
    index = json.loads((shard_dir / "index.json").read_text())
    assert index["n"] == N and index["shard_size"] == 5 and index["image_shape"] == list(SHAPE)
    assert index["classes"] == ["a", "b", "c"] and [s["n"] for s in index["shards"]] == [5, 5, 5, 5, 3]
    data = ShardDataset(shard_dir)
    assert len(data) == N and data.classes == ["a", "b", "c"] and data.image_shape == SHAPE
    for (image, label), (expected, expected_label) in zip((data[i] for i in range(N)), _samples()):
        assert type(image) is np.ndarray and image.dtype == np.uint8
        np.testing.assert_array_equal(image, expected)
        assert label == expected_label
    assert data[-1][1] == (N - 1) % 3
    with pytest.raises(IndexError):
        data[N]


def test_atomic_when_the_iterator_fails(tmp_path):
    def failing():
        yield from _samples(12)
        raise RuntimeError("camera unplugged")

    with pytest.raises(RuntimeError):
        write_shards(tmp_path / "train", failing(), N, SHAPE, shard_size=5)
    assert list(tmp_path.iterdir()) == []


def test_wrong_count_or_shape_raises_and_writes_nothing(tmp_path):
    with pytest.raises(ValueError, match="ended after 22"):
        write_shards(tmp_path / "short", _samples(N - 1), N, SHAPE, shard_size=5)
    with pytest.raises(ValueError, match="more than n_total"):
        write_shards(tmp_path / "long", _samples(N + 1), N, SHAPE, shard_size=5)
    with pytest.raises(ValueError, match="sample 0"):
        write_shards(tmp_path / "shape", ((np.zeros((2, 2, 3), np.uint8), 0) for _ in range(3)), 3, SHAPE)
    assert list(tmp_path.iterdir()) == []


def test_overwrites_an_existing_folder(shard_dir):
    write_shards(shard_dir, _samples(4), 4, SHAPE, shard_size=5)
    assert len(ShardDataset(shard_dir)) == 4


def _epoch(data, **kwargs):
    batches = list(data.batches(4, **kwargs))
    images = np.concatenate([b for b, _ in batches])
    labels = np.concatenate([y for _, y in batches])
    return [len(y) for _, y in batches], images[:, 0, 0, 0].astype(int), labels


@pytest.mark.parametrize("shuffle", [False, True])
def test_batches_cover_every_index_once(shard_dir, shuffle):
    data = ShardDataset(shard_dir)
    sizes, seen, labels = _epoch(data, shuffle=shuffle, seed=1, epoch=0)
    assert sizes == [4] * 5 + [3]
    assert sorted(seen) == list(range(N))
    np.testing.assert_array_equal(labels, seen % 3)
    np.testing.assert_array_equal(seen, data.epoch_order(shuffle, seed=1, epoch=0))
    if not shuffle:
        assert seen.tolist() == list(range(N))


def test_shuffle_deterministic_by_seed_and_epoch(shard_dir):
    data = ShardDataset(shard_dir)
    first = _epoch(data, shuffle=True, seed=1, epoch=0)[1]
    assert first.tolist() == _epoch(data, shuffle=True, seed=1, epoch=0)[1].tolist()
    assert first.tolist() != _epoch(data, shuffle=True, seed=1, epoch=1)[1].tolist()
    assert first.tolist() != _epoch(data, shuffle=True, seed=2, epoch=0)[1].tolist()
    assert first.tolist() != list(range(N))


def test_shuffle_keeps_shards_together(shard_dir):
    order = ShardDataset(shard_dir).epoch_order(True, seed=3, epoch=0)
    shard_of = order // 5
    assert np.count_nonzero(np.diff(shard_of)) == 4  # each shard read in one run


def test_not_a_shard_folder(tmp_path):
    with pytest.raises(InputError, match="index.json"):
        ShardDataset(tmp_path)


def test_pickles_for_loader_workers(shard_dir):
    import pickle

    data = pickle.loads(pickle.dumps(ShardDataset(shard_dir)))
    np.testing.assert_array_equal(data[7][0], np.full(SHAPE, 7, np.uint8))
