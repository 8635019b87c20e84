"""Which part of a photo is the road (data.crop): what every photo goes through before it becomes a square
image of data.image_size, in training (folder sources and the generator's scenes), in `roadsense predict` and the
predict stage, so the recogniser always sees the same kind of patch.

  center   the centred square (a close-up of the surface: the pavement photos of a road-surface dataset)
  [x0, y0, x1, y1]   a box in image fractions (x right, y down), resized to the square
  road     the lane ahead of a forward-looking car camera: the trapezoid of data.road_region (lower centre of the
           frame, narrowing towards the horizon). Rectified (a homography to a top-down square) the road's
           texture keeps one scale from near to far; unrectified, the box inscribed in the trapezoid (the far
           edge's width, top to bottom) is resized to the square. Both see only what the trapezoid holds.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class RoadRegion:
    """The trapezoid ahead of the car in image fractions: its far (top) and near (bottom) edges' heights from the
    top of the frame and widths as shares of the frame's width, centred at center_x."""
    top: float = 0.62
    bottom: float = 0.92
    top_width: float = 0.2
    bottom_width: float = 0.6
    center_x: float = 0.5
    rectify: bool = True

    def corners(self, height: int, width: int) -> np.ndarray:
        """(4, 2) float32 pixel corners: far left, far right, near right, near left."""
        c, t, b = self.center_x, self.top, self.bottom
        frac = np.array([[c - self.top_width / 2, t], [c + self.top_width / 2, t],
                         [c + self.bottom_width / 2, b], [c - self.bottom_width / 2, b]])
        return (frac * [width, height]).astype(np.float32)

    def mask(self, height: int, width: int) -> np.ndarray:
        """(H, W) bool: the pixels inside the trapezoid (for tests and figures)."""
        mask = np.zeros((height, width), np.uint8)
        cv2.fillConvexPoly(mask, np.round(self.corners(height, width)).astype(np.int32), 1)
        return mask.astype(bool)


@dataclass(frozen=True)
class Crop:
    mode: str = "center"                               # center | box | road
    box: tuple[float, float, float, float] | None = None
    region: RoadRegion = RoadRegion()

    def __call__(self, image: np.ndarray, size: int) -> np.ndarray:
        """(size, size, C) uint8 of `image` (H, W, C)."""
        h, w = image.shape[:2]
        if self.mode == "road" and self.region.rectify:
            return _rectify(image, self.region.corners(h, w), size)
        x0, y0, x1, y1 = self._box_px(h, w)
        return _resize(image[y0:y1, x0:x1], size)

    def outline(self, height: int, width: int) -> np.ndarray:
        """(4, 2) float32 pixel corners of what the crop takes from a (height, width) photo (for figures)."""
        if self.mode == "road" and self.region.rectify:
            return self.region.corners(height, width)
        x0, y0, x1, y1 = self._box_px(height, width)
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], np.float32)

    def _box_px(self, h: int, w: int) -> tuple[int, int, int, int]:
        """The pixel box (x0, y0, x1, y1) of the crops that are boxes: the centred square, a box, or the box
        inscribed in the road region (its far edge's width, top to bottom); at least 1 px a side."""
        if self.mode == "center":
            side = min(h, w)
            return (w - side) // 2, (h - side) // 2, (w - side) // 2 + side, (h - side) // 2 + side
        r = self.region
        fx0, fy0, fx1, fy1 = self.box if self.mode == "box" else (
            r.center_x - r.top_width / 2, r.top, r.center_x + r.top_width / 2, r.bottom)
        x0, y0 = round(fx0 * w), round(fy0 * h)
        return x0, y0, max(round(fx1 * w), x0 + 1), max(round(fy1 * h), y0 + 1)

    def describe(self) -> str:
        if self.mode == "box":
            return f"box {list(self.box)}"
        if self.mode == "road":
            return "road (rectified)" if self.region.rectify else "road (inscribed box)"
        return "center"


def from_cfg(data) -> Crop:
    """The Crop of a config's `data` section (config.DataCfg)."""
    crop = data.crop
    region = RoadRegion(**dict(data.road_region))
    if isinstance(crop, str):
        return Crop(crop, None, region)
    return Crop("box", tuple(float(v) for v in crop), region)


def _resize(image: np.ndarray, size: int) -> np.ndarray:
    """Resize to a square (INTER_AREA when shrinking avoids aliasing)."""
    interpolation = cv2.INTER_AREA if min(image.shape[:2]) > size else cv2.INTER_LINEAR
    return cv2.resize(image, (size, size), interpolation=interpolation)


def _rectify(image: np.ndarray, corners: np.ndarray, size: int) -> np.ndarray:
    """The quadrilateral `corners` (far left, far right, near right, near left) warped to a top-down square.
    A homography resamples each output pixel at one point, which aliases where it shrinks, so the photo is first
    area-shrunk until the far edge is ~2 x size px wide, warped to 2 x size, then area-averaged to size: the near
    edge (wider in the photo) is the only part still shrunk by the warp, by its width over the far edge's over 2."""
    far = float(np.linalg.norm(corners[1] - corners[0]))
    scale = min(1.0, 2 * size / max(far, 1.0))
    if scale < 1.0:
        h, w = image.shape[:2]
        image = cv2.resize(image, (max(1, round(w * scale)), max(1, round(h * scale))), interpolation=cv2.INTER_AREA)
        corners = corners * np.float32(scale)
    big = 2 * size
    target = np.array([[0, 0], [big, 0], [big, big], [0, big]], np.float32)
    warp = cv2.getPerspectiveTransform(corners.astype(np.float32), target)
    top_down = cv2.warpPerspective(image, warp, (big, big), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return cv2.resize(top_down, (size, size), interpolation=cv2.INTER_AREA)
