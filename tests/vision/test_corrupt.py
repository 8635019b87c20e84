"""The camera's corruptions: each is what it says (darker, hazier, blurred along the driving direction, covered,
clipped, dead rows), grows with severity, keeps the frame's shape and type, and is the same for a seed."""

import numpy as np
import pytest

from roadsense.vision.corrupt import CORRUPTIONS, SEVERITIES, corrupt


@pytest.fixture(scope="module")
def frames():
    rng = np.random.default_rng(0)
    base = rng.integers(40, 200, (3, 64, 64, 3)).astype(np.uint8)
    base[:, ::8] = 230                                   # horizontal stripes: what a vertical blur smears
    return base


@pytest.fixture(scope="module")
def smooth():
    """Photos with structure at every scale (so a longer blur always changes more): noise at 4 to 64 px."""
    import cv2

    rng = np.random.default_rng(1)
    out = np.zeros((3, 64, 64, 3), np.float32)
    for cells in (4, 8, 16, 64):
        out += np.stack([cv2.resize(rng.random((cells, cells, 3)).astype(np.float32), (64, 64)) for _ in range(3)])
    return (out / 4 * 200 + 25).astype(np.uint8)


@pytest.mark.parametrize("kind, size", [(k, 64) for k in CORRUPTIONS]
                         + [("motion_blur", 32)])      # its kernel scales with the frame: at 32 px 1 and 2 were one
def test_each_corruption_grows_with_severity_and_is_reproducible(smooth, kind, size):
    import cv2

    frames = smooth if size == 64 else np.stack([cv2.resize(f, (size, size), interpolation=cv2.INTER_AREA)
                                                 for f in smooth])
    change = []
    for sev in SEVERITIES:
        out = corrupt(frames, kind, sev, seed=3)
        assert out.shape == frames.shape and out.dtype == np.uint8
        np.testing.assert_array_equal(out, corrupt(frames, kind, sev, seed=3))
        change.append(np.abs(out.astype(float) - frames).mean())
    assert all(b > a for a, b in zip(change, change[1:])), change
    assert change[0] > 1.0


def test_each_corruption_does_what_it_says(frames):
    x = frames.astype(float)
    assert corrupt(frames, "dark", 5, 0).mean() < 0.15 * x.mean()
    fog = corrupt(frames, "fog", 5, 0).astype(float)
    assert fog.std() < 0.35 * x.std() and abs(fog.mean() - 0.8 * 255) < 40           # flat, light grey
    blur = corrupt(frames, "motion_blur", 3, 0).astype(float)
    rows, cols = np.abs(np.diff(blur, axis=1)).mean(), np.abs(np.diff(blur, axis=2)).mean()
    assert rows < 0.5 * np.abs(np.diff(x, axis=1)).mean() and cols > 0.3 * np.abs(np.diff(x, axis=2)).mean()
    dirt = corrupt(frames, "dirt", 3, 0)
    covered = (dirt.max(axis=3) < 40).mean()
    assert 0.15 < covered < 0.45                                                       # ~30 % under mud
    over = corrupt(frames, "overexposure", 5, 0)
    assert (over == 255).mean() > 0.8
    black = corrupt(frames, "blackout", 2, 0)
    assert (black[:, :26] == 0).all() and (black[:, 26:] == frames[:, 26:]).all()     # 40 % of the rows dead
    assert (corrupt(frames, "blackout", 5, 0) == 0).all()


def test_unknown_corruption_or_severity_is_refused(frames):
    with pytest.raises(ValueError, match="corruption 'rain'"):
        corrupt(frames, "rain", 1, 0)
    with pytest.raises(ValueError, match="severity 6"):
        corrupt(frames, "fog", 6, 0)
