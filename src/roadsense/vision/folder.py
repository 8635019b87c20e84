"""Real road images from a folder laid out as <root>/<class>/<image>, loaded as square RGB uint8.

Decoding goes through Pillow rather than OpenCV: OpenCV decodes a truncated PNG or JPEG partly and
says nothing (the missing rows come out grey), while Pillow raises, so a damaged photo is caught
instead of silently training the CNN on half an image.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from PIL import Image, ImageFile, ImageOps, UnidentifiedImageError

from roadsense.io import InputError, one_line
from roadsense.vision.crop import Crop
from roadsense.sources import IMAGE_EXTS, class_dirs, image_files

ImageFile.LOAD_TRUNCATED_IMAGES = False  # a truncated file is an error, never a partial image
Image.MAX_IMAGE_PIXELS = None            # our own limit (ReadLimits.max_megapixels) applies, with a clear message


class BadImage(Exception):
    """A file that cannot be used as a photo; the message says why (the caller adds the path)."""


@dataclass(frozen=True)
class ReadLimits:
    min_side_px: int = 16
    max_megapixels: float = 50.0


def list_folder(root: str | Path) -> tuple[list[str], list[list[Path]]]:
    """Class names (sorted folder names of <root>/<class>/) and each class's sorted image files.

    Hidden entries (".DS_Store", ".ipynb_checkpoints") and files of other types are ignored.
    """
    root = Path(root)
    if not root.is_dir():
        raise InputError(f"{root}: expected a folder of class folders (<root>/<class>/<image>), found none")
    dirs = class_dirs(root)
    if not dirs:
        raise InputError(f"{root}: expected class folders (<root>/<class>/<image>), found none")
    files = [image_files(d) for d in dirs]
    for d, paths in zip(dirs, files):
        if not paths:
            raise InputError(f"{d}: class folder has no image files (expected {', '.join(IMAGE_EXTS)})")
    return [d.name for d in dirs], files


def read_rgb8(path: Path, limits: ReadLimits = ReadLimits()) -> np.ndarray:
    """(H, W, 3) uint8 RGB with EXIF orientation applied (grey expanded, alpha dropped, 16 bit scaled),
    or BadImage naming the problem: empty, not an image, truncated, too small, too large."""
    path = Path(path)
    if path.stat().st_size == 0:
        raise BadImage("empty file (0 bytes)")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # Pillow's warnings on odd metadata; real damage raises below
            with Image.open(path) as im:
                w, h = im.size
                if w * h > limits.max_megapixels * 1e6:
                    raise BadImage(f"{w}x{h} px = {w * h / 1e6:.1f} megapixels, over data.max_megapixels = "
                                   f"{limits.max_megapixels:g}")
                if min(w, h) < limits.min_side_px:
                    raise BadImage(f"{w}x{h} px, smaller than data.min_side_px = {limits.min_side_px} a side")
                im.load()  # decodes everything: a truncated file raises here
                im = ImageOps.exif_transpose(im)
                return _to_rgb8(im)
    except UnidentifiedImageError:
        raise BadImage("not an image Pillow can decode (wrong extension or damaged header)") from None
    except (OSError, SyntaxError, ValueError) as exc:  # truncated / corrupt data streams
        raise BadImage(f"damaged image data ({one_line(exc)})") from None


def _to_rgb8(im: Image.Image) -> np.ndarray:
    if im.mode.startswith("I"):  # 16-bit grey PNGs open as I;16 (or I): full scale 65535 -> 255
        grey = np.clip(np.rint(np.asarray(im, dtype=np.float64) / 257.0), 0, 255).astype(np.uint8)
        return np.repeat(grey[..., None], 3, axis=2)
    if im.mode == "P" and "transparency" in im.info:
        im = im.convert("RGBA")
    return np.asarray(im.convert("RGB"), dtype=np.uint8).copy()


def read_images(files: list[Path], size: int, limits: ReadLimits, skip_bad: bool,
                log: Callable[[str], object] = print, desc: str = "reading photos",
                crop: Crop = Crop()) -> tuple[np.ndarray, list[int], list[str]]:
    """Square images uint8 (n_ok, size, size, 3) of each photo's `crop` (data.crop), the indices into `files` that
    were read, and the skipped files as "path: reason". A bad file is a one-line InputError naming it unless
    `skip_bad`."""
    from tqdm import tqdm

    images = np.empty((len(files), size, size, 3), np.uint8)  # preallocated: memory peaks at the output
    ok, skipped = [], []
    for k, path in enumerate(tqdm(files, desc=desc, unit="img", mininterval=2.0, disable=len(files) < 200)):
        try:
            images[len(ok)] = crop(read_rgb8(path, limits), size)
        except BadImage as exc:
            if not skip_bad:
                raise InputError(f"{path}: {exc}; remove it or set data.skip_bad_files=true to skip it") from None
            log(f"skipping {path}: {exc}")
            skipped.append(f"{path}: {exc}")
            continue
        ok.append(k)
    return images[: len(ok)], ok, skipped


def load_folder(
    root: str | Path,
    size: int,
    min_per_class: int,
    skip_bad: bool = False,
    log: Callable[[str], object] = print,
    limits: ReadLimits = ReadLimits(),
    crop: Crop = Crop(),
) -> tuple[np.ndarray, np.ndarray, list[str], list[str]]:
    """Images uint8 (N, size, size, 3) RGB, labels int64 (index into class names), class (folder) names, and
    skipped files ("path: reason"). Each image is `crop` (default: the centred square), resized to `size`."""
    if size < 1:
        raise InputError(f"image size must be a positive number of pixels, got {size}")
    classes, files = list_folder(root)
    flat = [p for paths in files for p in paths]
    owner = np.repeat(np.arange(len(classes), dtype=np.int64), [len(p) for p in files])
    images, ok, skipped = read_images(flat, size, limits, skip_bad, log, desc=f"reading {Path(root).name}", crop=crop)
    labels = owner[ok]
    for label, name in enumerate(classes):
        usable = int((labels == label).sum())
        if usable < min_per_class:
            raise InputError(f"{Path(root) / name}: {usable} usable images, expected at least {min_per_class}")
    return images, labels, classes, skipped
