"""Train/val/test split of the original images, done before augmentation.

The paper augments first and splits after, so augmented copies of one original land on both sides
and validation accuracy is inflated; splitting the originals first keeps the sides independent.
"""

from __future__ import annotations

import numpy as np

from roadsense.io import InputError


def stratified_split(labels: np.ndarray, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Train and val index arrays into the originals (disjoint, sorted, together covering every index).

    Per class, round(val_fraction * n) images go to val, clamped so that val and train each get at
    least one. Seeded with np.random.default_rng(seed).
    """
    labels = np.asarray(labels)
    if not 0.0 < val_fraction < 1.0:
        raise InputError(f"val_fraction must be between 0 and 1 (exclusive), got {val_fraction}")
    if labels.size == 0:
        raise InputError("no images to split")
    rng = np.random.default_rng(seed)
    val = []
    for label in np.unique(labels):
        members = np.flatnonzero(labels == label)
        if members.size < 2:
            raise InputError(f"class {label} has {members.size} image(s); a train/val split needs at least 2")
        n_val = min(max(round(val_fraction * members.size), 1), members.size - 1)
        val.append(rng.choice(members, n_val, replace=False))
    val_idx = np.sort(np.concatenate(val))
    return np.setdiff1d(np.arange(labels.size), val_idx), val_idx


def hold_out(labels: np.ndarray, train_idx: np.ndarray, fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Carve a test set out of the train originals: (train, test), disjoint and sorted.

    Per class, round(fraction * class size) originals (at least one when fraction > 0, at most all but one
    of the class's train originals). Its own generator (seed, 1), so the validation side and, with
    fraction 0, the train side are exactly stratified_split's."""
    labels, train_idx = np.asarray(labels), np.asarray(train_idx)
    if fraction == 0:
        return train_idx, np.array([], dtype=int)
    rng = np.random.default_rng([seed, 1])
    test = []
    for label in np.unique(labels):
        members = train_idx[labels[train_idx] == label]
        if members.size < 2:
            raise InputError(f"class {label} has {members.size} training original(s) after the validation split; "
                             "a test split (data.test_fraction > 0) needs at least 2")
        n_test = min(max(round(fraction * np.sum(labels == label)), 1), members.size - 1)
        test.append(rng.choice(members, n_test, replace=False))
    test_idx = np.sort(np.concatenate(test))
    return np.setdiff1d(train_idx, test_idx), test_idx
