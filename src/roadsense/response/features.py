"""Windows of a drive's signals and their speed-normalised band powers.

Why band powers over speed: on an ISO 8608 road of waviness 2 the road's vertical *velocity* under the wheel is
white in time with a PSD of (2 pi n0)^2 Gd(n0) v, so every response power of the (near-linear) car is Gd(n0) x v
x a speed-free transfer function. log(power) - log(v) is therefore the road's roughness plus the car's response,
at any speed; log(v) is kept as a feature too, for what the road's band limit (2.83 cycles/m: 14 Hz at 5 m/s)
and the damper's nonlinearity add. The filters run causally over the whole signal, as in a car, and the first
`warmup_s` of a signal (the filters' start) gives no window.
"""

from __future__ import annotations

import numpy as np
from scipy import signal as sps

from ..covariance import shrunk

BAND_EDGES_HZ = (0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)   # octaves across the body (1.1 Hz) and wheel (11 Hz) modes
WARMUP_S = 1.0


def bands(fs: float) -> list[tuple[float, float]]:
    """The octave bands that fit under this sample rate's Nyquist frequency."""
    edges = [e for e in BAND_EDGES_HZ if e < 0.45 * fs]
    return list(zip(edges[:-1], edges[1:]))


def band_signals(x: np.ndarray, fs: float) -> np.ndarray:
    """Each channel of x (channels, samples) through each band's causal 2nd-order Butterworth band-pass, squared:
    shape (channels, bands, samples). The channel's first sample is taken as its rest value (a bias does not ring)."""
    out = []
    for lo, hi in bands(fs):
        sos = sps.butter(2, [lo, hi], btype="bandpass", fs=fs, output="sos")
        out.append(sps.sosfilt(sos, x - x[:, :1], axis=-1) ** 2)
    return np.stack(out, axis=1)


def window_starts(n_samples: int, fs: float, window_s: float, hop_s: float) -> np.ndarray:
    """Start indices of the windows after the warm-up (none if the signal is too short)."""
    w, hop, first = int(round(window_s * fs)), max(1, int(round(hop_s * fs))), int(round(WARMUP_S * fs))
    return np.arange(first, n_samples - w + 1, hop)


UNSEEN_FACTOR = 2.0   # a window is unlike training past this x the farthest training window's distance
UNSEEN_MARGIN = 1.0   # ... or with a band power past every training window's by this much in log (a factor e)


def typical(feats: np.ndarray, signals: list[str]) -> dict:
    """What training windows look like, for telling a window unlike all of them (`unseen`): the band powers' mean
    and covariance (covariance.shrunk, as the camera's feature gate), and the largest Mahalanobis
    distance of a training window from it, over all signals and with each signal left out. The band powers of one
    car move together with the road's roughness and speed; a signal in other units (mm, g) moves them apart, which
    the joint distance sees and a range per feature does not (a rough road's body acceleration in g reads as a
    smooth road's in m/s^2). A road rougher (or smoother) than every trained one moves them together, along the
    direction roughness spreads them most, and the distance misses it: so each band power's training range is kept
    too (16 x the roughest class read as it, unflagged, before). A damper current far from the trained ones mostly
    leaves neither (at the default preset a constant 2 A marks a quarter of the test windows:
    benchmarks/response_unseen.py): predict-response checks --current on its own."""
    x = feats[:, :-1]                                     # the speed has its own check
    cov = shrunk(np.atleast_2d(np.cov(x.T)))
    out = {"mean": x.mean(axis=0).tolist(), "cov": cov.tolist(), "signals": list(signals), "limit": {},
           "lo": x.min(axis=0).tolist(), "hi": x.max(axis=0).tolist()}
    for name in [None, *signals] if len(signals) > 1 else [None]:
        out["limit"][name or ""] = float(_distance(x, out, name).max())
    return out


def _distance(x: np.ndarray, t: dict, without: str | None) -> np.ndarray:
    """Mahalanobis distance of each row of x (band powers) from the training windows, leaving out one signal's."""
    per = x.shape[1] // len(t["signals"])
    keep = np.array([j for j in range(x.shape[1]) if without is None or t["signals"][j // per] != without])
    mu, cov = np.asarray(t["mean"])[keep], np.asarray(t["cov"])[np.ix_(keep, keep)]
    r = x[:, keep] - mu
    return np.sqrt(np.einsum("ij,ij->i", r, np.linalg.solve(cov, r.T).T))


def unseen(feats: np.ndarray, t: dict) -> tuple[np.ndarray, str | None, str | None]:
    """Windows unlike every training window: their distance past UNSEEN_FACTOR x the training windows' largest, or a
    band power past the training range by UNSEEN_MARGIN. Also what makes them so: the side ("above", "below") when
    two or more signals leave the range that way (the road, not a signal: all of them move with the roughness), else
    the one signal that leaves it, or without which they are near training windows again (None: no single one)."""
    x = feats[:, :-1]
    excess = np.maximum(x - np.asarray(t["hi"]), 0.0) - np.maximum(np.asarray(t["lo"]) - x, 0.0)
    beyond = (np.abs(excess) > UNSEEN_MARGIN).any(axis=1)
    far = (_distance(x, t, None) > UNSEEN_FACTOR * t["limit"][""]) | beyond
    if not far.any():
        return far, None, None
    per, names = x.shape[1] // len(t["signals"]), t["signals"]
    for side, sign in (("above", 1.0), ("below", -1.0)):
        out = {names[j // per] for j in np.flatnonzero((sign * excess[far] > UNSEEN_MARGIN).any(axis=0))}
        if len(out) >= 2:
            return far, None, side
        if len(out) == 1:
            return far, out.pop(), None
    ratio = {name: float(np.median(_distance(x[far], t, name))) / lim for name, lim in t["limit"].items() if name}
    odd = min(ratio, key=ratio.get) if ratio else None
    return far, (odd if odd and ratio[odd] <= UNSEEN_FACTOR else None), None


def window_features(power: np.ndarray, speed: np.ndarray, starts: np.ndarray, window: int) -> np.ndarray:
    """Per window: log mean band power - log speed for each channel x band, then log speed: (windows, features)."""
    csum = np.concatenate([np.zeros(power.shape[:-1] + (1,)), np.cumsum(power, axis=-1)], axis=-1)
    mean = (csum[..., starts + window] - csum[..., starts]) / window            # (channels, bands, windows)
    v = np.array([speed[s:s + window].mean() for s in starts])
    logv = np.log(np.maximum(v, 0.1))
    feats = np.log(mean.reshape(-1, len(starts)) + 1e-12) - logv
    return np.concatenate([feats.T, logv[:, None]], axis=1)


def windows_of(signals: np.ndarray, fs: float, window_s: float, hop_s: float, channels: list[int]):
    """One drive's (or measurement's) windows: (features, raw windows, starts). signals: (channels + speed, samples)."""
    x, speed = signals[channels].astype(np.float64), signals[-1].astype(np.float64)
    starts = window_starts(x.shape[1], fs, window_s, hop_s)
    w = int(round(window_s * fs))
    if not len(starts):
        return np.zeros((0, len(channels) * len(bands(fs)) + 1)), np.zeros((0, len(channels) + 1, w)), starts
    feats = window_features(band_signals(x, fs), speed, starts, w)
    raw = np.stack([signals[[*channels, -1], s:s + w] for s in starts]).astype(np.float32)
    return feats, raw, starts
