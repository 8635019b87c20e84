"""Paired ratios over independent realisations: their mean, its t-interval, and the verdict it supports."""

from __future__ import annotations

import numpy as np


def interval(values, confidence: float) -> tuple[float, float, float]:
    """(mean, low, high): the mean and its two-sided t-interval over independent samples."""
    from scipy import stats  # lazy: scipy.stats costs ~0.5 s to import

    v = np.asarray(values, dtype=float)
    m = float(v.mean())
    if len(v) < 2 or np.all(v == v[0]):
        return m, m, m
    h = float(stats.t.ppf(0.5 + confidence / 2, len(v) - 1) * v.std(ddof=1) / np.sqrt(len(v)))
    return m, m - h, m + h


def call(lo: float, hi: float) -> str:
    """The verdict on a ratio's interval (below 1 = better than the reference)."""
    return "beats" if hi < 1.0 else "worse" if lo > 1.0 else "no difference"
