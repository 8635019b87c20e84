"""Real road images from a folder laid out as <root>/<class>/<image>, loaded as square RGB uint8."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from roadsense.io import InputError

IMAGE_EXTS = (".png", ".jpg", ".jpeg", ".bmp")

# Always 3-channel RGB (grey expanded, alpha dropped), 8 or 16 bit kept as is, EXIF orientation applied
# (IMREAD_UNCHANGED would keep alpha but ignore the orientation phone photos rely on).
_READ_FLAGS = cv2.IMREAD_COLOR_RGB | cv2.IMREAD_ANYDEPTH


def list_folder(root: str | Path) -> tuple[list[str], list[list[Path]]]:
    """Class names (sorted folder names of <root>/<class>/) and each class's sorted image files.

    Hidden entries (".DS_Store", ".ipynb_checkpoints") and files of other types are ignored.
    """
    root = Path(root)
    if not root.is_dir():
        raise InputError(f"{root}: expected a folder of class folders (<root>/<class>/<image>), found none")
    class_dirs = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
    if len(class_dirs) < 2:
        raise InputError(f"{root}: expected at least 2 class folders, found {len(class_dirs)}")
    files = [_image_files(d) for d in class_dirs]
    for d, paths in zip(class_dirs, files):
        if not paths:
            raise InputError(f"{d}: class folder has no image files (expected {', '.join(IMAGE_EXTS)})")
    return [d.name for d in class_dirs], files


def load_folder(
    root: str | Path,
    size: int,
    min_per_class: int,
    skip_bad: bool = False,
    log: Callable[[str], object] = print,
) -> tuple[np.ndarray, np.ndarray, list[str], list[str]]:
    """Images uint8 (N, size, size, 3) RGB, labels int64 (index into class names), class names, skipped files.

    Each image is center-cropped to a square, then resized to `size`. An unreadable file is an error
    unless `skip_bad`, which logs and skips it instead.
    """
    if size < 1:
        raise InputError(f"image size must be a positive number of pixels, got {size}")
    classes, files = list_folder(root)
    n_files = sum(len(paths) for paths in files)
    # Preallocated so memory peaks at the output itself, not a list of images plus their stack.
    images = np.empty((n_files, size, size, 3), np.uint8)
    labels = np.empty(n_files, np.int64)
    skipped: list[str] = []
    n = 0
    for label, (name, paths) in enumerate(zip(classes, files)):
        usable = 0
        for path in paths:
            image = _read_rgb8(path)
            if image is None:
                if not skip_bad:
                    raise InputError(f"{path}: not a readable 8/16-bit image; remove it or enable skip_bad")
                log(f"skipping unreadable image {path}")
                skipped.append(str(path))
                continue
            images[n] = _square(image, size)
            labels[n] = label
            n += 1
            usable += 1
        if usable < min_per_class:
            raise InputError(f"{Path(root) / name}: {usable} usable images, expected at least {min_per_class}")
    return images[:n], labels[:n], classes, skipped


def _image_files(folder: Path) -> list[Path]:
    return sorted(
        p for p in folder.iterdir() if p.is_file() and not p.name.startswith(".") and p.suffix.lower() in IMAGE_EXTS
    )


def _read_rgb8(path: Path) -> np.ndarray | None:
    """(H, W, 3) uint8 RGB, or None when cv2 cannot decode the file or its bit depth is not 8/16."""
    image = cv2.imread(str(path), _READ_FLAGS)
    if image is None:
        return None
    if image.dtype == np.uint16:
        return np.rint(image / 257.0).astype(np.uint8)  # 65535 -> 255
    return image if image.dtype == np.uint8 else None


def _square(image: np.ndarray, size: int) -> np.ndarray:
    """Center-crop to a square, then resize (INTER_AREA when shrinking avoids aliasing)."""
    h, w = image.shape[:2]
    side = min(h, w)
    top, left = (h - side) // 2, (w - side) // 2
    crop = image[top : top + side, left : left + side]
    interpolation = cv2.INTER_AREA if side > size else cv2.INTER_LINEAR
    return cv2.resize(crop, (size, size), interpolation=interpolation)
