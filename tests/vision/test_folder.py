"""load_folder / list_folder on a hand-made folder of mixed image formats."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from roadsense.io import InputError
from roadsense.vision.folder import list_folder, load_folder


def _write(path: Path, image: np.ndarray) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), image)
    return path


@pytest.fixture
def root(tmp_path: Path) -> Path:
    """asphalt: colour png, grey jpg, RGBA png; gravel: 16-bit png, small bmp; plus files to ignore."""
    root = tmp_path / "roads"
    colour = np.zeros((40, 60, 3), np.uint8)
    colour[..., 0] = 255  # pure blue in cv2's BGR
    _write(root / "asphalt" / "a_colour.png", colour)
    _write(root / "asphalt" / "b_grey.jpg", np.full((50, 50), 128, np.uint8))
    rgba = np.zeros((30, 30, 4), np.uint8)
    rgba[..., 2], rgba[..., 3] = 200, 255  # red, opaque
    _write(root / "asphalt" / "c_rgba.png", rgba)
    _write(root / "gravel" / "a_16bit.png", np.full((64, 48, 3), 65535, np.uint16))
    _write(root / "gravel" / "b_small.bmp", np.full((8, 12, 3), 50, np.uint8))
    (root / "gravel" / "notes.txt").write_text("not an image")
    (root / "gravel" / ".hidden.png").write_bytes(b"ignored")
    return root


def _corrupt(root: Path) -> Path:
    bad = root / "gravel" / "c_corrupt.png"
    bad.write_bytes(np.random.default_rng(0).bytes(500))
    return bad


def test_list_folder_sorted_classes_and_image_files(root):
    classes, files = list_folder(root)
    assert classes == ["asphalt", "gravel"]
    assert [p.name for p in files[0]] == ["a_colour.png", "b_grey.jpg", "c_rgba.png"]
    assert [p.name for p in files[1]] == ["a_16bit.png", "b_small.bmp"]


def test_load_folder_shapes_dtype_and_conversions(root):
    images, labels, classes, skipped = load_folder(root, size=16, min_per_class=2)
    assert images.shape == (5, 16, 16, 3) and images.dtype == np.uint8
    assert labels.dtype == np.int64 and labels.tolist() == [0, 0, 0, 1, 1]
    assert classes == ["asphalt", "gravel"] and skipped == []
    np.testing.assert_array_equal(images[0], np.broadcast_to([0, 0, 255], (16, 16, 3)))  # BGR file -> RGB
    assert np.all(np.abs(images[1].astype(int) - 128) <= 2)  # grey jpg -> 3 equal channels
    np.testing.assert_array_equal(images[2], np.broadcast_to([200, 0, 0], (16, 16, 3)))  # alpha dropped
    assert np.all(images[3] == 255)  # 16-bit full scale -> 255
    assert np.all(images[4] == 50)  # enlarged from 8x12


def test_center_crop_before_resize(tmp_path):
    wide = np.zeros((10, 30, 3), np.uint8)
    wide[:, 10:20] = 255  # white centre square, black sides that the crop must remove
    _write(tmp_path / "a" / "x.png", wide)
    _write(tmp_path / "b" / "x.png", wide)
    images, *_ = load_folder(tmp_path, size=5, min_per_class=1)
    assert np.all(images == 255)


def test_corrupt_file_is_an_error_naming_it(root):
    _corrupt(root)
    with pytest.raises(InputError, match="c_corrupt.png"):
        load_folder(root, size=16, min_per_class=1)


def test_skip_bad_skips_logs_and_returns_the_file(root):
    bad = _corrupt(root)
    logged = []
    images, labels, _, skipped = load_folder(root, size=16, min_per_class=2, skip_bad=True, log=logged.append)
    assert skipped == [str(bad)]
    assert len(logged) == 1 and str(bad) in logged[0]
    assert len(images) == len(labels) == 5


def test_too_few_usable_images_per_class(root):
    _corrupt(root)
    with pytest.raises(InputError, match="gravel.*2 usable images, expected at least 3"):
        load_folder(root, size=16, min_per_class=3, skip_bad=True, log=lambda _: None)


def test_empty_class_folder(root):
    (root / "pebble").mkdir()
    (root / "pebble" / "readme.txt").write_text("no images here")
    with pytest.raises(InputError, match="pebble.*no image files"):
        list_folder(root)


def test_one_class_folder(tmp_path):
    _write(tmp_path / "only" / "x.png", np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(InputError, match="at least 2 class folders, found 1"):
        load_folder(tmp_path, size=4, min_per_class=1)


def test_missing_root_or_file_as_root(tmp_path):
    with pytest.raises(InputError, match="missing"):
        list_folder(tmp_path / "missing")
    (tmp_path / "file.png").write_bytes(b"")
    with pytest.raises(InputError, match="file.png"):
        list_folder(tmp_path / "file.png")
