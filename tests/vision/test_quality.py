"""The camera's quality gates (vision/quality.py) and the features the feature gate reads."""

import cv2
import numpy as np
import torch

from roadsense import config
from roadsense.vision.corrupt import corrupt
from roadsense.covariance import SHRINK
from roadsense.vision.quality import FeatureGate, Gate, stats


MIX = np.random.default_rng(9).normal(size=(12, 12)) / np.sqrt(12)


def _clusters(rng, n, shift=0.0):
    """Features of three classes: correlated Gaussians (one covariance) around their means (n per class), moved by
    `shift`."""
    d, mix = len(MIX), MIX
    means = 4.0 * np.eye(3, d)
    labels = np.repeat(np.arange(3), n)
    return means[labels] + rng.normal(size=(3 * n, d)) @ mix + shift, labels


def test_feature_gate_passes_its_quantile_of_clean_features_and_refuses_features_off_every_class():
    rng = np.random.default_rng(0)
    train, labels = _clusters(rng, 2000)
    reference, _ = _clusters(rng, 1000)
    gate = FeatureGate.fit(train, labels, reference, 0.99)
    held_out, _ = _clusters(rng, 2000)
    assert 0.975 <= gate.ok(held_out).mean() <= 1.0
    moved, _ = _clusters(rng, 500, shift=3.0)   # every class moved off the training features
    assert gate.ok(moved).mean() < 0.05


def test_feature_gate_distance_is_the_mahalanobis_distance_to_the_nearest_class_under_the_shrunk_covariance():
    rng = np.random.default_rng(1)
    train, labels = _clusters(rng, 300)
    gate = FeatureGate.fit(train, labels, train, 0.5)
    means = np.stack([train[labels == k].mean(0) for k in range(3)])
    centred = train - means[labels]
    cov = centred.T @ centred / (len(train) - 3)
    cov = (1 - SHRINK) * cov + SHRINK * np.trace(cov) / len(cov) * np.eye(len(cov))
    probe = rng.normal(size=(7, train.shape[1])) * 3
    inv = np.linalg.inv(cov)
    want = np.sqrt(np.min([np.einsum("nd,de,ne->n", probe - m, inv, probe - m) for m in means], axis=0))
    np.testing.assert_allclose(gate.distance(probe), want, rtol=1e-8)


def test_feature_gate_copes_with_dead_units():
    """A feature that is always 0 (a dead ReLU) makes the sample covariance singular; shrinkage keeps it usable."""
    rng = np.random.default_rng(2)
    train, labels = _clusters(rng, 200)
    train[:, 0] = 0.0
    gate = FeatureGate.fit(train, labels, train, 0.99)
    assert np.isfinite(gate.distance(train)).all() and gate.ok(train).mean() >= 0.98


def test_image_gate_refuses_a_blacked_out_or_dark_frame_and_passes_its_clean_photos():
    rng = np.random.default_rng(3)
    clean = rng.integers(60, 200, size=(400, 16, 16, 3), dtype=np.uint8)
    gate = Gate.fit(clean, 0.0)
    assert gate.ok(clean).mean() >= 0.95
    assert not gate.ok(corrupt(clean, "blackout", 5, 0)).any() and not gate.ok(corrupt(clean, "dark", 5, 0)).any()


def test_recogniser_features_are_what_its_last_layer_reads(tmp_path, monkeypatch):
    """with_features gives __call__'s probabilities, and the last layer applied to the features gives them too."""
    from roadsense.vision.models import Recogniser, save_classifier
    from roadsense.vision.train import build_classifier

    cfg = config.load(["preset=tiny", "classifier.input=raw", "classifier.device=cpu"])
    monkeypatch.chdir(tmp_path)
    torch.manual_seed(0)
    model = build_classifier(cfg.classifier, 4, 32).eval()
    save_classifier(model, ["asphalt", "cement", "gravel", "pebble"], 32, "raw", cfg.data.auto_contrast)
    recognise = Recogniser(cfg, 0)
    images = np.random.default_rng(4).integers(0, 256, size=(70, 32, 32, 3), dtype=np.uint8)   # > one batch
    probs, feats = recognise.with_features(images)
    assert feats.shape == (70, cfg.classifier.fc_width)
    np.testing.assert_array_equal(probs, recognise(images))
    with torch.no_grad():
        again = torch.softmax(recognise.cnn.classifier[-1](torch.from_numpy(feats)), dim=1).numpy()
    np.testing.assert_allclose(again, probs, atol=1e-6)


def _textures(rng, n, level, size=32):
    """Isotropic grey textures (smoothed noise) around a brightness `level`, contrast varying photo to photo."""
    out = np.empty((n, size, size, 3), np.uint8)
    for j in range(n):
        noise = cv2.GaussianBlur(rng.normal(size=(size, size)).astype(np.float32), (0, 0), 1.0)
        grey = level + rng.uniform(0.05, 0.2) * noise / noise.std()
        out[j] = (np.clip(grey, 0, 1) * 255 + 0.5).astype(np.uint8)[..., None]
    return out


def test_anisotropy_is_zero_for_an_isotropic_texture_and_catches_blur_along_the_frame():
    rng = np.random.default_rng(5)
    clean = _textures(rng, 300, 0.5)
    aniso = stats(clean, ("anisotropy",))[:, 0]
    assert abs(np.median(aniso)) < 0.1
    stripes = np.zeros((1, 32, 32, 3), np.uint8)
    stripes[:, ::4] = 255                       # horizontal lines: all the gradient is vertical
    assert stats(stripes, ("anisotropy",))[0, 0] > 2
    gate = Gate.fit(clean, 0.0)
    blurred = corrupt(clean, "motion_blur", 3, 0)
    assert gate.ok(clean).mean() >= 0.95 and gate.ok(blurred).mean() < 0.05
    # the three other statistics do not see it: blur lowers contrast and sharpness within the clean photos' spread
    assert Gate.fit(clean, 0.0, ("brightness", "contrast", "sharpness")).ok(blurred).mean() > 0.5
