"""A car's forward view of a road (data.scene): the generator's surface (vision/synth.py) laid on the ground in
perspective under a horizon, with sky, a skyline, verges, vehicles ahead and sometimes the car's bonnet, then
exposed for the whole frame as a camera does (a bright sky darkens the road).

The geometry keeps data.road_region on the road: the horizon sits near the row where the region's sides meet (a
camera's pitch varies it), the road's edges pass outside the region's corners by a margin, vehicles stand
beyond its far edge and the bonnet below its near edge. So `data.crop = road` sees road only (tested), while a
centred square sees sky, verges and cars, as with a real dashcam frame.
"""

from __future__ import annotations

import cv2
import numpy as np

from . import synth
from .crop import RoadRegion

# frame shape as multiples of data.image_size: a 4:3 frame whose lane patch is about the image size
HEIGHT, WIDTH = 3, 4
_GRASS = np.array([[0.10, 0.16, 0.05], [0.16, 0.22, 0.08], [0.22, 0.24, 0.12]], np.float32)
_DIRT = np.array([[0.30, 0.25, 0.18], [0.36, 0.34, 0.30], [0.24, 0.22, 0.20]], np.float32)  # dirt, kerb, pavement
_PAINT = np.array([[0.03, 0.03, 0.03], [0.75, 0.75, 0.75], [0.45, 0.05, 0.04], [0.12, 0.16, 0.30],
                   [0.35, 0.35, 0.36]], np.float32)


def generate_scene(road: str, size: int, seed: int, region: RoadRegion = RoadRegion(),
                   with_mask: bool = False):
    """(HEIGHT x size, WIDTH x size, 3) uint8 RGB; with_mask: also the (H, W) bool map of visible road.
    Same arguments -> identical array. Its surface is the one synth.generate_image draws for (road, seed)."""
    synth._check(road, size)
    surface_rng, camera, layout = synth.rngs(road, seed)
    h, w = HEIGHT * size, WIDTH * size
    texture = synth.lit_surface(road, 2 * size, surface_rng, camera)
    horizon, left, right = _road_edges(layout, region, h, w)
    image = _sky(layout, h, w, horizon)
    image[int(horizon):] = _verge(layout, h, w)[int(horizon):]
    road_mask = _lay_road(image, texture, region, horizon, left, right, h, w)
    _skyline(layout, image, horizon, w)
    for _ in range(int(layout.integers(0, 3))):
        _vehicle(layout, image, road_mask, region, horizon, left, right, h)
    _bonnet(layout, image, road_mask, region, h, w)
    image = synth._blur(camera, synth._expose(camera, image))
    out = _finish(camera, image)
    return (out, road_mask) if with_mask else out


def _road_edges(rng, region: RoadRegion, h: int, w: int):
    """The horizon row and the road's left and right edges as functions x(y), straight lines through the vanishing
    point, each outside the region's far and near corners by >= 2 % of the width."""
    top, bottom = region.top * h, region.bottom * h
    spread = (region.bottom_width - region.top_width) * w
    meet = top - region.top_width * w * (bottom - top) / spread if spread > 0 else -np.inf  # row where the sides meet
    horizon = float(np.clip(meet + rng.uniform(-0.04, 0.04) * h, 0.08 * h, top - 0.06 * h))
    vx = (region.center_x + rng.uniform(-0.03, 0.03)) * w
    corners = region.corners(h, w)

    def edge(side: int):   # -1: left, +1: right; the edge's x at the frame's bottom row
        need = [vx + (x + side * 0.02 * w - vx) * (h - horizon) / (y - horizon) for x, y in corners[[0, 3] if side < 0 else [1, 2]]]
        xb = (min(need) if side < 0 else max(need)) + side * rng.uniform(0, 0.3) * w
        return lambda y: vx + (xb - vx) * (y - horizon) / (h - horizon)
    return horizon, edge(-1), edge(1)


def _sky(rng, h: int, w: int, horizon: float) -> np.ndarray:
    """Clear (blue towards the zenith) or overcast, brighter than the road as a sky is."""
    bright = float(rng.uniform(0.8, 1.5))
    low = np.array([0.85, 0.88, 0.92], np.float32) * bright
    high = (np.array([0.35, 0.55, 0.95], np.float32) if rng.random() < 0.6 else np.array([0.7, 0.72, 0.75], np.float32)) * bright
    t = np.clip(1 - (np.arange(h, dtype=np.float32) + 0.5) / max(horizon, 1.0), 0, 1)[:, None, None]
    return np.broadcast_to(low + (high - low) * t, (h, w, 3)).copy()


def _verge(rng, h: int, w: int) -> np.ndarray:
    """Grass, dirt or pavement beside the road: a palette colour modulated by multi-scale noise."""
    palette = _GRASS if rng.random() < 0.6 else _DIRT
    colour = palette[rng.integers(len(palette))] * np.exp(rng.normal(0, 0.1, 3)).astype(np.float32)
    tone = 0.75 + 0.5 * synth._fbm(rng, w, 8, 4)[:h]
    return colour * tone[..., None]


def _lay_road(image, texture, region: RoadRegion, horizon: float, left, right, h: int, w: int) -> np.ndarray:
    """Warp the surface onto the ground: its square spans the road between the frame's bottom and just beyond the
    region's far edge (the crop sees one texture scale); beyond, the ground continues mirrored to the horizon."""
    far = max(region.top * h - 0.03 * h, horizon + 1.0)
    quad = np.array([[left(far), far], [right(far), far], [right(h), h], [left(h), h]], np.float32)
    t = texture.shape[0]
    warp = cv2.getPerspectiveTransform(np.array([[0, 0], [t, 0], [t, t], [0, t]], np.float32), quad)
    ground = cv2.warpPerspective(texture, warp, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    top = horizon + 0.01 * h
    polygon = np.array([[left(top), top], [right(top), top], [right(h), h], [left(h), h]])
    mask = np.zeros((h, w), np.uint8)
    cv2.fillConvexPoly(mask, np.round(polygon).astype(np.int32), 1)
    road = mask.astype(bool)
    image[road] = ground[road]
    return road


def _skyline(rng, image, horizon: float, w: int) -> None:
    """Trees and buildings standing on the horizon."""
    x = 0
    while x < w:
        width = int(rng.uniform(0.03, 0.15) * w) + 1
        height = rng.uniform(0, 0.12) * image.shape[0]
        colour = (np.array([0.05, 0.09, 0.04], np.float32) if rng.random() < 0.5 else
                  np.full(3, rng.uniform(0.15, 0.5), np.float32)) * np.float32(rng.uniform(0.7, 1.3))
        image[max(0, int(horizon - height)): int(horizon), x: x + width] = colour
        x += width


def _vehicle(rng, image, road_mask, region: RoadRegion, horizon: float, left, right, h: int) -> None:
    """A vehicle ahead on the road, its wheels beyond the region's far edge: a body, a dark window band and two
    tail lights."""
    base = rng.uniform(horizon + 0.01 * h, np.floor(region.top * h) - 1)
    lane = right(base) - left(base)
    width = lane * rng.uniform(0.25, 0.45)
    cx = left(base) + lane * rng.uniform(0.3, 0.7)
    height = width * rng.uniform(0.6, 0.9)
    x0, x1, y0, y1 = int(cx - width / 2), int(cx + width / 2) + 1, max(0, int(base - height)), int(base)
    if y1 <= y0 or x1 <= x0:
        return
    image[y0:y1, x0:x1] = _PAINT[rng.integers(len(_PAINT))]
    image[y0: y0 + max(1, (y1 - y0) // 3), x0:x1] *= np.float32(0.3)
    light = max(1, (x1 - x0) // 6)
    row = y0 + (y1 - y0) // 2
    image[row: row + max(1, light // 2), x0: x0 + light] = image[row: row + max(1, light // 2), x1 - light: x1] = (0.9, 0.1, 0.05)
    road_mask[y0:y1, x0:x1] = False


def _bonnet(rng, image, road_mask, region: RoadRegion, h: int, w: int) -> None:
    """Half the time the car's own bonnet, its edge a shallow curve below the region's near edge."""
    if rng.random() >= 0.5:
        return
    near = np.ceil(region.bottom * h) + 1           # clear of the region's last row (pixels, as its mask rounds)
    edge = near + rng.uniform(0, 1) * max(h - near, 0)
    x = (np.arange(w, dtype=np.float32) + 0.5 - w / 2) / (w / 2)
    rows = edge + rng.uniform(0, 0.04) * h * x**2
    below = np.arange(h, dtype=np.float32)[:, None] >= rows[None, :]
    image[below] = _PAINT[rng.integers(len(_PAINT))] * np.float32(rng.uniform(0.5, 1.0))
    road_mask[below] = False


def _finish(rng, image: np.ndarray) -> np.ndarray:
    """Sensor noise, 8 bits, and half the time a JPEG."""
    out = np.clip(synth._sensor_noise(rng, image) * 255.0 + 0.5, 0, 255).astype(np.uint8)
    return synth.jpeg(out, int(rng.uniform(40, 95))) if rng.random() < 0.5 else out
