"""The camera's auto contrast (vision/exposure.py): one mean and spread per frame, a veil undone, flat frames
capped, and a model trained the other way refused."""

import contextlib

import numpy as np
import pytest
import torch

from roadsense import config
from roadsense.io import InputError
from roadsense.vision.exposure import MAX_GAIN, MEAN, SPREAD, auto_contrast
from roadsense.vision.models import Recogniser, save_classifier
from roadsense.vision.train import build_classifier


@pytest.fixture
def frames():
    rng = np.random.default_rng(0)
    base = rng.normal(0.4, 0.12, size=(5, 48, 48, 3)) * rng.uniform(0.5, 1.5, size=(5, 1, 1, 1))
    return (np.clip(base, 0, 1) * 255 + 0.5).astype(np.uint8)


def test_each_frame_gets_the_one_mean_and_spread(frames):
    out = auto_contrast(frames)
    assert out.dtype == np.uint8 and out.shape == frames.shape
    f = out.astype(np.float64) / 255
    np.testing.assert_allclose(f.mean(axis=(1, 2, 3)), MEAN, atol=0.005)
    np.testing.assert_allclose(f.std(axis=(1, 2, 3)), SPREAD, atol=0.005)
    np.testing.assert_array_equal(auto_contrast(frames[2]), out[2])      # one frame as in a batch


def test_dead_rows_and_clipped_highlights_do_not_move_the_map_of_the_rest(frames):
    """Metered on the live values only: a frame with its top rows dead (0) and a patch clipped (255) maps its other
    rows exactly as the frame cut to them does; counted, the dead rows would darken and flatten the rest."""
    cut = frames.copy()
    cut[:, 20:24, :8] = 255
    rest = cut[:, 10:].copy()
    cut[:, :10] = 0
    np.testing.assert_array_equal(auto_contrast(cut)[:, 10:], auto_contrast(rest))


def test_a_veil_of_haze_is_undone(frames):
    """A uniform veil (the light scaled by 0.4, airlight 0.8 added) maps to within a few grey levels of the clean
    frame's map (the quantisation of the flattened frame is what is left), where the frames as they came differ by
    a third of the range."""
    veiled = (np.clip(frames / 255 * 0.4 + 0.8 * 0.6, 0, 1) * 255 + 0.5).astype(np.uint8)
    raw_gap = np.abs(veiled.astype(int) - frames).mean()
    gap = np.abs(auto_contrast(veiled).astype(int) - auto_contrast(frames)).mean()
    assert raw_gap > 60 and gap < 2.5, (raw_gap, gap)


def test_a_flat_frame_is_not_stretched_into_its_noise():
    """A frame flatter than SPREAD / MAX_GAIN gets the capped gain exactly: a checkerboard of grey 118 and 122
    (std 2/255) comes out 0.47 +- 8 x 2/255."""
    board = np.where((np.add.outer(np.arange(32), np.arange(32)) % 2)[None, :, :, None], 122, 118)
    board = np.repeat(board, 3, axis=3).astype(np.uint8)
    out = auto_contrast(board).astype(np.float64) / 255
    np.testing.assert_allclose(out.std(), MAX_GAIN * 2 / 255, atol=1 / 255)
    rng = np.random.default_rng(1)
    flat = np.clip(120 + rng.normal(0, 0.3, size=(2, 32, 32, 3)), 0, 255).astype(np.uint8)   # std ~0.002
    dead = np.zeros((1, 32, 32, 3), np.uint8)
    f_in, f_out = flat / 255, auto_contrast(flat) / 255
    assert (f_out.std(axis=(1, 2, 3)) <= MAX_GAIN * f_in.std(axis=(1, 2, 3)) + 1e-3).all()
    np.testing.assert_allclose(f_out.mean(axis=(1, 2, 3)), MEAN, atol=0.005)
    assert (auto_contrast(dead) == round(MEAN * 255)).all()                # a dead sensor: mid-grey, no nan


@pytest.mark.parametrize("trained_with", [True, False])
def test_a_model_trained_the_other_way_is_refused(tmp_path, trained_with):
    def cfg(auto):
        return config.load(["preset=tiny", "classifier.input=raw", f"data.auto_contrast={str(auto).lower()}"])
    same, other = cfg(trained_with), cfg(not trained_with)      # read params.yaml before leaving the root
    with contextlib.chdir(tmp_path):
        torch.manual_seed(0)
        save_classifier(build_classifier(same.classifier, 4, 32).eval(), ["asphalt", "cement", "gravel", "pebble"], 32,
                        "raw", trained_with)
        with pytest.raises(InputError, match=f"trained with data.auto_contrast = {trained_with} but it is {not trained_with}"):
            Recogniser(other, 0)
        frames = np.random.default_rng(2).integers(40, 200, size=(3, 32, 32, 3), dtype=np.uint8)
        recogniser = Recogniser(same, 0)
        np.testing.assert_array_equal(recogniser.cnn_inputs(frames), auto_contrast(frames) if trained_with else frames)
        assert recogniser(frames).shape == (3, 4)


def test_every_stage_that_reads_the_option_declares_it():
    """Snakemake hands a stage only the overrides of the keys it declares: a stage that reads data.auto_contrast
    (the augment stage's map, the checkpoint's flag, the recogniser's check) without declaring it would run with
    params.yaml's value under --config overrides."""
    from roadsense import dag

    for name in ("augment", "autoencoder", "classifier", "evaluate", "control", "predict", "camera"):
        assert dag._touches("data.auto_contrast=true", dag.stage_keys(dag.STAGES[name], None)), name


def test_the_augment_stage_maps_the_images_it_writes(tmp_path):
    """data.auto_contrast=true: every augmented image (both splits) is the image the run without it writes (the same
    seeds: the same draw), mapped as the recogniser's frames are; those vary in spread, the mapped ones have one."""
    from roadsense.vision.shards import ShardDataset

    from tests.conftest import copy_project, run

    proj = copy_project(tmp_path)
    over = ["preset=tiny", "data.originals_per_class=8", "augment.train_per_class=12", "augment.val_per_class=6"]
    run(["roadsense", "images", *over], proj, env={"ROADSENSE_THREADS": "1"})
    images = {}
    for auto in (True, False):
        run(["roadsense", "augment", *over, f"data.auto_contrast={str(auto).lower()}"], proj,
            env={"ROADSENSE_THREADS": "1"})
        for split in ("train", "val"):
            data = ShardDataset(proj / f"results/vision/augmented/{split}")
            images[auto, split] = np.stack([data[i][0] for i in range(len(data))])
    for split in ("train", "val"):
        raw = images[False, split]
        np.testing.assert_array_equal(images[True, split], auto_contrast(raw))
        assert np.ptp((raw / 255).std(axis=(1, 2, 3))) > 0.03