"""Covariance estimates shared by the camera's feature gate (vision/quality.py) and the response recogniser's
unlike-training check (response/features.py)."""

from __future__ import annotations

import numpy as np

SHRINK = 0.1   # toward the mean variance: dead ReLU units (and few windows per feature) make the sample one singular


def shrunk(cov: np.ndarray) -> np.ndarray:
    """cov moved SHRINK of the way toward its mean variance times the identity (invertible, as estimated)."""
    return (1 - SHRINK) * cov + SHRINK * np.trace(cov) / len(cov) * np.eye(len(cov))
