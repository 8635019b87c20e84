"""Is the camera's frame like the photos it was trained on? Three image statistics a camera's ISP has at hand —
brightness (mean grey), contrast (grey std) and sharpness (mean |Laplacian|) — against their range on clean
reference photos (the validation originals): a frame outside that range, widened by a margin, is one the
recogniser's probabilities say nothing reliable about (dark, fogged, blurred, clipped, dead). The range comes from
clean photos only: no corrupted frame sets it."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

STATS = ("brightness", "contrast", "sharpness")
QUANTILES = (0.005, 0.995)


def stats(images: np.ndarray) -> np.ndarray:
    """(N, 3): brightness, contrast, sharpness of uint8 RGB frames (N, H, W, 3), each in [0, 1] units."""
    out = np.empty((len(images), len(STATS)))
    for j, img in enumerate(images):
        grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0
        out[j] = grey.mean(), grey.std(), np.abs(cv2.Laplacian(grey, cv2.CV_32F)).mean()
    return out


@dataclass(frozen=True)
class Gate:
    lo: np.ndarray
    hi: np.ndarray

    @staticmethod
    def fit(reference: np.ndarray, margin: float) -> "Gate":
        """The reference frames' 0.5-99.5 % range of each statistic, widened by `margin` x that range each side."""
        q = np.quantile(stats(reference), QUANTILES, axis=0)
        width = q[1] - q[0]
        return Gate(q[0] - margin * width, q[1] + margin * width)

    def ok(self, images: np.ndarray) -> np.ndarray:
        s = stats(images)
        return np.all((s >= self.lo) & (s <= self.hi), axis=1)
