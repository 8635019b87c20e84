"""stratified_split, and that splitting before augment_to_count keeps originals on one side."""

import numpy as np
import pytest

from roadsense.io import InputError
from roadsense.vision.augment import AugmentRanges, augment_plan, augment_to_count
from roadsense.vision.split import stratified_split

LABELS = np.repeat([0, 1, 2, 3], [10, 7, 3, 2])


def test_disjoint_sorted_and_covering():
    train, val = stratified_split(LABELS, 0.25, seed=0)
    assert np.intersect1d(train, val).size == 0
    np.testing.assert_array_equal(np.union1d(train, val), np.arange(LABELS.size))
    assert np.all(np.diff(train) > 0) and np.all(np.diff(val) > 0)


def test_stratified_counts_with_at_least_one_each_side():
    _, val = stratified_split(LABELS, 0.3, seed=0)
    # round(0.3 * n) for n = 10, 7, 3, 2 -> 3, 2, 1, 1 (the last clamped to keep one in train)
    assert np.bincount(LABELS[val]).tolist() == [3, 2, 1, 1]
    _, val = stratified_split(LABELS, 0.9, seed=0)
    assert np.bincount(LABELS[val]).tolist() == [9, 6, 2, 1]
    _, val = stratified_split(LABELS, 0.01, seed=0)
    assert np.bincount(LABELS[val]).tolist() == [1, 1, 1, 1]


def test_deterministic_by_seed():
    a, b = stratified_split(LABELS, 0.3, seed=4), stratified_split(LABELS, 0.3, seed=4)
    np.testing.assert_array_equal(a[1], b[1])
    others = [stratified_split(LABELS, 0.3, seed=s)[1] for s in range(5, 10)]
    assert any(not np.array_equal(a[1], o) for o in others)


def test_bad_input():
    with pytest.raises(InputError, match="val_fraction"):
        stratified_split(LABELS, 1.0, seed=0)
    with pytest.raises(InputError, match="class 1 has 1 image"):
        stratified_split(np.array([0, 0, 1]), 0.5, seed=0)


def test_no_original_feeds_both_sides_after_augmentation():
    # Each original is a constant colour that encodes its index; with brightness off, rotation, crop,
    # shift (reflected borders) and flips keep an image constant, so every augmented sample names its origin.
    n = LABELS.size
    originals = np.repeat(np.arange(n, dtype=np.uint8) * 10, 16 * 16 * 3).reshape(n, 16, 16, 3)
    ranges = AugmentRanges(brightness=0.0, reference_size=16, shift_px=3)
    train, val = stratified_split(LABELS, 0.3, seed=1)

    def origins_of(idx, seed):
        stream = augment_to_count(originals[idx], LABELS[idx], per_class=12, seed=seed, ranges=ranges, progress=False)
        found = []
        for image, label in stream:
            assert np.all(image == image[0, 0, 0])
            found.append(image[0, 0, 0] // 10)
            assert LABELS[found[-1]] == label
        return np.array(found)

    from_train, from_val = origins_of(train, 2), origins_of(val, 3)
    assert len(from_train) == len(from_val) == 4 * 12
    assert set(from_train) <= set(train) and set(from_val) <= set(val)
    assert not set(from_train) & set(from_val)
    # augment_plan names the same origins (as indices into the subset it was given)
    plan_origins, _ = augment_plan(LABELS[train], 12, np.random.default_rng(2))
    np.testing.assert_array_equal(train[plan_origins], from_train)


def test_hold_out_carves_test_from_train_and_leaves_val_alone():
    from roadsense.vision.split import hold_out

    labels = np.repeat([0, 1, 2], [20, 12, 4])
    train, val = stratified_split(labels, 0.25, seed=3)
    tr, te = hold_out(labels, train, 0.1, seed=3)
    assert np.intersect1d(tr, te).size == 0 and np.intersect1d(te, val).size == 0
    np.testing.assert_array_equal(np.union1d(tr, te), train)
    assert np.bincount(labels[te]).tolist() == [2, 1, 1]          # round(0.1 * n), at least one
    assert np.array_equal(hold_out(labels, train, 0.1, seed=3)[1], te)
    tr0, te0 = hold_out(labels, train, 0.0, seed=3)
    assert np.array_equal(tr0, train) and te0.size == 0
    with pytest.raises(InputError, match="class 1 has 1 training original"):
        hold_out(np.array([0, 0, 0, 1, 1]), np.array([0, 1, 3]), 0.2, seed=0)
