"""Table 2 augmentation (rotate, crop at a small angle, shift, brightness, flips) with OpenCV.

The geometric ops all rotate/zoom about the image centre and translate, so they compose into one
affine warp: one interpolation instead of three, and reflected borders instead of black corners.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterator

import cv2
import numpy as np
from tqdm import tqdm

from roadsense.io import InputError

OPS = ("rotate", "crop", "shift", "brightness", "flip")

# The sampled values each op owns, and their "op not applied" values.
_OP_PARAMS = {
    "rotate": ("rotation_deg",),
    "crop": ("crop_angle_deg",),
    "shift": ("shift_x_px", "shift_y_px"),
    "brightness": ("brightness",),
    "flip": ("hflip", "vflip"),
}
NEUTRAL = {
    "rotation_deg": 0.0,
    "crop_angle_deg": 0.0,
    "shift_x_px": 0.0,
    "shift_y_px": 0.0,
    "brightness": 1.0,
    "hflip": False,
    "vflip": False,
}


@dataclass(frozen=True)
class AugmentRanges:
    """Table 2 ranges; the shift is given in pixels of a reference_size image and scales with the size."""

    rotation_deg: float = 20.0  # rotate by U(-r, r)
    crop_angle_deg: float = 20.0  # rotate by U(-a, a), crop the largest inscribed rectangle, resize back
    shift_px: float = 40.0  # shift by U(-s, s) px in x and y at reference_size
    reference_size: int = 228
    brightness: float = 0.5  # multiply by U(1-b, 1+b), clip
    hflip_p: float = 0.5
    vflip_p: float = 0.5


@dataclass(frozen=True)
class CameraRanges:
    """Training-only camera realism, on top of Table 2 (not in the paper): what a photo that reaches
    the recogniser went through that a rendered image did not. Each augmented variant (never copy 0,
    the original) gets it with probability p: a resolution loss (downscale to U(min_scale, 1) of the
    frame and back up, as a small photo resized to the input is), a Gaussian blur of U(0, blur_px)
    px, per-channel colour gain U(1-c, 1+c), sensor noise of std U(0, noise) and a JPEG at quality
    U(jpeg_min, jpeg_max). Applied to the training split only, so validation measures the
    generator's own distribution."""

    p: float = 0.0
    min_scale: float = 0.4
    blur_px: float = 1.0  # at 64 px; scales with the image size
    colour: float = 0.08
    noise: float = 0.02  # of full scale
    jpeg_min: int = 30
    jpeg_max: int = 90


def camera_effects(image: np.ndarray, rng: np.random.Generator, camera: CameraRanges) -> np.ndarray:
    """One draw of CameraRanges applied to a uint8 (H, W, 3) image; a fixed number of draws per call."""
    h, w = image.shape[:2]
    scale, blur = rng.uniform(camera.min_scale, 1.0), rng.uniform(0.0, camera.blur_px) * w / 64
    gain, noise = rng.uniform(1 - camera.colour, 1 + camera.colour, 3), rng.uniform(0.0, camera.noise)
    quality, noise_seed = int(rng.integers(camera.jpeg_min, camera.jpeg_max + 1)), int(rng.integers(2**31))
    out = image
    small = (max(4, round(w * scale)), max(4, round(h * scale)))
    if small[0] < w:
        out = cv2.resize(cv2.resize(out, small, interpolation=cv2.INTER_AREA), (w, h), interpolation=cv2.INTER_LINEAR)
    if blur > 0.3:
        out = cv2.GaussianBlur(out, (0, 0), blur)
    f = out.astype(np.float32) * gain.astype(np.float32)
    f += np.random.default_rng(noise_seed).normal(0, 255 * noise, f.shape).astype(np.float32)
    out = np.clip(f + 0.5, 0, 255).astype(np.uint8)
    ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, quality])
    return cv2.imdecode(buf, cv2.IMREAD_UNCHANGED) if ok else out


def sample_params(
    rng: np.random.Generator, ranges: AugmentRanges, shape: tuple[int, ...], ops: tuple[str, ...] = OPS
) -> dict:
    """Random values for one variant of an image of `shape`; ops not in `ops` get their NEUTRAL values."""
    unknown = set(ops) - set(OPS)
    if unknown:
        raise ValueError(f"unknown augmentation ops {sorted(unknown)}; expected some of {OPS}")
    h, w = shape[:2]
    shift = ranges.shift_px / ranges.reference_size
    # Every value is drawn whatever `ops` holds, so switching an op off leaves the others' draws unchanged.
    params = {
        "rotation_deg": float(rng.uniform(-ranges.rotation_deg, ranges.rotation_deg)),
        "crop_angle_deg": float(rng.uniform(-ranges.crop_angle_deg, ranges.crop_angle_deg)),
        "shift_x_px": float(rng.uniform(-1.0, 1.0) * shift * w),
        "shift_y_px": float(rng.uniform(-1.0, 1.0) * shift * h),
        "brightness": float(rng.uniform(1.0 - ranges.brightness, 1.0 + ranges.brightness)),
        "hflip": bool(rng.random() < ranges.hflip_p),
        "vflip": bool(rng.random() < ranges.vflip_p),
    }
    for op, keys in _OP_PARAMS.items():
        if op not in ops:
            params.update({key: NEUTRAL[key] for key in keys})
    return params


def apply_params(image: np.ndarray, params: dict) -> np.ndarray:
    """The variant of `image` (uint8 (H, W, 3)) described by `params` (as from sample_params)."""
    h, w = image.shape[:2]
    out = cv2.warpAffine(
        image, _affine(params, w, h), (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101
    )
    out = cv2.convertScaleAbs(out, alpha=params["brightness"])  # saturating multiply: clips to 0..255
    if params["hflip"] or params["vflip"]:
        # cv2 flip codes: 1 horizontal, 0 vertical, -1 both
        out = cv2.flip(out, -1 if params["hflip"] and params["vflip"] else int(params["hflip"]))
    return out


def augment_one(
    image: np.ndarray, rng: np.random.Generator, ranges: AugmentRanges, ops: tuple[str, ...] = OPS
) -> tuple[np.ndarray, dict]:
    """One random variant (same shape and dtype) and the values sampled for it."""
    params = sample_params(rng, ranges, image.shape, ops)
    return apply_params(image, params), params


def _copies_per_original(weights: np.ndarray, total: int) -> np.ndarray:
    """`total` samples shared among originals in proportion to `weights` (largest remainders; ties go to the
    earlier original): equal weights give each original total // n copies, and the first total % n one more."""
    share = total * weights / weights.sum()
    counts = np.floor(share).astype(int)
    rest = total - counts.sum()
    counts[np.argsort(-(share - counts), kind="stable")[:rest]] += 1
    return counts


def augment_plan(labels: np.ndarray, per_class: int, rng: np.random.Generator,
                 weights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Origin (index into `labels`) and copy number of every sample augment_to_count yields, in order.

    Per class, the originals are shuffled and each gets a share of the `per_class` samples in proportion to its
    weight (default: all equal, so the originals are cycled); copy 0 of an original is the original itself. The
    whole plan is then shuffled so that classes interleave: shards are written in this order, and ShardDataset
    only shuffles within a shard.
    """
    labels = np.asarray(labels)
    if per_class < 1:
        raise InputError(f"per_class must be at least 1, got {per_class}")
    weights = np.ones(len(labels)) if weights is None else np.asarray(weights, float)
    origins, copies = [], []
    for label in np.unique(labels):
        members = rng.permutation(np.flatnonzero(labels == label))  # a random subset if per_class < size
        counts = _copies_per_original(weights[members], per_class)
        rounds = np.arange(counts.max())[:, None]                     # round j: every original with more than j
        take = rounds < counts[None, :]                               # copies, in the shuffled order
        origins.append(np.broadcast_to(members, take.shape)[take])
        copies.append(np.broadcast_to(rounds, take.shape)[take])
    order = rng.permutation(per_class * len(origins))
    return np.concatenate(origins)[order], np.concatenate(copies)[order]


def augment_to_count(
    images: np.ndarray,
    labels: np.ndarray,
    per_class: int,
    seed: int,
    ranges: AugmentRanges,
    progress: bool = True,
    camera: CameraRanges | None = None,
    mode: str = "all",
    weights: np.ndarray | None = None,
) -> Iterator[tuple[np.ndarray, int]]:
    """Stream exactly `per_class` (image, label) samples for each class in `labels`, one at a time.

    Choice: every original is included once, unchanged, as its first copy (so the network also sees
    undistorted real images); further copies are random variants from augment_one. The order is
    augment_plan(labels, per_class, np.random.default_rng(seed)); the same generator then draws the
    variants, so the stream is deterministic by seed. `camera` (training only) adds CameraRanges
    effects to a share of the variants, drawn from a second generator so the Table 2 draws (and
    the stream with camera=None) are unchanged. mode "all" applies every Table 2 op to each variant (Table 2
    read as one random transform); "one" applies one op per variant, chosen uniformly (as Fig. 7 shows them),
    drawn from a third generator so the Table 2 values drawn are the same in both modes. `weights` (per image)
    share each class's samples among its originals (augment_plan).
    """
    if mode not in ("all", "one"):
        raise ValueError(f"augment mode '{mode}': expected 'all' or 'one'")
    if len(images) != len(labels):
        raise ValueError(f"{len(images)} images but {len(labels)} labels")
    rng = np.random.default_rng(seed)
    origins, copies = augment_plan(labels, per_class, rng, weights)
    cam_rng, op_rng = np.random.default_rng([seed, 1]), np.random.default_rng([seed, 2])
    for origin, copy in tqdm(zip(origins, copies), total=origins.size, desc="augment", unit="img", disable=not progress):
        image = images[origin]
        if not copy:
            yield image.copy(), int(labels[origin])
            continue
        out = augment_one(image, rng, ranges, variant_ops(op_rng, mode))[0]
        if camera is not None and camera.p > 0 and cam_rng.random() < camera.p:
            out = camera_effects(out, cam_rng, camera)
        yield out, int(labels[origin])


def variant_ops(op_rng: np.random.Generator, mode: str) -> tuple[str, ...]:
    """The ops one variant gets: all of Table 2, or one of them (mode "one")."""
    return OPS if mode == "all" else (OPS[int(op_rng.integers(len(OPS)))],)


def fig7_variants(image: np.ndarray, rng: np.random.Generator, ranges: AugmentRanges) -> dict[str, np.ndarray]:
    """The panels of a Fig. 7-style figure: the original and one variant per op group."""
    groups = {"brightness": ("brightness",), "rotation+crop": ("rotate", "crop"), "shift": ("shift",)}
    return {"original": image, **{name: augment_one(image, rng, ranges, ops)[0] for name, ops in groups.items()}}


def inscribed_scale(w: int, h: int, angle_deg: float) -> float:
    """Largest k such that a centred k*w x k*h axis-aligned rectangle fits inside the w x h frame rotated
    by angle_deg. Keeping the aspect ratio means resizing the crop back does not distort; for the square
    images used here it is the largest-area inscribed rectangle, of side w / (|cos a| + |sin a|)."""
    c, s = abs(math.cos(math.radians(angle_deg))), abs(math.sin(math.radians(angle_deg)))
    return min(w / (w * c + h * s), h / (w * s + h * c))


def _affine(params: dict, w: int, h: int) -> np.ndarray:
    """Forward 2x3 matrix: rotate by rotation_deg, then rotate by crop_angle_deg and zoom so the inscribed
    rectangle fills the frame (both about the pixel centre, so they merge into one rotation), then shift."""
    centre = ((w - 1) / 2.0, (h - 1) / 2.0)
    crop = params["crop_angle_deg"]
    matrix = cv2.getRotationMatrix2D(centre, params["rotation_deg"] + crop, 1.0 / inscribed_scale(w, h, crop))
    matrix[:, 2] += (params["shift_x_px"], params["shift_y_px"])
    return matrix
