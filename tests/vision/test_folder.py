"""load_folder / list_folder / read_rgb8 on hand-made folders: image formats, and every kind of bad file."""

from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

from roadsense.io import InputError
from roadsense.vision.folder import BadImage, ReadLimits, list_folder, load_folder, read_rgb8

SMALL_OK = ReadLimits(min_side_px=4)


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


def test_list_folder_sorted_classes_and_image_files(root):
    classes, files = list_folder(root)
    assert classes == ["asphalt", "gravel"]
    assert [p.name for p in files[0]] == ["a_colour.png", "b_grey.jpg", "c_rgba.png"]
    assert [p.name for p in files[1]] == ["a_16bit.png", "b_small.bmp"]


def test_load_folder_shapes_dtype_and_conversions(root):
    images, labels, classes, skipped = load_folder(root, size=16, min_per_class=2, limits=SMALL_OK)
    assert images.shape == (5, 16, 16, 3) and images.dtype == np.uint8
    assert labels.dtype == np.int64 and labels.tolist() == [0, 0, 0, 1, 1]
    assert classes == ["asphalt", "gravel"] and skipped == []
    np.testing.assert_array_equal(images[0], np.broadcast_to([0, 0, 255], (16, 16, 3)))  # BGR file -> RGB
    assert np.all(np.abs(images[1].astype(int) - 128) <= 2)  # grey jpg -> 3 equal channels
    np.testing.assert_array_equal(images[2], np.broadcast_to([200, 0, 0], (16, 16, 3)))  # alpha dropped
    assert np.all(images[3] == 255)  # 16-bit full scale -> 255
    assert np.all(images[4] == 50)  # enlarged from 8x12


def test_16bit_grey_palette_and_exif_orientation(tmp_path):
    grey16 = np.full((20, 30), 32896, np.uint16)   # 32896 / 257 = 128
    _write(tmp_path / "g16.png", grey16)
    assert np.all(read_rgb8(tmp_path / "g16.png") == 128)
    pal = Image.fromarray(np.full((20, 20, 3), (10, 200, 30), np.uint8)).convert("P", palette=Image.ADAPTIVE)
    pal.save(tmp_path / "pal.png")
    assert np.all(np.abs(read_rgb8(tmp_path / "pal.png").astype(int) - (10, 200, 30)) <= 2)
    tall = np.zeros((40, 20, 3), np.uint8)
    tall[:20] = 255                                   # white top half
    exif = Image.Exif()
    exif[0x0112] = 6                                  # "rotate 90 CW to display"
    Image.fromarray(tall).save(tmp_path / "rot.jpg", exif=exif, quality=95)
    shown = read_rgb8(tmp_path / "rot.jpg")
    assert shown.shape == (20, 40, 3) and shown[:, 30:].mean() > 200 and shown[:, :10].mean() < 50  # white on the right


def test_center_crop_before_resize(tmp_path):
    wide = np.zeros((10, 30, 3), np.uint8)
    wide[:, 10:20] = 255  # white centre square, black sides that the crop must remove
    _write(tmp_path / "a" / "x.png", wide)
    _write(tmp_path / "b" / "x.png", wide)
    images, *_ = load_folder(tmp_path, size=5, min_per_class=1, limits=SMALL_OK)
    assert np.all(images == 255)


# ---------------------------------------------------------------- bad files, one maker per kind


def _encoded(ext: str, side: int = 64) -> bytes:
    rng = np.random.default_rng(1)
    ok, buf = cv2.imencode(ext, rng.integers(0, 255, (side, side, 3), dtype=np.uint8))
    assert ok
    return buf.tobytes()


def _zero_byte(path):
    path.write_bytes(b"")


def _truncated_png(path):
    path.write_bytes(_encoded(".png")[: len(_encoded(".png")) // 2])


def _truncated_jpeg(path):
    path.write_bytes(_encoded(".jpg")[: len(_encoded(".jpg")) * 2 // 3])


def _text_as_jpeg(path):
    path.write_text("this is a text file, not a photo\n")


def _one_pixel(path):
    assert cv2.imwrite(str(path), np.zeros((1, 1, 3), np.uint8))


def _huge(path):
    assert cv2.imwrite(str(path), np.zeros((7200, 7200), np.uint8))  # 51.8 MP, compresses to a few kB


BAD = {"zero.png": (_zero_byte, "empty file"), "half.png": (_truncated_png, "damaged"),
       "cut.jpg": (_truncated_jpeg, "damaged"), "notes.jpg": (_text_as_jpeg, "not an image"),
       "dot.png": (_one_pixel, "1x1 px, smaller than data.min_side_px"),
       "huge.png": (_huge, "51.8 megapixels, over data.max_megapixels = 50")}


def test_opencv_decodes_a_truncated_jpeg_silently(tmp_path):
    """Why the reader is Pillow: OpenCV hands back a partly grey image for a truncated JPEG, with no error."""
    _truncated_jpeg(tmp_path / "cut.jpg")
    assert cv2.imread(str(tmp_path / "cut.jpg")) is not None


@pytest.mark.parametrize("name", sorted(BAD))
def test_each_bad_file_is_a_one_line_error_naming_it(root, name):
    make, reason = BAD[name]
    make(root / "gravel" / name)
    with pytest.raises(BadImage, match=reason):
        read_rgb8(root / "gravel" / name)
    with pytest.raises(InputError) as err:
        load_folder(root, size=16, min_per_class=1, limits=SMALL_OK)
    msg = str(err.value)
    assert str(root / "gravel" / name) in msg and reason in msg and "\n" not in msg and "skip_bad_files" in msg


def test_skip_bad_skips_and_lists_every_bad_file(root):
    for name, (make, _) in BAD.items():
        make(root / "gravel" / name)
    logged = []
    images, labels, _, skipped = load_folder(root, size=16, min_per_class=2, skip_bad=True, log=logged.append,
                                             limits=SMALL_OK)
    assert len(images) == len(labels) == 5
    assert sorted(s.split(": ")[0] for s in skipped) == sorted(str(root / "gravel" / n) for n in BAD)
    for name, (_, reason) in BAD.items():
        assert any(name in s and reason in s for s in skipped), name
    assert len(logged) == len(BAD)


def test_too_few_usable_images_per_class(root):
    _text_as_jpeg(root / "gravel" / "c.jpg")
    with pytest.raises(InputError, match="gravel.*2 usable images, expected at least 3"):
        load_folder(root, size=16, min_per_class=3, skip_bad=True, log=lambda _: None, limits=SMALL_OK)


def test_empty_class_folder(root):
    (root / "pebble").mkdir()
    (root / "pebble" / "readme.txt").write_text("no images here")
    with pytest.raises(InputError, match="pebble.*no image files"):
        list_folder(root)


def test_no_class_folders(tmp_path):
    _write(tmp_path / "x.png", np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(InputError, match="expected class folders"):
        load_folder(tmp_path, size=4, min_per_class=1)


def test_missing_root_or_file_as_root(tmp_path):
    with pytest.raises(InputError, match="missing"):
        list_folder(tmp_path / "missing")
    (tmp_path / "file.png").write_bytes(b"")
    with pytest.raises(InputError, match="file.png"):
        list_folder(tmp_path / "file.png")
