"""Synthetic road photos: determinism, shapes, the seeding contract, class separability, input checks."""

import itertools

import cv2
import numpy as np
import pytest

from roadsense.vision import synth
from roadsense.vision.synth import ISO_CLASS, ROAD_TYPES, generate_image, generate_set


def _texture_features(image: np.ndarray) -> np.ndarray:
    """Log band-pass contrast at three scales (relative to brightness) and the ratios between them."""
    grey = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY).astype(np.float32) / 255
    blur1, blur2, blur4 = (cv2.GaussianBlur(grey, (0, 0), s) for s in (1, 2, 4))
    bands = np.array([np.std(grey - blur1), np.std(blur1 - blur2), np.std(blur2 - blur4)])
    return np.log(np.concatenate([bands / (grey.mean() + 1e-3), bands[1:] / bands[:-1]]))


def _nearest_centroid_accuracy(train: np.ndarray, y_train: np.ndarray, test: np.ndarray, y_test: np.ndarray) -> float:
    mu, sd = train.mean(0), train.std(0)
    centroids = np.array([((train[y_train == c] - mu) / sd).mean(0) for c in np.unique(y_train)])
    dist = ((((test - mu) / sd)[:, None, :] - centroids[None]) ** 2).sum(-1)
    return float((dist.argmin(1) == y_test).mean())


@pytest.fixture(scope="module")
def two_sets():
    """20 images per class at 64 px from two independent seeds (train / held out)."""
    return generate_set(ROAD_TYPES, 20, 64, seed=1), generate_set(ROAD_TYPES, 20, 64, seed=2)


def test_road_types_and_iso_classes():
    assert ROAD_TYPES == ("asphalt", "cement", "gravel", "pebble")
    assert ISO_CLASS == {"asphalt": "A", "cement": "B", "gravel": "C", "pebble": "D"}


@pytest.mark.parametrize("road", ROAD_TYPES)
def test_same_seed_same_image_other_seed_differs(road):
    first = generate_image(road, 64, seed=7)
    assert np.array_equal(first, generate_image(road, 64, seed=7))
    other = generate_image(road, 64, seed=8)
    assert np.abs(first.astype(int) - other.astype(int)).mean() > 5


@pytest.mark.parametrize("size", [32, 64, 228])
def test_shape_dtype_and_range(size):
    for road in ROAD_TYPES:
        image = generate_image(road, size, seed=3)
        assert image.shape == (size, size, 3) and image.dtype == np.uint8
        assert image.std() > 3  # textured, not a flat fill
        assert (image == 255).mean() < 0.2 and (image == 0).mean() < 0.2  # not blown out or crushed


@pytest.mark.parametrize("road", ROAD_TYPES)
def test_scene_is_the_same_at_any_resolution(road):
    """A 228 px image shrunk to 32 px matches the 32 px rendering of the same seed, not another seed."""
    small = lambda img: cv2.resize(img, (32, 32), interpolation=cv2.INTER_AREA).astype(float).ravel()
    big = small(generate_image(road, 228, seed=5))
    same = generate_image(road, 32, seed=5).astype(float).ravel()
    other = generate_image(road, 32, seed=6).astype(float).ravel()
    assert np.corrcoef(big, same)[0, 1] > 0.75
    assert np.corrcoef(big, other)[0, 1] < 0.5


def test_generate_set_shapes_labels_class_major():
    images, labels = generate_set(["gravel", "asphalt"], 3, 32, seed=5)
    assert images.shape == (6, 32, 32, 3) and images.dtype == np.uint8
    assert labels.dtype == np.int64 and labels.tolist() == [0, 0, 0, 1, 1, 1]
    alone_gravel, _ = generate_set(["gravel"], 3, 32, seed=5)
    alone_asphalt, _ = generate_set(["asphalt"], 3, 32, seed=5)
    assert np.array_equal(images[:3], alone_gravel) and np.array_equal(images[3:], alone_asphalt)
    assert not np.array_equal(images[0], images[1])  # each image of a class has its own seed


def test_image_k_independent_of_n_per_class_and_other_classes():
    three, _ = generate_set(ROAD_TYPES, 3, 32, seed=11)
    five, labels = generate_set(["pebble", "cement"], 5, 32, seed=11)
    assert labels.tolist() == [0] * 5 + [1] * 5
    assert np.array_equal(three[9:12], five[0:3])  # pebble k = 0..2
    assert np.array_equal(three[3:6], five[5:8])  # cement k = 0..2
    assert not np.array_equal(generate_set(ROAD_TYPES, 1, 32, seed=12)[0], three[::3])  # the seed matters


def test_generate_set_empty():
    images, labels = generate_set(ROAD_TYPES, 0, 32, seed=0)
    assert images.shape == (0, 32, 32, 3) and labels.shape == (0,) and labels.dtype == np.int64


def test_every_pair_of_classes_differs_in_texture(two_sets):
    (images, labels), _ = two_sets
    features = np.array([_texture_features(img) for img in images])
    for a, b in itertools.combinations(range(len(ROAD_TYPES)), 2):
        fa, fb = features[labels == a], features[labels == b]
        effect = np.abs(fa.mean(0) - fb.mean(0)) / np.sqrt((fa.var(0) + fb.var(0)) / 2)
        assert effect.max() > 1.2, f"{ROAD_TYPES[a]} vs {ROAD_TYPES[b]}: effect sizes {effect.round(2)}"


def test_texture_and_tone_separate_classes_but_tone_alone_does_not(two_sets):
    """What tells the classes apart must be what tells them apart in real photos.

    This replaced "texture separates the classes but brightness does not" (sim2real, issue 9): in
    real road photos asphalt and concrete are both near-flat (~1 % fine-grain contrast at 64 px)
    and differ mainly in TONE (mean brightness ~0.36 vs ~0.68 on the tuning half of the dev
    photos), so a generator barred from using tone made them look alike and the recogniser called
    99 % of real asphalt cement. Tone is therefore allowed to order asphalt below cement, but it
    must not be a shortcut for the whole task: mean colour alone still may not tell all four
    classes apart, texture alone must still split the flat roads from the stony ones, and texture
    and tone together must separate all four.
    """
    (train, y_train), (test, y_test) = two_sets
    tex_train = np.array([_texture_features(img) for img in train])
    tex_test = np.array([_texture_features(img) for img in test])
    tone_train, tone_test = train.mean(axis=(1, 2, 3))[:, None] / 255, test.mean(axis=(1, 2, 3))[:, None] / 255
    both_train, both_test = np.hstack([tex_train, tone_train]), np.hstack([tex_test, tone_test])
    assert _nearest_centroid_accuracy(both_train, y_train, both_test, y_test) >= 0.65  # chance: 0.25
    stony_train, stony_test = (y_train >= 2).astype(int), (y_test >= 2).astype(int)  # gravel, pebble
    assert _nearest_centroid_accuracy(tex_train, stony_train, tex_test, stony_test) >= 0.8  # real: 0.96
    asphalt, cement = (ROAD_TYPES.index(r) for r in ("asphalt", "cement"))
    tone = np.concatenate([tone_train, tone_test])[:, 0]
    y = np.concatenate([y_train, y_test])
    assert tone[y == asphalt].mean() + 0.1 < tone[y == cement].mean()  # real: 0.36 vs 0.68
    colour_train, colour_test = train.mean(axis=(1, 2)), test.mean(axis=(1, 2))  # mean RGB per image
    assert _nearest_centroid_accuracy(colour_train, y_train, colour_test, y_test) <= 0.6


@pytest.mark.parametrize("call", [
    lambda: generate_image("dirt", 64, 0),
    lambda: generate_set(["asphalt", "dirt"], 2, 64, 0),
])
def test_unknown_road_names_it(call):
    with pytest.raises(ValueError, match="dirt") as err:
        call()
    assert "asphalt" in str(err.value) and "pebble" in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("size", [15, 0, -4, 32.0])
def test_bad_size_raises(size):
    with pytest.raises(ValueError, match="size"):
        generate_image("cement", size, 0)
    with pytest.raises(ValueError, match="size"):
        generate_set(["cement"], 1, size, 0)


def test_generate_set_renders_the_same_images_in_two_processes():
    from functools import partial

    from roadsense.vision.crop import Crop
    from roadsense.vision.data import scene_crop

    for render in (None, partial(scene_crop, Crop("road"))):
        one = synth.generate_set(["gravel", "asphalt"], 70, 32, 5, render=render)
        two = synth.generate_set(["gravel", "asphalt"], 70, 32, 5, render=render, workers=2)
        assert np.array_equal(one[0], two[0]) and np.array_equal(one[1], two[1])


def test_two_processes_after_opencv_ran_threaded_here_do_not_hang():
    """A process that has used OpenCV's thread pool (any earlier stage or test in it) forks the workers; setting
    their OpenCV threads inside the child hung for good. In a fresh interpreter, with a deadline."""
    import subprocess
    import sys

    code = ("import cv2, numpy as np\n"
            "from roadsense.vision import synth\n"
            "big = np.random.default_rng(0).integers(0, 255, (1500, 1500, 3), dtype=np.uint8)\n"
            "for _ in range(3): cv2.GaussianBlur(big, (31, 31), 5)\n"
            "threads = cv2.getNumThreads()\n"
            "imgs, _ = synth.generate_set(['gravel', 'asphalt'], 70, 32, 5, workers=2)\n"
            "assert cv2.getNumThreads() == threads, 'OpenCV threads not restored'\n"
            "assert imgs.shape == (140, 32, 32, 3)\n")
    import os
    import signal

    proc = subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        _, err = proc.communicate(timeout=90)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)     # the hung workers too
        proc.communicate()
        pytest.fail("generate_set(workers=2) hung after OpenCV had run threaded in the process")
    assert proc.returncode == 0, err[-2000:]
