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
    """interval() of a mean share (an accuracy over drives, photos, routes), clipped to [0, 1], which it cannot leave.
    Where every sample is 1 (or 0) the t-interval has no width, as if n samples made the share certain; a share in
    [0, 1] with mean p gives n ones with probability at most p^n, so the bound is the p where that is the
    two-sided tail: ((1 - confidence) / 2)^(1/n) (12 drives all right: 0.74)."""
    v = np.asarray(values, dtype=float)
    m, lo, hi = interval(v, confidence)
    if len(v) and (np.all(v == 1.0) or np.all(v == 0.0)):
        edge = ((1.0 - confidence) / 2.0) ** (1.0 / len(v))
        return (m, edge, 1.0) if m == 1.0 else (m, 0.0, 1.0 - edge)
    return m, max(lo, 0.0), min(hi, 1.0)


def call(lo: float, hi: float) -> str:
    """The verdict on a ratio's interval (below 1 = better than the reference)."""
    return "beats" if hi < 1.0 else "worse" if lo > 1.0 else "no difference"
