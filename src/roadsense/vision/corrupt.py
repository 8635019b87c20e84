"""How a car's camera fails: darkness, fog, motion blur, lens dirt, overexposure and a blacked-out sensor, each at
severity 1-5 (in the spirit of Hendrycks & Dietterich's ImageNet-C, with parameters for a road camera). Applied to
uint8 RGB frames (N, H, W, 3); deterministic for a seed. Lengths scale with the frame, so a severity means the
same at 64 px as at 228 px.
"""

from __future__ import annotations

import cv2
import numpy as np

CORRUPTIONS = ("dark", "fog", "motion_blur", "dirt", "overexposure", "blackout")
SEVERITIES = (1, 2, 3, 4, 5)

_DARK_GAIN = (0.5, 0.35, 0.22, 0.12, 0.06)      # light left (night, a tunnel); the sensor's noise stays
_DARK_NOISE = (0.01, 0.015, 0.02, 0.03, 0.04)   # read noise, in full scale
_FOG = (0.25, 0.4, 0.55, 0.7, 0.85)             # share of the frame's light that is haze
_BLUR = (0.04, 0.08, 0.14, 0.2, 0.3)            # blur length along the driving direction, in frame heights
_DIRT = (0.1, 0.2, 0.3, 0.45, 0.6)              # share of the frame under dirt
_OVER = (1.6, 2.2, 3.0, 4.0, 6.0)               # exposure gain (highlights clip)
_BLACK = (0.2, 0.4, 0.6, 0.8, 1.0)              # share of the sensor's rows dead (from the top)


def _smooth_field(rng: np.random.Generator, h: int, w: int, scale: int) -> np.ndarray:
    """A smooth random field in [0, 1]: coarse noise upsampled (fog's density, dirt's blobs)."""
    coarse = rng.random((scale, scale)).astype(np.float32)
    field = cv2.resize(coarse, (w, h), interpolation=cv2.INTER_CUBIC)
    lo, hi = field.min(), field.max()
    return (field - lo) / max(hi - lo, 1e-6)


def corrupt(images: np.ndarray, kind: str, severity: int, seed: int) -> np.ndarray:
    """The frames under one corruption at one severity (uint8, same shape)."""
    if kind not in CORRUPTIONS:
        raise ValueError(f"corruption '{kind}' is not one of {list(CORRUPTIONS)}")
    if severity not in SEVERITIES:
        raise ValueError(f"severity {severity} is not one of {list(SEVERITIES)}")
    s = severity - 1
    rng = np.random.default_rng([seed, CORRUPTIONS.index(kind), severity])
    x = images.astype(np.float32) / 255.0
    n, h, w, _ = x.shape
    if kind == "dark":
        x = x * _DARK_GAIN[s] + rng.normal(0.0, _DARK_NOISE[s], x.shape).astype(np.float32)
    elif kind == "fog":
        density = np.stack([_smooth_field(rng, h, w, 4) for _ in range(n)])[..., None]
        a = _FOG[s] * (0.7 + 0.3 * density)
        x = x * (1 - a) + 0.8 * a
    elif kind == "motion_blur":
        k = max(3 + 2 * s, int(round(_BLUR[s] * h)) | 1)   # odd, and longer at each severity at any image size
        kernel = np.full((k, 1), 1.0 / k, np.float32)     # vertical: the road moves down the frame
        x = np.stack([cv2.filter2D(img, -1, kernel, borderType=cv2.BORDER_REFLECT) for img in x])
    elif kind == "dirt":
        for j in range(n):
            field = _smooth_field(rng, h, w, 6)
            mask = (field < np.quantile(field, _DIRT[s])).astype(np.float32)
            mask = cv2.GaussianBlur(mask, (0, 0), max(0.5, h / 64))[..., None]
            x[j] = x[j] * (1 - mask) + 0.12 * mask    # brown-grey mud, nearly opaque
    elif kind == "overexposure":
        x = x * _OVER[s] + 0.05 * s
    else:  # blackout: dead rows from the top, the rest as it was
        x = x.copy()
        x[:, : int(round(_BLACK[s] * h))] = 0.0
    return (np.clip(x, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
