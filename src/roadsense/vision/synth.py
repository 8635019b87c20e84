"""Procedural road-surface photos for the four road types of Sun & Cong (2021), Fig. 4a.

The paper's camera images are not published, so the vision half trains on these. Each image is a
physical surface (albedo + height map) lit by sun and sky, then passed through what a car camera
varies: wetness, exposure, white balance, cast shadows, perspective, blur and sensor noise.

Every size on the surface is a fraction of the frame and every random draw before the sensor noise
is independent of the pixel count, so one seed renders the same scene at any resolution.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

ROAD_TYPES: tuple[str, ...] = ("asphalt", "cement", "gravel", "pebble")
ISO_CLASS: dict[str, str] = {"asphalt": "A", "cement": "B", "gravel": "C", "pebble": "D"}  # ISO 8608 class the suspension half uses

MIN_SIZE = 16
# Scenes are rendered at least this large and area-averaged down, so detail finer than a pixel
# blends as on a real sensor instead of aliasing into salt noise.
_MIN_RENDER = 128

# Stone colours (RGB reflectance): crushed rock is greys and browns, river stones span more.
_GRAVEL_PALETTE = np.array([
    [0.55, 0.55, 0.55], [0.48, 0.48, 0.50], [0.56, 0.48, 0.39],
    [0.46, 0.37, 0.29], [0.66, 0.61, 0.53], [0.62, 0.62, 0.60], [0.78, 0.77, 0.74],
], np.float32)
_ASPHALT_PALETTE = np.array([
    [0.50, 0.50, 0.50], [0.40, 0.40, 0.42], [0.54, 0.51, 0.47], [0.33, 0.33, 0.34],
], np.float32)
_PEBBLE_PALETTE = np.array([
    [0.62, 0.62, 0.61], [0.74, 0.56, 0.48], [0.76, 0.74, 0.70], [0.67, 0.59, 0.47], [0.50, 0.39, 0.29],
    [0.36, 0.38, 0.41], [0.60, 0.44, 0.36], [0.28, 0.27, 0.27],
], np.float32)
# Camera distance range per class (> 1: closer). In real photos stone size overlaps between
# gravel (sometimes a close-up of fist-sized rock) and paving (sometimes a distant mosaic), but the
# recogniser reads decoded autoencoder output, which keeps coarse structure and loses the fine
# shape cues (angular vs rounded, laid vs heaped) that would separate overlapping sizes: with both
# classes spanning the same range the default preset's synthetic validation fell to 0.83. So the
# ranges overlap little: gravel stone radius ~0.009-0.04 frame widths, paving ~0.045-0.14.
_ZOOM: dict[str, tuple[float, float]] = {
    "asphalt": (0.45, 1.5), "cement": (0.45, 1.5), "gravel": (0.55, 1.0), "pebble": (1.0, 1.6),
}
# Mean surface reflectance. Real photos: asphalt comes out at a mean brightness of ~0.36, concrete
# ~0.68 (tuning half of the dev photos, 64 px), so tone IS a cue, as is texture; the ranges barely
# overlap so that no synthetic asphalt is a lighter-than-cement look-alike (tests/vision/test_synth.py
# checks the ordering and that tone alone still cannot tell all four classes apart).
_ASPHALT_ALBEDO = (0.08, 0.3)
_CEMENT_ALBEDO = (0.45, 0.85)
_SUN_COLOUR = np.array([1.0, 0.97, 0.92], np.float32)
_SKY_COLOUR = np.array([0.92, 0.97, 1.05], np.float32)


@dataclass
class _Surface:
    albedo: np.ndarray  # (S, S, 3) float32 reflectance
    height: np.ndarray  # (S, S) float32, in frame widths
    gloss: float  # dry specular strength (bitumen sheen, smooth stones)


# ---------------------------------------------------------------- public API


def generate_image(road: str, size: int, seed: int) -> np.ndarray:
    """One RGB uint8 image, shape (size, size, 3). Same (road, size, seed) -> identical array."""
    _check(road, size)
    scene, camera = rngs(road, seed)[:2]
    image = _perspective(camera, lit_surface(road, size, scene, camera))
    if image.shape[0] != size:
        image = cv2.resize(image, (size, size), interpolation=cv2.INTER_AREA)
    image = _expose(camera, image)
    image = _blur(camera, image)
    return _photo(camera, image)  # last: the only draws whose count depends on size


def rngs(road: str, seed: int) -> tuple[np.random.Generator, ...]:
    """The surface's, the camera's and a third (the forward-view scene's, vision/scene.py) random streams of one
    image: SeedSequence children, so each stream is the same whatever the others draw."""
    children = np.random.SeedSequence([seed, ROAD_TYPES.index(road)]).spawn(3)
    return tuple(np.random.default_rng(c) for c in children)


def lit_surface(road: str, size: int, scene: np.random.Generator, camera: np.random.Generator) -> np.ndarray:
    """The road's surface (float32 linear RGB, rendered at max(size, 128) px square), lit by sun and sky, with a
    cast shadow sometimes: what is in front of the camera, before the camera's own effects."""
    # camera distance: > 1 brings the road closer, features larger; real photos span a close-up of a
    # few stones to a metre or more of road, where the aggregate blends into a near-flat tone
    lo, hi = _ZOOM[road]
    zoom = float(np.exp(scene.uniform(np.log(lo), np.log(hi))))
    surface = _SURFACES[road](scene, max(size, _MIN_RENDER), zoom)
    return _cast_shadow(camera, _shade(camera, surface))


def generate_set(roads: Sequence[str], n_per_class: int, size: int, seed: int,
                 render: Callable[[str, int, int], np.ndarray] | None = None,
                 workers: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """images uint8 (N, size, size, 3) RGB and labels int64 (N,) = index into `roads`, class-major order.
    Image k of class c uses a seed derived with np.random.SeedSequence([seed, c_index_in_ROAD_TYPES, k]) so it does
    not depend on n_per_class or on which other classes are asked for. `render(road, size, seed)` makes each image
    (default generate_image; the images stage passes a scene's crop when data.scene is set: it must pickle when
    `workers` > 1, processes that render chunks of images; every image has its own seed, so the count changes
    nothing in the output)."""
    render = render or generate_image
    roads = tuple(roads)
    for road in roads:
        _check(road, size)
    if n_per_class < 0:
        raise ValueError(f"n_per_class must be >= 0, got {n_per_class}")
    images = np.empty((len(roads) * n_per_class, size, size, 3), np.uint8)  # memory peaks at the output
    chunks = [(render, road, size, [image_seed(seed, ROAD_TYPES.index(road), k) for k in range(lo, min(lo + 64, n_per_class))])
              for road in roads for lo in range(0, n_per_class, 64)]
    pool = None
    if workers > 1 and len(chunks) > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork"))
    try:
        if pool:
            # One OpenCV thread per worker, set in this process around the fork: a child forked while OpenCV's
            # thread pool exists inherits its locks held, and cv2.setNumThreads there hangs for good. A fork pool
            # starts all its workers at the first submit, i.e. inside map().
            threads = cv2.getNumThreads()
            cv2.setNumThreads(1)
            try:
                blocks = pool.map(_render_chunk, chunks)
            finally:
                cv2.setNumThreads(threads)
        else:
            blocks = map(_render_chunk, chunks)
        offset = 0
        for block in blocks:  # in chunk order
            images[offset: offset + len(block)] = block
            offset += len(block)
    finally:
        if pool:
            pool.shutdown()
    labels = np.repeat(np.arange(len(roads), dtype=np.int64), n_per_class)
    return images, labels


def _render_chunk(chunk) -> np.ndarray:
    render, road, size, seeds = chunk
    return np.stack([render(road, size, s) for s in seeds])


def image_seed(seed: int, class_index: int, k: int) -> int:
    """The seed of image k of the road at `class_index` in ROAD_TYPES, drawn from `seed` (data.seed)."""
    return int(np.random.SeedSequence([seed, class_index, k]).generate_state(1, np.uint64)[0])


def _check(road: str, size: int) -> None:
    if road not in ROAD_TYPES:
        raise ValueError(f"unknown road type {road!r}; expected one of: {', '.join(ROAD_TYPES)}")
    if not isinstance(size, (int, np.integer)) or size < MIN_SIZE:
        raise ValueError(f"image size must be an integer >= {MIN_SIZE}, got size={size!r}")


# ---------------------------------------------------------------- building blocks


@lru_cache(maxsize=8)
def _coords(size: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel-centre coordinates (x, y) in frame widths, read-only."""
    c = (np.arange(size, dtype=np.float32) + 0.5) / size
    x, y = np.meshgrid(c, c)
    x.flags.writeable = y.flags.writeable = False
    return x, y


def _resize(grid: np.ndarray, size: int) -> np.ndarray:
    """Resample to size x size: cubic when enlarging, area averaging when shrinking (no aliasing)."""
    interp = cv2.INTER_CUBIC if size >= max(grid.shape[:2]) else cv2.INTER_AREA
    return cv2.resize(grid, (size, size), interpolation=interp)


def _white(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Zero-mean, unit-variance white noise (uniform: a few times cheaper to draw than normal)."""
    return (rng.random(shape, dtype=np.float32) - np.float32(0.5)) * np.float32(12**0.5)


def _noise(rng: np.random.Generator, cells: int, size: int) -> np.ndarray:
    """Smooth zero-mean noise with `cells` features across the frame, whatever the size."""
    return _resize(_white(rng, (cells, cells)), size)


def _fbm(rng: np.random.Generator, size: int, cells: int, octaves: int) -> np.ndarray:
    """Multi-scale noise: octaves of doubling frequency and halving amplitude."""
    total = np.zeros((size, size), np.float32)
    for k in range(octaves):
        total += 0.5**k * _noise(rng, cells * 2**k, size)
    return total / (2.0 - 0.5 ** (octaves - 1))


def _smoothstep(lo: float, hi: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - lo) / (hi - lo), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _lerp(a, b, t):
    return a + (b - a) * t


def _voronoi(points: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Cells around `points` (unit square): per pixel, the owning point's index and the distance to
    the cell's edge in frame widths. Points sharing a pixel merge into the last one."""
    px = np.minimum((points * size).astype(np.intp), size - 1)
    seeds = np.ones((size, size), np.uint8)
    seeds[px[:, 1], px[:, 0]] = 0
    _, label = cv2.distanceTransformWithLabels(seeds, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
    owner = np.zeros(label.max() + 1, np.intp)
    owner[label[px[:, 1], px[:, 0]]] = np.arange(len(points))
    index = owner[label]
    interior = np.ones(index.shape, bool)
    interior[:, 1:] &= index[:, 1:] == index[:, :-1]
    interior[1:, :] &= index[1:, :] == index[:-1, :]
    return index, cv2.distanceTransform(interior.view(np.uint8), cv2.DIST_L2, 5) / size


def _scatter(rng: np.random.Generator, n: int, contrast: float) -> np.ndarray:
    """A random subset of n uniform points, denser where a smooth wave field is high, so cell sizes mix."""
    candidates = rng.random((n, 2))
    freq = rng.uniform(1.0, 3.0, 3) * 2 * np.pi
    heading = rng.uniform(0, 2 * np.pi, 3)
    phase = rng.uniform(0, 2 * np.pi, 3)
    along = candidates @ np.stack([np.cos(heading), np.sin(heading)])
    field = np.sin(along * freq + phase).mean(axis=1)
    return candidates[rng.random(n) < np.exp(contrast * (field - 1.0))]


def _stone_colours(rng: np.random.Generator, n: int, palette: np.ndarray, mix: float = 0.8,
                   spread: tuple[float, float] = (0.75, 1.2)) -> np.ndarray:
    """n stone colours drawn from a palette with per-image mixing weights (smaller `mix`: fewer
    colours per image) and per-stone brightness jitter U(spread)."""
    pick = rng.choice(len(palette), n, p=rng.dirichlet(np.full(len(palette), mix)))
    jitter = rng.uniform(*spread, (n, 1)) * rng.uniform(0.95, 1.05, (n, 3))
    return palette[pick] * jitter.astype(np.float32)


def _subpixel(v: np.ndarray, size: int) -> np.ndarray:
    """Frame-width coordinates to the 4-bit fixed point cv2 drawing takes with shift=4."""
    return np.round(np.asarray(v) * size * 16).astype(np.int32)


def _crack_mask(rng: np.random.Generator, size: int, count: int) -> np.ndarray:
    """Meandering cracks with an occasional branch, as a float mask in [0, 1]."""
    mask = np.zeros((size, size), np.uint8)
    for _ in range(count):
        start, heading = rng.random(2), rng.uniform(0, 2 * np.pi)
        width = max(1, round(rng.uniform(0.002, 0.007) * size))
        for _branch in range(1 + (rng.random() < 0.5)):
            steps = rng.integers(10, 30)
            turn = heading + np.cumsum(rng.normal(0, 0.35, steps))
            path = start + np.cumsum(0.025 * np.stack([np.cos(turn), np.sin(turn)], 1), axis=0)
            cv2.polylines(mask, [_subpixel(path, size)], False, 255, width, cv2.LINE_AA, 4)
            start, heading = path[rng.integers(len(path))], heading + rng.choice([-1.0, 1.0]) * 0.9
    return mask.astype(np.float32) / 255.0


def _polygon_mask(corners: np.ndarray, size: int, soften_px: float = 0.0) -> np.ndarray:
    mask = np.zeros((size, size), np.float32)
    cv2.fillPoly(mask, [_subpixel(corners, size)], 1.0, cv2.LINE_AA, 4)
    return cv2.GaussianBlur(mask, (0, 0), soften_px) if soften_px > 0.3 else mask


def _band(centre: np.ndarray, angle: float, width: float, length: float = 3.0) -> np.ndarray:
    """Corners of a straight band (frame widths) through `centre` along `angle`."""
    along = np.array([np.cos(angle), np.sin(angle)]) * length / 2
    across = np.array([-np.sin(angle), np.cos(angle)]) * width / 2
    return np.array([centre - along - across, centre + along - across, centre + along + across, centre - along + across])


# ---------------------------------------------------------------- surfaces


def _asphalt(rng: np.random.Generator, size: int, zoom: float) -> _Surface:
    """Dense-graded asphalt: fine aggregate in bitumen, worn from black to grey."""
    grain = float(rng.uniform(0.006, 0.011)) * zoom  # aggregate radius (~2-5 mm)
    points = _scatter(rng, int(2 / (np.pi * grain**2)), 0.8)
    index, to_edge = _voronoi(points, size)
    n = len(points)
    wear = float(rng.random())  # 0 = fresh black binder, 1 = old pavement with its stones showing
    binder = _lerp(0.07, 0.25, wear) * rng.uniform(0.8, 1.2, (n, 1)).astype(np.float32)
    stones = _stone_colours(rng, n, _ASPHALT_PALETTE) * _lerp(0.5, 0.85, wear)
    exposed = rng.random(n) < _lerp(0.2, 0.55, wear)
    void = rng.random(n) < 0.06  # open pores of the macrotexture
    tone = np.where(exposed[:, None], stones, binder) * np.where(void, 0.4, 1.0).astype(np.float32)[:, None]
    # Seen from a car or a pedestrian the aggregate averages out: real asphalt photos show ~1-3 %
    # texture contrast, a close-up 10 %. `texture` scales the stone-to-binder contrast and the relief.
    texture = float(np.exp(rng.uniform(np.log(0.1), np.log(0.5))))
    tone = tone.mean(0) + texture * (tone - tone.mean(0))
    albedo = tone[index] * (1 + 0.12 * _fbm(rng, size, 3, 3) + 0.08 * texture * _noise(rng, int(150 * zoom), size))[..., None]
    relief = (np.where(exposed, 0.6, 0.15) - np.where(void, 0.5, 0.0)) * grain * texture
    height = relief.astype(np.float32)[index] * np.minimum(to_edge / grain, 1)
    albedo *= float(rng.uniform(*_ASPHALT_ALBEDO)) / max(float(albedo.mean()), 1e-3)
    if rng.random() < 0.15:  # coloured surfacing (bus and bike lanes, sports courts): green, red or blue
        coat = np.array([[0.22, 0.42, 0.28], [0.5, 0.22, 0.18], [0.22, 0.32, 0.48]], np.float32)[rng.integers(3)]
        albedo = albedo * coat / float(coat.mean()) * float(rng.uniform(0.7, 1.1))

    if rng.random() < 0.2:  # patch of newer, blacker asphalt with a seam
        corners = rng.uniform(-0.4, 1.4, 2) + _band(np.zeros(2), rng.uniform(0, np.pi), 1.0, 1.0)
        patch = _polygon_mask(corners, size)
        albedo *= (1 - float(rng.uniform(0.3, 0.5)) * patch)[..., None]
        albedo[np.abs(cv2.Laplacian(patch, cv2.CV_32F)) > 0.1] *= 0.6
    if rng.random() < 0.2:
        crack = _crack_mask(rng, size, rng.integers(1, 4))
        albedo *= (1 - 0.75 * crack)[..., None]
        height -= 0.004 * crack
    if rng.random() < 0.07:  # painted lane marking, worn in patches
        paint = np.array([0.85, 0.85, 0.82] if rng.random() < 0.7 else [0.85, 0.66, 0.18], np.float32)
        band = _band(rng.uniform(0.0, 1.0, 2), np.pi / 2 + rng.normal(0, 0.15), rng.uniform(0.2, 0.35) * zoom)
        wear_marks = _smoothstep(-0.4, 0.2, _fbm(rng, size, 24, 3) + float(rng.uniform(0.1, 0.8)))
        albedo = _lerp(albedo, paint, (_polygon_mask(band, size) * wear_marks)[..., None])
    return _Surface(albedo, height, gloss=0.12)


def _cement(rng: np.random.Generator, size: int, zoom: float) -> _Surface:
    """Portland cement concrete: light, smooth, broom striations, joints, stains."""
    tone, beige = float(rng.uniform(*_CEMENT_ALBEDO)), float(rng.uniform(0.0, 0.12))
    base = tone * np.array([1 + beige, 1.0, 1 - 1.4 * beige], np.float32)
    texture = float(np.exp(rng.uniform(np.log(0.12), np.log(0.5))))  # real slabs: from mottled to near-flat
    # real slabs carry little mottling at the scale of a few pixels (band-pass contrast ~0.6 %)
    shade = 1 + texture * (0.07 * _fbm(rng, size, 3, 2) + 0.05 * _fbm(rng, size, int(90 / zoom), 2))
    broom = texture * float(rng.uniform(0.3, 1.0)) * _striations(rng, size, zoom)
    pores = _smoothstep(1.6, 2.2, _noise(rng, int(150 / zoom), size))
    shade *= (1 + 0.06 * broom) * (1 - 0.5 * pores)
    height = 0.0012 * broom - 0.002 * pores

    if rng.random() < 0.35:  # oil and water stains
        stain = _smoothstep(0.0, 0.35, _fbm(rng, size, 4, 3) - float(rng.uniform(0.2, 0.5)))
        shade *= 1 - float(rng.uniform(0.03, 0.12)) * stain
    albedo = shade[..., None] * base
    if rng.random() < 0.35:  # expansion / contraction joints: sealed, straight, slightly bevelled grooves
        joints = np.zeros((size, size), np.float32)
        for axis in range(1 + (rng.random() < 0.35)):
            angle = axis * np.pi / 2 + rng.normal(0, 0.04)
            width = max(1.5 / size, float(rng.uniform(0.006, 0.014)) * zoom)
            centre = rng.uniform(0.1, 0.9, 2)
            joints = np.maximum(joints, _polygon_mask(_band(centre, angle, width), size, 0.3 * width * size))
        albedo *= (1 - 0.8 * joints)[..., None]
        height -= 0.006 * joints
    if rng.random() < 0.15:
        crack = _crack_mask(rng, size, 1)
        albedo *= (1 - 0.6 * crack)[..., None]
        height -= 0.003 * crack
    return _Surface(albedo, height, gloss=0.03)


def _striations(rng: np.random.Generator, size: int, zoom: float) -> np.ndarray:
    """Broom marks: fine parallel grooves, mostly across the lane, fading in and out along their length."""
    angle = rng.normal(0, 0.15) + (np.pi / 2 if rng.random() < 0.3 else 0.0)
    profile = _white(rng, (1, int(rng.uniform(60, 120) / zoom * 1.5)))
    n_px = int(1.5 * size) + 2  # the profile spans 1.5 frame widths, enough for any rotation
    interp = cv2.INTER_CUBIC if n_px >= profile.shape[1] else cv2.INTER_AREA
    profile = cv2.resize(profile, (n_px, 1), interpolation=interp)[0]
    x, y = _coords(size)
    u = (x - 0.5) * np.cos(angle) + (y - 0.5) * np.sin(angle)
    lines = profile[((u + 0.75) / 1.5 * (n_px - 1)).astype(np.intp)]
    return lines * _smoothstep(-0.6, 0.6, _noise(rng, 5, size))


def _gravel(rng: np.random.Generator, size: int, zoom: float) -> _Surface:
    """Loose crushed stone: angular faceted pieces at different depths, soil in the gaps."""
    radius = float(np.exp(rng.uniform(np.log(0.016), np.log(0.04)))) * zoom  # mean stone radius (fine chippings to ~2 cm)
    points = _scatter(rng, int(2 / (np.pi * radius**2)), 1.5)
    index, to_edge = _voronoi(points, size)
    n = len(points)
    # Shrink each cell by its own gap and roughen its outline: loose stones, not a mosaic.
    gap = (rng.uniform(0.05, 0.25, n) * radius).astype(np.float32)
    inset = to_edge - gap[index] + 0.25 * radius * _noise(rng, int(1.2 / radius), size)
    stone = _smoothstep(0.0, 0.1 * radius, inset)

    # real gravel: crushed rock of mixed tones, high contrast (tuning photos: colour spread ~2x cobbles')
    colour = _stone_colours(rng, n, _GRAVEL_PALETTE, 0.8, (0.6, 1.3))
    if rng.random() < 0.15:  # dirt road: stones scattered in packed brown soil
        stone *= (rng.random(n) < rng.uniform(0.2, 0.6)).astype(np.float32)[index]
        soil = float(rng.uniform(0.25, 0.5)) * np.array([1.1, 0.92, 0.7], np.float32)
    else:
        soil = float(rng.uniform(0.2, 0.4)) * np.array([1.05, 0.95, 0.8], np.float32)
    albedo = colour[index] * (1 + 0.12 * _noise(rng, int(150 * zoom), size))[..., None]
    albedo = _lerp(soil * (1 + 0.15 * _noise(rng, int(200 * zoom), size))[..., None], albedo, stone[..., None])

    # Each stone: sunk to its own depth, roof-shaped (facets meeting at ridges), tilted, flat-topped.
    depth = (rng.uniform(-0.6, 0.0, n) * radius).astype(np.float32)
    steep = rng.uniform(0.8, 1.6, n).astype(np.float32)
    cap = (rng.uniform(0.3, 0.8, n) * radius).astype(np.float32)
    tilt = rng.normal(0, 0.5, (n, 2)).astype(np.float32)  # broken faces point every way: lit and shaded stones
    x, y = _coords(size)
    centre = points.astype(np.float32)[index]
    lean = (x - centre[..., 0]) * tilt[index, 0] + (y - centre[..., 1]) * tilt[index, 1]
    roof = depth[index] + steep[index] * np.minimum(np.maximum(inset, 0), cap[index]) + lean
    return _Surface(albedo, _lerp(-0.8 * radius, roof, stone), gloss=0.04)


def _pebble(rng: np.random.Generator, size: int, zoom: float) -> _Surface:
    """Stone paving: rounded river stones, or squared setts laid in rows, bedded in mortar or sand."""
    spacing = float(rng.uniform(0.09, 0.15)) * zoom  # zoom >= 1 (_ZOOM): smaller, the stones read as gravel
    setts = rng.random() < 0.25
    if setts:
        centres, major, minor, angle, power = _sett_layout(rng, spacing)
    else:
        centres = _hex_grid(spacing)
        centres += rng.uniform(-0.15, 0.15, centres.shape) * spacing  # laid, not dumped: even spacing and size
        major = spacing * rng.uniform(0.5, 0.62, len(centres))
        minor = major * rng.uniform(0.45, 0.95, len(centres))
        if rng.random() < 0.65:  # laid in a pattern: stones on edge, all pointing one way
            angle = float(rng.uniform(0, np.pi)) + rng.normal(0, 0.2, len(centres))
        else:
            angle = rng.uniform(0, np.pi, len(centres))
        power = 2.0
    m = len(centres)
    joint = float(rng.uniform(0.03, 0.08)) * spacing
    label = np.zeros((size, size), np.int32)
    stones, rings = _superellipse(centres, major, minor, angle, power), _superellipse(centres, major + joint, minor + joint, angle, power)
    stones_px, rings_px = _subpixel(stones, size), _subpixel(rings, size)
    for i in rng.permutation(m).tolist():  # each stone is set after its neighbours, with mortar around it
        cv2.fillPoly(label, [rings_px[i]], 0, cv2.LINE_8, 4)
        cv2.fillPoly(label, [stones_px[i]], i + 1, cv2.LINE_8, 4)
    stone = label > 0
    index = np.maximum(label - 1, 0)

    # A dome per stone from the pixel's superelliptic radius about the stone's centre (ellipsoid for river stones).
    x, y = _coords(size)
    dx, dy = x - centres[index, 0].astype(np.float32), y - centres[index, 1].astype(np.float32)
    cos, sin = np.cos(angle).astype(np.float32)[index], np.sin(angle).astype(np.float32)[index]
    u = np.abs((dx * cos + dy * sin) / major.astype(np.float32)[index])
    v = np.abs((dy * cos - dx * sin) / minor.astype(np.float32)[index])
    rho2 = (u**power + v**power) ** np.float32(2 / power)
    relief = (rng.uniform(0.12, 0.45, m) * minor).astype(np.float32)
    height = np.where(stone, relief[index] * np.sqrt(np.clip(1 - rho2, 0, 1)), np.float32(0))

    # paving is laid from one batch of stone: few colours per image and similar tones (real cobble
    # photos are half as varied as gravel ones)
    colour = _stone_colours(rng, m, _PEBBLE_PALETTE, 0.15, (0.75, 1.0))
    sandy = rng.random() < 0.4  # joints filled with sand or light mortar instead of dark mortar
    mortar = float(rng.uniform(0.25, 0.5) if sandy else rng.uniform(0.12, 0.3)) * np.array([1.0, 0.95, 0.85], np.float32)
    grain = (1 + 0.1 * _fbm(rng, size, int(40 / zoom), 3))[..., None]
    return _Surface(np.where(stone[..., None], colour[index], mortar) * grain, height, gloss=0.15)  # worn smooth


def _sett_layout(rng: np.random.Generator, spacing: float):
    """Setts in straight courses at a random heading, each course offset from the last: centres,
    half-length along the course, half-width across it, heading, superellipse power."""
    heading = float(rng.uniform(0, np.pi))
    pitch = spacing * float(rng.uniform(0.8, 1.1))
    mean_len = pitch * float(rng.uniform(0.9, 1.6))
    rows = np.arange(-0.8, 0.8 + pitch, pitch)
    n_per_row = int(1.6 / mean_len) + 3
    lengths = mean_len * rng.uniform(0.8, 1.2, (len(rows), n_per_row))
    along = np.cumsum(lengths, axis=1) - lengths / 2 - 0.8 - rng.uniform(0, mean_len, (len(rows), 1))
    across = np.broadcast_to(rows[:, None], along.shape) + rng.normal(0, 0.04, along.shape) * pitch
    c, s = np.cos(heading), np.sin(heading)
    centres = 0.5 + np.stack([along * c - across * s, along * s + across * c], -1).reshape(-1, 2)
    m = len(centres)
    angle = heading + rng.normal(0, 0.06, m)
    return centres, lengths.ravel() * 0.47, np.full(m, pitch * 0.47), angle, float(rng.uniform(3.0, 6.0))


def _superellipse(centres: np.ndarray, a: np.ndarray, b: np.ndarray, angle: np.ndarray, power: float) -> np.ndarray:
    """(m, 24, 2) outline of each |u/a|^p + |v/b|^p = 1 stone, rotated by angle about its centre."""
    t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    cu, su = np.cos(t), np.sin(t)
    u = a[:, None] * np.sign(cu) * np.abs(cu) ** (2 / power)
    v = b[:, None] * np.sign(su) * np.abs(su) ** (2 / power)
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    return centres[:, None, :] + np.stack([u * c - v * s, u * s + v * c], -1)


def _hex_grid(spacing: float) -> np.ndarray:
    """Hexagonally packed centres covering the unit square with a one-spacing margin."""
    rows = np.arange(-1, 1 / (0.87 * spacing) + 2)
    cols = np.arange(-1, 1 / spacing + 2)
    r, c = np.meshgrid(rows, cols, indexing="ij")
    return np.stack([(c + 0.5 * (r % 2)) * spacing, r * 0.87 * spacing], -1).reshape(-1, 2)


_SURFACES: dict[str, Callable[[np.random.Generator, int, float], _Surface]] = {
    "asphalt": _asphalt, "cement": _cement, "gravel": _gravel, "pebble": _pebble,
}


# ---------------------------------------------------------------- light and camera


def _shade(rng: np.random.Generator, surface: _Surface) -> np.ndarray:
    """Sun (diffuse + specular, with self-shadowing) and sky (ambient, occluded in the gaps); wet
    surfaces are darker and more saturated and carry sharp highlights and a sky sheen."""
    size = surface.height.shape[0]
    azimuth, elevation = rng.uniform(0, 2 * np.pi), rng.uniform(np.radians(30), np.radians(70))
    sun = np.array([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)])
    half = (sun + [0, 0, 1]) / np.linalg.norm(sun + [0, 0, 1])  # between sun and the (overhead) camera
    wet = rng.random() < 0.25
    albedo, h = surface.albedo, surface.height

    gx = cv2.Sobel(h, cv2.CV_32F, 1, 0, ksize=3) * (size / 8)  # slopes (height per frame width)
    gy = cv2.Sobel(h, cv2.CV_32F, 0, 1, ksize=3) * (size / 8)
    inv_norm = 1 / np.sqrt(gx * gx + gy * gy + 1)
    lit = np.clip((_dot(sun, gx, gy) * inv_norm) / float(sun[2]), 0, None) * (1 - _self_shadow(h, sun))

    if wet:  # patchy: water lies longer in some places than others
        film = _smoothstep(-0.3, 0.3, _fbm(rng, size, 3, 3) + float(rng.uniform(-0.2, 0.6)))[..., None]
        grey = albedo.mean(axis=2, keepdims=True)
        albedo = np.clip(grey + (1 + 0.4 * film) * (albedo - grey), 0, 1) * (1 - float(rng.uniform(0.25, 0.45)) * film)
        strength, sharpness = float(rng.uniform(0.2, 0.5)) * film[..., 0], float(rng.uniform(60, 200))
    else:
        strength, sharpness = surface.gloss, 12.0
    spec = strength * cv2.pow(np.clip(_dot(half, gx, gy) * inv_norm, 0, 1), sharpness) * (lit > 0)

    ambient = float(rng.uniform(0.25, 0.45))
    sky = ambient * _ambient_occlusion(h)
    image = albedo * (sky[..., None] * _SKY_COLOUR + (1 - ambient) * lit[..., None] * _SUN_COLOUR)
    image += spec[..., None] * _SUN_COLOUR
    if wet:  # the film mirrors the sky, more towards the far (top) edge where the view is more grazing
        image += float(rng.uniform(0.04, 0.16)) * film * (1.2 - _coords(size)[1])[..., None] * _SKY_COLOUR
    return image


def _dot(direction: np.ndarray, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
    """direction . (-gx, -gy, 1): the unnormalised surface normal of height slopes gx, gy."""
    dx, dy, dz = (float(v) for v in direction)
    return dz - gx * dx - gy * dy


def _self_shadow(h: np.ndarray, sun: np.ndarray) -> np.ndarray:
    """Soft shadows stones cast on their neighbours: a pixel is shadowed when the surface a short
    way towards the sun rises above the sun ray."""
    size = h.shape[0]
    across = float(np.hypot(sun[0], sun[1]))
    towards = sun[:2] / across
    shadow = np.zeros_like(h)
    for step in (0.004, 0.01, 0.02, 0.035):  # frame widths
        shift = np.float32([[1, 0, step * size * towards[0]], [0, 1, step * size * towards[1]]])
        ahead = cv2.warpAffine(h, shift, (size, size), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                               borderMode=cv2.BORDER_REPLICATE)
        shadow = np.maximum(shadow, (ahead - h - step * float(sun[2]) / across) / 0.003)
    return np.clip(shadow, 0, 0.85)


def _ambient_occlusion(h: np.ndarray) -> np.ndarray:
    """Sky light reaching each pixel: less where it sits below its surroundings (gaps, joints)."""
    below = np.clip(cv2.GaussianBlur(h, (0, 0), 0.012 * h.shape[0]) - h, 0, None)
    return np.exp(-below / 0.01)


def _cast_shadow(rng: np.random.Generator, image: np.ndarray) -> np.ndarray:
    """Sometimes a soft shadow of foliage or a vehicle, lit only by the bluish sky."""
    if rng.random() >= 0.15:
        return image
    size = image.shape[0]
    if rng.random() < 0.5:  # dappled tree shadow
        mask = _smoothstep(-0.08, 0.08, _fbm(rng, size, 3, 3) - float(rng.uniform(-0.3, 0.3)))
    else:  # a vehicle's shadow reaching in from one side, its edge blurred by the sun's disc
        side = rng.uniform(0, 2 * np.pi)
        centre = 0.5 + 0.7 * np.array([np.cos(side), np.sin(side)])
        edge = side + np.pi / 2 + rng.normal(0, 0.3)
        mask = _polygon_mask(centre + _band(np.zeros(2), edge, rng.uniform(0.6, 1.2), 2.0), size,
                             float(rng.uniform(0.01, 0.05)) * size)
    keep = float(rng.uniform(0.35, 0.65)) * np.array([0.92, 0.97, 1.1], np.float32)
    return image * (1 - mask[..., None] * (1 - keep))


def _perspective(rng: np.random.Generator, image: np.ndarray) -> np.ndarray:
    """A forward-tilted camera: the near (bottom) edge shows a narrower strip, so textures grow
    towards the bottom; small corner jitter adds yaw and roll. Oblique shots (a street photographed
    from eye height) see the road foreshortened: the frame shows a strip squash times narrower
    than it is deep, so stones look flattened."""
    if rng.random() >= 0.8:
        return image
    size = image.shape[0]
    keystone = rng.uniform(0, 0.18)
    squash = float(rng.uniform(1.3, 2.0)) if rng.random() < 0.25 else 1.0
    near, far = 0.5 / squash * (1 - 2 * keystone), 0.5 / squash
    inward = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]])
    src = np.array([[0.5 - far, 0], [0.5 + far, 0], [0.5 + near, 1], [0.5 - near, 1]]) + inward * rng.uniform(0, 0.05, (4, 2))
    dst = np.array([[0, 0], [1, 0], [1, 1], [0, 1]])
    warp = cv2.getPerspectiveTransform((src * size).astype(np.float32), (dst * size).astype(np.float32))
    return cv2.warpPerspective(image, warp, (size, size), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)


def _expose(rng: np.random.Generator, image: np.ndarray) -> np.ndarray:
    """Auto exposure (partial: a dark road still comes out darker), white balance and colour casts
    (warm sun to cool shade, phone-camera tints), tone curve."""
    mean = float(image.mean()) + 1e-3
    target = float(np.exp(rng.uniform(np.log(0.3), np.log(0.6))))
    gain = (target / mean) ** float(rng.uniform(0.05, 0.35)) * float(np.exp(rng.uniform(np.log(0.8), np.log(1.25))))
    warmth = float(rng.uniform(-1, 1))
    balance = np.array([1 + 0.1 * warmth, 1.0, 1 - 0.12 * warmth], np.float32)
    balance *= np.exp(rng.normal(0, 0.03 if rng.random() < 0.65 else 0.07, 3)).astype(np.float32)
    # tone curve: cameras lift the mid-tones (sRGB-like gamma), so real road photos are lighter
    # and flatter than the linear render
    return cv2.pow(np.clip(image * (gain * balance), 0, 1), float(rng.uniform(0.6, 0.9)))


def _blur(rng: np.random.Generator, image: np.ndarray) -> np.ndarray:
    """Motion blur along the driving direction, or defocus, or neither."""
    size, kind = image.shape[0], rng.random()
    # Kept mild and rare: a frame smeared past recognition teaches nothing (the recogniser would be
    # fed sharp frames; real test photos are mostly sharp).
    if kind < 0.15:
        return cv2.filter2D(image, -1, _motion_kernel(rng.uniform(0.008, 0.025) * size, np.pi / 2 + rng.normal(0, 0.3)))
    if kind < 0.3:
        return cv2.GaussianBlur(image, (0, 0), float(rng.uniform(0.003, 0.009)) * size)
    return image


def _motion_kernel(length_px: float, angle: float) -> np.ndarray:
    k = int(np.ceil(length_px)) | 1
    half = 0.5 * length_px * np.array([np.cos(angle), np.sin(angle)])
    ends = np.round(((k - 1) / 2 + np.stack([-half, half])) * 16).astype(int)
    kernel = np.zeros((k, k), np.float32)
    cv2.line(kernel, tuple(ends[0]), tuple(ends[1]), 1.0, 1, cv2.LINE_AA, 4)
    return kernel / kernel.sum() if kernel.sum() > 0 else np.ones((1, 1), np.float32)


def _photo(rng: np.random.Generator, image: np.ndarray) -> np.ndarray:
    """What the photo went through before it reached the network: taken at its own (often lower)
    resolution, sensor noise there, JPEG-compressed, then resized up to the frame as folder.load_folder does."""
    size = image.shape[0]
    native = max(MIN_SIZE // 2, round(size * float(np.exp(rng.uniform(np.log(0.5), 0.0)))) if rng.random() < 0.3 else size)
    quality = int(rng.uniform(40, 95)) if rng.random() < 0.5 else None
    if native < size:
        image = cv2.resize(image, (native, native), interpolation=cv2.INTER_AREA)
    image = _sensor_noise(rng, image)
    out = np.clip(image * 255.0 + 0.5, 0, 255).astype(np.uint8)
    if quality is not None:
        out = jpeg(out, quality)
    return cv2.resize(out, (size, size), interpolation=cv2.INTER_LINEAR) if native < size else out


def jpeg(image_u8: np.ndarray, quality: int) -> np.ndarray:
    """The image after a JPEG round trip at `quality`."""
    ok, buf = cv2.imencode(".jpg", image_u8, [cv2.IMWRITE_JPEG_QUALITY, quality])
    return cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)


def _sensor_noise(rng: np.random.Generator, image: np.ndarray) -> np.ndarray:
    return image + float(np.exp(rng.uniform(np.log(0.001), np.log(0.006)))) * _white(rng, image.shape)
