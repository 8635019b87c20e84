"""The few-shot read-out (vision/head.py): the block and C chosen by cross-validation on the labelled photos alone,
its probabilities as scikit-learn's, saved and loaded unchanged, and the texture statistics it reads."""

import numpy as np
import pytest
import torch

from roadsense import config
from roadsense.calibration import log_probs, rescaled, temperature
from roadsense.io import InputError
from roadsense.vision import head
from roadsense.vision.train import build_classifier

CLASSES = ["asphalt", "cement", "gravel", "pebble"]


def _blocks(n_per_class, seed, informative=1, k=4):
    """Three blocks of statistics; only block `informative` (0-based) tells the classes apart."""
    rng = np.random.default_rng(seed)
    y = np.repeat(np.arange(k), n_per_class)
    blocks = [rng.normal(size=(len(y), 6)) for _ in range(3)]
    blocks[informative][:, :k] += 4.0 * np.eye(k)[y]
    return blocks, y


def test_fit_chooses_the_block_that_tells_the_roads_apart_and_reads_new_photos():
    train, y = _blocks(10, seed=0)
    h = head.fit([train], y, CLASSES, ["identity"], cs=[0.1, 1.0, 10.0], folds=5, seed=3)
    assert h.block == 2 and len(h.cv) == 9
    best = max(r["accuracy"] for r in h.cv if r["block"] == 2)
    assert best > max(r["accuracy"] for r in h.cv if r["block"] != 2) and best >= 0.9
    test, yt = _blocks(25, seed=1)
    p = h.probabilities([test])
    assert p.shape == (100, 4) and np.allclose(p.sum(1), 1, atol=1e-5)
    assert (p.argmax(1) == yt).mean() >= 0.9
    again = head.fit([train], y, CLASSES, ["identity"], cs=[0.1, 1.0, 10.0], folds=5, seed=3)
    assert again == h                                      # deterministic


def test_the_temperature_is_the_one_that_fits_the_chosen_candidates_out_of_fold_probabilities():
    """Calibration without photos to spare: each labelled photo's probabilities from the folds it was held out of
    (the chosen block and C), one temperature fitted on them, never below 1 (where every held-out photo is right
    the NLL's optimum is T -> 0)."""
    from sklearn.model_selection import StratifiedKFold

    rng = np.random.default_rng(0)
    y = np.repeat(np.arange(4), 8)
    x = rng.normal(size=(32, 20))
    x[:, :4] += 2.0 * np.eye(4)[y]             # a weak signal in 20 dimensions: a weakly regularised fit is too sure
    train = [x]
    h = head.fit([train], y, CLASSES, ["identity"], cs=[10.0], folds=4, seed=2)
    b, oof = h.block - 1, np.zeros((len(y), 4))
    for tr, va in StratifiedKFold(4, shuffle=True, random_state=2).split(y, y):
        oof[va] = head._fitted([train[b][tr]], y[tr], CLASSES, b, h.c, ["identity"]).read([train[b][va]])
    assert h.temperature == pytest.approx(temperature(log_probs(oof), y), rel=1e-9) and h.temperature > 1.0
    clean, y_clean = _blocks(8, seed=4)       # every held-out photo right: the NLL would sharpen without limit
    assert head.fit([clean], y_clean, CLASSES, ["identity"], cs=[1.0], folds=4, seed=2).temperature == 1.0


def test_a_runaway_temperature_is_capped_and_keeps_every_photos_road(monkeypatch):
    """Nearly every held-out photo wrong would soften without limit; at the cap the probabilities still rank."""
    monkeypatch.setattr(head, "temperature", lambda logits, y: 1.3e7)
    train, y = _blocks(8, seed=4)
    h = head.fit([train], y, CLASSES, ["identity"], cs=[1.0], folds=4, seed=2)
    assert h.temperature == head.MAX_TEMPERATURE
    raw = head.Head(**{**h.__dict__, "temperature": 1.0}).probabilities([train])
    assert (h.probabilities([train]).argmax(1) == raw.argmax(1)).all()
    raw = head.Head(**{**h.__dict__, "temperature": 1.0}).probabilities([train])
    np.testing.assert_allclose(h.probabilities([train]), rescaled(raw, h.temperature), atol=1e-6)


def test_probabilities_are_scikit_learns_on_every_views_rows_averaged_over_the_views(tmp_path):
    """Two classes and four; two views of each photo: one logistic regression on both views' rows, a photo's
    probabilities the mean of its views'."""
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    for k in (2, 4):
        train, y = _blocks(8, seed=k, informative=0, k=k)
        mirror = [b + np.random.default_rng(5).normal(scale=0.3, size=b.shape) for b in train]
        h = head.fit([train, mirror], y, CLASSES[:k], ["identity", "hflip"], cs=[1.0], folds=4, seed=0)
        b = h.block - 1
        ref = make_pipeline(StandardScaler(), LogisticRegression(C=1.0, max_iter=5000)).fit(
            np.concatenate([train[b], mirror[b]]), np.tile(y, 2))
        test, _ = _blocks(5, seed=9, informative=0, k=k)
        test2 = [t + 0.2 for t in test]                        # each photo's second view
        expect = rescaled((ref.predict_proba(test[b]) + ref.predict_proba(test2[b])) / 2, h.temperature)
        np.testing.assert_allclose(h.probabilities([test, test2]), expect, atol=1e-5)
        with pytest.raises(ValueError, match="the head reads 2 views"):
            h.probabilities([test])
        h.save(tmp_path / "head.json")
        assert head.Head.load(tmp_path / "head.json") == h


def test_aligned_reads_a_shifted_and_rescaled_domain_that_the_sources_standardisation_misreads():
    """Without labels: a target whose every statistic is shifted and rescaled (another camera's gain and offset) is
    read by the source's heads once each is standardised by the target's own mean and deviation; with the source's
    standardisation the same heads misread it. C is the one best on the source's validation rows."""
    source, y = _blocks(30, seed=0)
    val, yv = _blocks(10, seed=1)
    target, yt = _blocks(20, seed=2)
    gain, offset = np.linspace(0.3, 3.0, 6), np.linspace(-8.0, 8.0, 6)
    shifted = [t * gain + offset for t in target]
    heads = head.aligned(source, y, val, yv, [shifted], CLASSES, ["identity"], cs=[0.01, 1.0])
    assert [h.block for h in heads] == [1, 2, 3] and all(h.views == ["identity"] for h in heads)
    for h, s in zip(heads, shifted):
        np.testing.assert_allclose(h.mean, s.mean(0))
        np.testing.assert_allclose(h.scale, s.std(0))
        accs = [r["accuracy"] for r in h.cv]
        assert [r["c"] for r in h.cv] == [0.01, 1.0] and h.c == h.cv[int(np.argmax(accs))]["c"]
    assert (heads[1].probabilities([shifted]).argmax(1) == yt).mean() >= 0.9       # the block that tells them apart
    p = head.ensemble(heads, [shifted])
    assert p.shape == (80, 4) and np.allclose(p.sum(1), 1, atol=1e-5) and (p.argmax(1) == yt).mean() >= 0.6
    plain = head.aligned(source, y, val, yv, [source], CLASSES, ["identity"], cs=[0.01, 1.0])[1]
    plain.mean, plain.scale = np.mean(source[1], 0).tolist(), np.std(source[1], 0).tolist()   # the source's
    assert (plain.probabilities([shifted]).argmax(1) == yt).mean() <= 0.5


def test_the_views_are_the_flips_and_quarter_turns_of_each_photo():
    a = np.arange(2 * 3 * 3 * 3).reshape(2, 3, 3, 3)
    v = head.VIEWS
    assert np.array_equal(v["hflip"](a)[1, 0, 0], a[1, 0, 2]) and np.array_equal(v["vflip"](a)[1, 0, 0], a[1, 2, 0])
    assert np.array_equal(v["rot90"](a)[0], np.rot90(a[0])) and np.array_equal(v["rot270"](v["rot90"](a)), a)


def test_a_road_with_fewer_than_two_labelled_photos_is_refused():
    train, y = _blocks(3, seed=0)
    keep = (y != 2) | (np.arange(len(y)) == 6)            # one gravel photo only
    with pytest.raises(InputError, match="at least 2 photos per road are needed to fit the read-out, gravel has 1"):
        head.fit([[b[keep] for b in train]], y[keep], CLASSES, ["identity"], [1.0], 5, 0, source="labelled")


def test_block_stats_are_each_pooled_blocks_channel_mean_and_deviation_beside_the_cnns_probabilities():
    class Rec:   # what block_stats needs of a Recogniser
        cnn = build_classifier(config.load(["preset=tiny"]).classifier, 4, 32).eval()
        device = torch.device("cpu")

        def batches(self, inputs):
            return lambda: (torch.from_numpy(inputs[lo: lo + 3]).permute(0, 3, 1, 2).float() / 255
                            for lo in range(0, len(inputs), 3))

        def autocast(self):
            return torch.autocast("cpu", enabled=False)

    rec = Rec()
    images = np.random.default_rng(0).integers(0, 256, (5, 32, 32, 3), dtype=np.uint8)
    stats = head.block_stats(rec, images)
    pools = [i for i, m in enumerate(rec.cnn.features) if isinstance(m, torch.nn.MaxPool2d)]
    assert len(stats) == len(pools) == 5
    with torch.no_grad():
        x = torch.from_numpy(images).permute(0, 3, 1, 2).float() / 255
        second = rec.cnn.features[: pools[1] + 1](x)
    expect = torch.cat([second.mean((2, 3)), second.std((2, 3), correction=0)], 1).numpy()
    np.testing.assert_allclose(stats[1], expect, rtol=1e-5, atol=1e-6)
    assert stats[0].shape == (5, 2 * rec.cnn.features[0].out_channels)
    none = head.block_stats(rec, images[:0])                   # no photos (every one skipped): no rows, same widths
    assert [s.shape for s in none] == [(0, s.shape[1]) for s in stats]
    again, probs = head.stats_and_probabilities(rec, images)   # the same pass gives the CNN's probabilities
    assert all(np.array_equal(a, b) for a, b in zip(again, stats))
    with torch.no_grad():
        np.testing.assert_allclose(probs, torch.softmax(rec.cnn(x), 1).numpy(), rtol=1e-5, atol=1e-6)
    assert head.stats_and_probabilities(rec, images[:0])[1].shape == (0, 4)
