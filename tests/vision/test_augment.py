"""Table 2 augmentation: sampled ranges, what each op does to pixels, determinism, streaming counts."""

import types

import numpy as np
import pytest

from roadsense.vision.augment import (
    NEUTRAL,
    AugmentRanges,
    CameraRanges,
    apply_params,
    augment_one,
    augment_plan,
    augment_to_count,
    camera_effects,
    fig7_variants,
    inscribed_scale,
    sample_params,
)

RANGES = AugmentRanges()
SIZE = 228


@pytest.fixture
def image():
    return np.random.default_rng(0).integers(0, 256, (SIZE, SIZE, 3), dtype=np.uint8)


def _params(**changes):
    return {**NEUTRAL, **changes}


def test_sampled_values_respect_ranges_over_many_draws():
    rng = np.random.default_rng(1)
    draws = [sample_params(rng, RANGES, (SIZE, SIZE, 3)) for _ in range(500)]
    values = {key: np.array([d[key] for d in draws], dtype=float) for key in NEUTRAL}
    for key, limit in [("rotation_deg", 20), ("crop_angle_deg", 20), ("shift_x_px", 40), ("shift_y_px", 40)]:
        assert np.all(np.abs(values[key]) <= limit)
        assert values[key].min() < -0.8 * limit and values[key].max() > 0.8 * limit  # the range is used
    assert np.all((values["brightness"] >= 0.5) & (values["brightness"] <= 1.5))
    for key in ("hflip", "vflip"):
        assert 0.4 < values[key].mean() < 0.6


def test_shift_range_scales_with_image_size():
    rng = np.random.default_rng(2)
    draws = [sample_params(rng, RANGES, (57, 114, 3)) for _ in range(500)]
    shift_x, shift_y = (np.abs([d[key] for d in draws]) for key in ("shift_x_px", "shift_y_px"))
    assert 16 < shift_x.max() <= 40 * 114 / 228  # 20 px
    assert 8 < shift_y.max() <= 40 * 57 / 228  # 10 px


def test_ops_not_applied_are_neutral_and_leave_other_draws_unchanged():
    full = sample_params(np.random.default_rng(3), RANGES, (SIZE, SIZE, 3))
    only_shift = sample_params(np.random.default_rng(3), RANGES, (SIZE, SIZE, 3), ops=("shift",))
    assert only_shift == {**NEUTRAL, "shift_x_px": full["shift_x_px"], "shift_y_px": full["shift_y_px"]}
    with pytest.raises(ValueError, match="zoom"):
        sample_params(np.random.default_rng(3), RANGES, (SIZE, SIZE, 3), ops=("zoom",))


def test_neutral_params_are_identity(image):
    np.testing.assert_array_equal(apply_params(image, NEUTRAL), image)


def test_brightness_scales_the_mean_within_range(image):
    mid = np.full((32, 32, 3), 100, np.uint8)
    rng = np.random.default_rng(4)
    for _ in range(50):
        out, params = augment_one(mid, rng, RANGES, ops=("brightness",))
        assert 0.5 <= out.mean() / 100 <= 1.5
        assert abs(out.mean() - 100 * params["brightness"]) <= 0.5
    bright = apply_params(image, _params(brightness=1.5))
    np.testing.assert_array_equal(bright, np.clip(np.rint(image * 1.5), 0, 255).astype(np.uint8))  # clipped


@pytest.mark.parametrize("dx, dy", [(7, -12), (-40, 3)])
def test_integer_shift_moves_content_like_np_roll(image, dx, dy):
    out = apply_params(image, _params(shift_x_px=dx, shift_y_px=dy))
    rolled = np.roll(image, (dy, dx), axis=(0, 1))
    # compare where content moved in; the uncovered band is filled by reflection, not wrap-around
    ys = slice(max(dy, 0), SIZE + min(dy, 0))
    xs = slice(max(dx, 0), SIZE + min(dx, 0))
    np.testing.assert_array_equal(out[ys, xs], rolled[ys, xs])


def test_flips(image):
    np.testing.assert_array_equal(apply_params(image, _params(hflip=True)), image[:, ::-1])
    np.testing.assert_array_equal(apply_params(image, _params(vflip=True)), image[::-1])
    np.testing.assert_array_equal(apply_params(image, _params(hflip=True, vflip=True)), image[::-1, ::-1])


def test_rotation_and_crop_leave_no_black_corners():
    grey = np.full((SIZE, SIZE, 3), 90, np.uint8)
    for params in (_params(rotation_deg=20), _params(crop_angle_deg=-20), _params(rotation_deg=15, shift_x_px=40)):
        assert np.all(apply_params(grey, params) == 90)


def test_crop_zooms_to_the_inscribed_square():
    k = 1 / (np.cos(np.radians(20)) + np.sin(np.radians(20)))
    assert inscribed_scale(SIZE, SIZE, 0) == 1 and inscribed_scale(SIZE, SIZE, 20) == pytest.approx(k)
    # the crop rotates about the centre and zooms by 1/k: a dot 20 px from the centre ends up 20/k px away
    dot = np.zeros((SIZE, SIZE, 3), np.uint8)
    dot[113:115, 133:135] = 255  # centred on (113.5, 133.5); the image centre is (113.5, 113.5)
    ys, xs = np.nonzero(apply_params(dot, _params(crop_angle_deg=20))[..., 0] > 60)
    assert np.hypot(ys.mean() - 113.5, xs.mean() - 113.5) == pytest.approx(20 / k, abs=1.0)


def test_shape_dtype_preserved_and_deterministic_by_seed(image):
    a, pa = augment_one(image, np.random.default_rng(5), RANGES)
    b, pb = augment_one(image, np.random.default_rng(5), RANGES)
    c, _ = augment_one(image, np.random.default_rng(6), RANGES)
    assert a.shape == image.shape and a.dtype == np.uint8
    assert pa == pb and np.array_equal(a, b) and not np.array_equal(a, c)
    rect = image[:100, :60]
    assert augment_one(rect, np.random.default_rng(5), RANGES)[0].shape == rect.shape


def _small_set():
    rng = np.random.default_rng(7)
    images = rng.integers(0, 256, (10, 24, 24, 3), dtype=np.uint8)
    return images, np.repeat([0, 1, 2], [5, 3, 2])


def test_augment_to_count_streams_exact_counts_deterministically():
    images, labels = _small_set()
    stream = augment_to_count(images, labels, per_class=7, seed=8, ranges=RANGES, progress=False)
    assert isinstance(stream, types.GeneratorType)
    a = list(stream)
    b = list(augment_to_count(images, labels, per_class=7, seed=8, ranges=RANGES, progress=False))
    assert np.bincount([label for _, label in a]).tolist() == [7, 7, 7]
    assert all(x.shape == (24, 24, 3) and x.dtype == np.uint8 for x, _ in a)
    assert all(np.array_equal(x, y) and k == m for (x, k), (y, m) in zip(a, b))
    c = list(augment_to_count(images, labels, per_class=7, seed=9, ranges=RANGES, progress=False))
    assert not all(np.array_equal(x, y) for (x, _), (y, _) in zip(a, c))


def test_augment_plan_cycles_originals_and_first_copy_is_the_original():
    images, labels = _small_set()
    origins, copies = augment_plan(labels, 7, np.random.default_rng(8))
    for label in range(3):
        members = np.flatnonzero(labels == label)
        uses = np.bincount(origins, minlength=10)[members]
        assert uses.sum() == 7 and uses.max() - uses.min() <= 1  # cycled evenly
    assert sorted(origins[copies == 0]) == list(range(10))  # each original once as itself
    assert len(set(labels[origins[:6]])) > 1  # classes interleave rather than come in blocks
    stream = augment_to_count(images, labels, per_class=7, seed=8, ranges=RANGES, progress=False)
    for (image, label), origin, copy in zip(stream, origins, copies):
        assert label == labels[origin]
        assert np.array_equal(image, images[origin]) == (copy == 0)


def test_weighted_plan_shares_each_class_among_its_originals_by_weight():
    """data.real_weight: 2 real photos at weight 10 among 5 synthetic originals get 10 x their samples."""
    labels = np.array([0] * 7 + [1] * 4)
    weights = np.ones(11)
    weights[[0, 1, 7]] = 10.0
    origins, copies = augment_plan(labels, 50, np.random.default_rng(3), weights)
    counts = np.bincount(origins, minlength=11)
    assert counts[:7].sum() == counts[7:].sum() == 50
    expect = np.concatenate([50 * weights[:7] / weights[:7].sum(), 50 * weights[7:] / weights[7:].sum()])
    assert np.all(np.abs(counts - expect) < 1)                      # largest remainders: within one of the share
    for o in range(11):                                              # copies 0..n-1 of each, the original first
        assert sorted(copies[origins == o]) == list(range(counts[o]))
    same, _ = augment_plan(labels, 50, np.random.default_rng(3), np.ones(11))
    plain, _ = augment_plan(labels, 50, np.random.default_rng(3))
    assert np.array_equal(same, plain)                               # weight 1 everywhere: the unweighted plan


def test_real_originals_are_the_folder_sources_in_order():
    from roadsense.stages.vision import _from_folders

    meta = {"sources": [{"source": "synthetic", "n_images": 3}, {"source": "data/photos", "n_images": 2}]}
    assert _from_folders(meta).tolist() == [False, False, False, True, True]


def test_fig7_variants(image):
    panels = fig7_variants(image, np.random.default_rng(10), RANGES)
    assert list(panels) == ["original", "brightness", "rotation+crop", "shift"]
    assert panels["original"] is image
    assert all(p.shape == image.shape and p.dtype == np.uint8 for p in panels.values())
    assert all(not np.array_equal(panels[k], image) for k in ("brightness", "rotation+crop", "shift"))


def test_camera_realism_changes_only_variants_and_leaves_table2_draws_alone():
    images, labels = _small_set()
    run = lambda camera: list(augment_to_count(images, labels, 9, 8, RANGES, progress=False, camera=camera))
    plain, off, on = run(None), run(CameraRanges(p=0.0)), run(CameraRanges(p=1.0))
    assert all(np.array_equal(x, y) for (x, _), (y, _) in zip(plain, off))  # p = 0 is the Table 2 stream
    assert all(np.array_equal(x, y) for (x, _), (y, _) in zip(on, run(CameraRanges(p=1.0))))  # deterministic
    assert [k for _, k in on] == [k for _, k in plain]
    _, copies = augment_plan(labels, 9, np.random.default_rng(8))
    same = [np.array_equal(x, y) for (x, _), (y, _) in zip(plain, on)]
    assert all(same[i] for i in np.flatnonzero(copies == 0))  # the originals stay untouched
    assert not any(same[i] for i in np.flatnonzero(copies > 0))


def test_camera_effects_soften_detail_and_keep_shape():
    img = np.random.default_rng(1).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    out = camera_effects(img, np.random.default_rng(2), CameraRanges(p=1.0, min_scale=0.3, noise=0.0, colour=0.0))
    assert out.shape == img.shape and out.dtype == np.uint8
    detail = lambda x: np.abs(np.diff(x.astype(float), axis=1)).mean()
    assert detail(out) < 0.8 * detail(img)
    assert abs(out.mean() - img.mean()) < 8


def test_one_op_mode_gives_each_variant_one_op_and_the_same_table2_draws():
    import numpy as np

    from roadsense.vision import augment as aug

    rng = np.random.default_rng(0)
    picks = [aug.variant_ops(rng, "one") for _ in range(500)]
    assert all(len(p) == 1 for p in picks) and {p[0] for p in picks} == set(aug.OPS)
    assert aug.variant_ops(rng, "all") == aug.OPS
    images = np.random.default_rng(1).integers(0, 256, (4, 32, 32, 3), dtype=np.uint8)
    labels = np.array([0, 0, 1, 1])
    ranges = aug.AugmentRanges(reference_size=32)
    one = [x for x, _ in aug.augment_to_count(images, labels, 6, 3, ranges, progress=False, mode="one")]
    both = [x for x, _ in aug.augment_to_count(images, labels, 6, 3, ranges, progress=False, mode="all")]
    # copy 0 is the original in both modes; the variants differ (fewer ops), yet come from the same plan
    assert sum(np.array_equal(a, b) for a, b in zip(one, both)) == 4
    with pytest.raises(ValueError, match="augment mode 'some'"):
        next(aug.augment_to_count(images, labels, 6, 3, ranges, progress=False, mode="some"))
