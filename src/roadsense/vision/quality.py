"""Is the camera's frame like the photos it was trained on? Two gates, each fitted on clean photos only (no
corrupted frame sets either):
- `Gate`: image statistics a camera's ISP has at hand — brightness (mean grey), contrast (grey std), sharpness
  (mean |Laplacian|) and, where asked, anisotropy (log of the mean |vertical| over the mean |horizontal| Sobel
  gradient: a car's
  motion smears the road along the frame's vertical, a clean surface's texture has no such lean) — against their
  range on clean reference photos (the validation originals). It catches a dark, clipped or dead frame, and a frame
  smeared along the driving direction; the synthetic photos' contrast and sharpness vary so widely by road that fog
  stays inside the range.
- `FeatureGate`: the recogniser's own view — the Mahalanobis distance of the CNN's penultimate features to the
  nearest class mean under one shared covariance (Lee et al. 2018, "A simple unified framework for detecting
  out-of-distribution samples"), fitted on the training originals, against a quantile of the clean validation
  photos' distances. A frame far from every road the recogniser knows is one whose probabilities say nothing
  reliable, however confident they are (a corrupted camera is confidently wrong: the camera study's ECE)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..covariance import shrunk

STATS = ("brightness", "contrast", "sharpness", "anisotropy")
QUANTILES = (0.005, 0.995)
_EPS = 1e-4   # gradient energy of a flat frame: a dead sensor's anisotropy is 0, not nan


def _anisotropy(grey: np.ndarray) -> float:
    gy = np.abs(cv2.Sobel(grey, cv2.CV_32F, 0, 1)).mean()
    gx = np.abs(cv2.Sobel(grey, cv2.CV_32F, 1, 0)).mean()
    return float(np.log((gy + _EPS) / (gx + _EPS)))


_STAT = {"brightness": lambda g: g.mean(), "contrast": lambda g: g.std(),
         "sharpness": lambda g: np.abs(cv2.Laplacian(g, cv2.CV_32F)).mean(), "anisotropy": _anisotropy}


def stats(images: np.ndarray, names=STATS) -> np.ndarray:
    """(N, len(names)) statistics of uint8 RGB frames (N, H, W, 3), only those named: brightness, contrast,
    sharpness in [0, 1] units, anisotropy a log ratio (0: no lean)."""
    fns = [_STAT[k] for k in names]
    out = np.empty((len(images), len(fns)))
    for j, img in enumerate(images):
        grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0
        out[j] = [f(grey) for f in fns]
    return out


@dataclass(frozen=True)
class Gate:
    lo: np.ndarray
    hi: np.ndarray
    names: tuple[str, ...] = STATS

    @staticmethod
    def fit(reference: np.ndarray, margin: float, names=STATS) -> "Gate":
        """The reference frames' 0.5-99.5 % range of each statistic, widened by `margin` x that range each side."""
        q = np.quantile(stats(reference, names), QUANTILES, axis=0)
        width = q[1] - q[0]
        return Gate(q[0] - margin * width, q[1] + margin * width, tuple(names))

    def ok(self, images: np.ndarray) -> np.ndarray:
        s = stats(images, self.names)
        return np.all((s >= self.lo) & (s <= self.hi), axis=1)




@dataclass(frozen=True)
class FeatureGate:
    means: np.ndarray       # (K, D) class means of the training features
    whiten: np.ndarray      # (D, D): |whiten @ (f - mean)| is the Mahalanobis distance
    threshold: float

    @staticmethod
    def fit(train: np.ndarray, labels: np.ndarray, reference: np.ndarray, quantile: float) -> "FeatureGate":
        """Class means and the shared covariance of `train` features (N, D) by `labels`; the threshold is the
        `quantile` of the clean `reference` features' distances (photos the model was not trained on)."""
        classes = np.unique(labels)
        means = np.stack([train[labels == k].mean(axis=0) for k in classes]).astype(np.float64)
        centred = train - means[np.searchsorted(classes, labels)]
        cov = centred.T @ centred / max(len(centred) - len(classes), 1)
        cov = shrunk(cov)
        vals, vecs = np.linalg.eigh(cov)
        whiten = (vecs / np.sqrt(np.maximum(vals, 1e-12 * vals.max()))).T
        gate = FeatureGate(means, whiten, np.inf)
        return FeatureGate(means, whiten, float(np.quantile(gate.distance(reference), quantile)))

    def distance(self, features: np.ndarray) -> np.ndarray:
        """(N,) distance of each feature vector to its nearest class mean."""
        z = (features[:, None, :] - self.means[None]) @ self.whiten.T      # (N, K, D) whitened offsets
        return np.sqrt((z ** 2).sum(axis=2).min(axis=1))

    def ok(self, features: np.ndarray) -> np.ndarray:
        return self.distance(features) <= self.threshold
