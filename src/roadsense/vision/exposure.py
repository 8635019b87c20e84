"""The camera's automatic exposure and contrast: each frame's grey levels mapped by one affine map to a fixed mean
and spread before the recogniser sees it, the training images and every frame after them alike
(`data.auto_contrast`).

Why: haze is an affine veil on the scene (Koschmieder's law, I = J t + A (1 - t): the light of the road scaled by
the transmission t, plus the airlight), so is a change of exposure, and a camera's ISP undoes both with its gain and
black level before anything downstream looks. A recogniser trained on frames as they come reads a fogged asphalt
frame (bright, flat) as cement, confidently (the camera study). Mapped to one mean and spread, the texture is what is
left to read. The map is per frame, one offset and gain over all pixels and channels (the channels' differences
scaled alike); its gain is capped at
MAX_GAIN, as an auto-gain's range is, so a nearly flat frame (a dead sensor, a plain surface) is not stretched into
its quantisation noise. The map is metered on the live values only: a value pinned at 0 or 255 (a dead row, a
clipped highlight) says nothing about the scene's level or spread, and counted it drags the map off the pixels that
do (a frame with a fifth of its rows dead would be mapped darker and flatter than the same frame whole); a frame
with fewer than MIN_LIVE of its values live is metered on all of them. The constants are a camera's, not fitted to
any corruption: the spread is about the generator's median photo contrast (0.10 grey std), the mean mid-grey, the
cap 18 dB.
"""

from __future__ import annotations

import numpy as np

MEAN, SPREAD, MAX_GAIN, MIN_LIVE = 0.47, 0.10, 8.0, 0.05
_CHUNK = 256   # frames mapped at a time (float32 copies of a chunk only)


def auto_contrast(images_u8: np.ndarray) -> np.ndarray:
    """uint8 RGB frames (N, H, W, 3) (or one (H, W, 3)), each mapped to mean MEAN and std SPREAD over its live values
    (over all its values where fewer than MIN_LIVE are live), the gain at most MAX_GAIN, clipped to [0, 1] (so both
    hold only nearly); the same shape and dtype."""
    if images_u8.dtype != np.uint8:
        raise TypeError(f"auto_contrast maps uint8 frames, got {images_u8.dtype}")
    one = images_u8.ndim == 3
    x = images_u8[None] if one else images_u8
    out = np.empty_like(x)
    for lo in range(0, len(x), _CHUNK):
        u = x[lo: lo + _CHUNK]
        f = u.astype(np.float32) / 255.0
        live = ((u > 0) & (u < 255)).astype(np.float32)
        few = live.mean(axis=(1, 2, 3), keepdims=True) < MIN_LIVE
        live = np.where(few, 1.0, live)                          # (nearly) all pinned: meter every value
        count = live.sum(axis=(1, 2, 3), keepdims=True)
        mean = (f * live).sum(axis=(1, 2, 3), keepdims=True) / count
        std = np.sqrt((((f - mean) ** 2) * live).sum(axis=(1, 2, 3), keepdims=True) / count)
        gain = SPREAD / np.maximum(std, SPREAD / MAX_GAIN)
        out[lo: lo + _CHUNK] = (np.clip((f - mean) * gain + MEAN, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    return out[0] if one else out
