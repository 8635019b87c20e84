"""Fixtures the vision tests share."""

import pytest

from roadsense.vision import synth
from roadsense.vision.shards import ShardDataset, write_shards


@pytest.fixture(scope="module")
def shards(tmp_path_factory):
    root = tmp_path_factory.mktemp("shards")
    out = {}
    for split, n, seed in (("train", 6, 1), ("val", 3, 2)):
        imgs, labels = synth.generate_set(list(synth.ROAD_TYPES), n, 32, seed)
        write_shards(root / split, zip(imgs, labels.tolist()), len(labels), (32, 32, 3), 10, list(synth.ROAD_TYPES))
        out[split] = ShardDataset(root / split)
    return out
