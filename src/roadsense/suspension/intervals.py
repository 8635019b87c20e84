"""Paired ratios over independent realisations: their mean, its t-interval, and the verdict it supports."""

from __future__ import annotations

import numpy as np


def interval(values, confidence: float) -> tuple[float, float, float]:
    """(mean, low, high): the mean and its two-sided t-interval over independent samples."""
    from scipy.special import stdtrit  # scipy.stats.t.ppf's own kernel: importing scipy.stats costs 2 s, this 0.6 s

    v = np.asarray(values, dtype=float)
    m = float(v.mean())
    if len(v) < 2 or np.all(v == v[0]):
        return m, m, m
    h = float(stdtrit(len(v) - 1, 0.5 + confidence / 2) * v.std(ddof=1) / np.sqrt(len(v)))
    return m, m - h, m + h


def share_interval(values, confidence: float) -> tuple[float, float, float]:
    """(mean, low, high) of a mean share (an accuracy over photos, drives, routes), inside [0, 1].
    Samples that are each 0 or 1 (right or wrong per photo) are a binomial count: the exact Clopper-Pearson
    interval. The t-interval's normal approximation covers too little near 0 and 1 (0.93 at n = 240, p = 0.97 in a
    simulation of tests/suspension/test_verdict.py, against 0.96 for this one; one
    error gave a higher lower bound than none) and has no width where every sample is 1 (12 drives all right:
    [0.74, 1] here). Shares strictly between (an accuracy per drive): interval(), clipped to [0, 1]."""
    from scipy.special import betaincinv

    v = np.asarray(values, dtype=float)
    n, tail = len(v), (1.0 - confidence) / 2.0
    if n and np.all((v == 0.0) | (v == 1.0)):
        k, m = int(v.sum()), float(v.mean())
        return (m, float(betaincinv(k, n - k + 1, tail)) if k else 0.0,
                float(betaincinv(k + 1, n - k, 1.0 - tail)) if k < n else 1.0)
    m, lo, hi = interval(v, confidence)
    return m, max(lo, 0.0), min(hi, 1.0)


def call(lo: float, hi: float) -> str:
    """The verdict on a ratio's interval (below 1 = better than the reference)."""
    return "beats" if hi < 1.0 else "worse" if lo > 1.0 else "no difference"
