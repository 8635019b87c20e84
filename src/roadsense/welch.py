"""Welch's one-sided PSD in numpy, equal to scipy.signal.welch's defaults (periodic Hann window, half-segment
overlap, mean removed per segment, density scaling, mean over segments). Not scipy.signal itself: scipy 1.17
parses ~800 docstrings when scipy.signal is imported (2.5 s on a 2-core machine), paid again by every stage
process that needs one PSD; tests/suspension/test_roads.py holds this equal to scipy's."""

from __future__ import annotations

import numpy as np


def welch(x, fs: float, nperseg: int) -> tuple[np.ndarray, np.ndarray]:
    """(frequencies, PSD) of `x` sampled at `fs`, from segments of `nperseg` samples (at most len(x))."""
    x = np.asarray(x, dtype=float)
    nperseg = min(int(nperseg), len(x))
    step = nperseg - nperseg // 2
    window = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(nperseg) / nperseg)
    starts = np.arange(0, len(x) - nperseg + 1, step)
    segments = x[starts[:, None] + np.arange(nperseg)]
    segments = (segments - segments.mean(axis=1, keepdims=True)) * window
    p = np.abs(np.fft.rfft(segments, axis=1)) ** 2 / (fs * np.sum(window**2))
    p[:, 1:nperseg // 2 + nperseg % 2] *= 2.0  # one-sided: every bin but DC and (even nperseg) Nyquist
    return np.fft.rfftfreq(nperseg, 1.0 / fs), p.mean(axis=0)
