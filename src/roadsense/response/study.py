"""The response recogniser's study: both models trained on the training drives, calibrated on the validation
drives, scored on the test drives (fresh realisations, at the trained speeds and at speeds never trained on).

Windows of one drive share its realisation (and, with response.roughness: class, its roughness), so they are
not independent: every interval here is over test *drives* (the per-drive accuracy's t-interval).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..suspension.intervals import interval as t_interval
from ..suspension.intervals import share_interval as interval
from . import features as F
from .. import calibration as C
from . import models as M
from .signals import SIGNALS, Drive


@dataclass
class Windows:
    feats: np.ndarray
    raw: np.ndarray
    label: np.ndarray
    drive: np.ndarray     # index into the drives list
    speed: np.ndarray


def iso_rank(cfg, names: list[str]) -> np.ndarray:
    """Each road's ISO class as a rank (A = 0, B = 1, ...): how many classes apart two predictions are."""
    return np.array([sorted(cfg.iso8608.gd_n0_m3).index(cfg.road(n).iso_class) for n in names])


def channels(cfg) -> list[int]:
    return [SIGNALS.index(s) for s in cfg.response.signals]


def windows(cfg, drives: list[Drive], signals: np.ndarray, classes: list[str], split: str, window_s: float) -> Windows:
    """The split's windows: half-overlapping for training (more windows from the same drives), disjoint otherwise."""
    fs, ch = cfg.response.sample_rate_hz, channels(cfg)
    hop = window_s / 2 if split == "train" else window_s
    parts = []
    for j, d in enumerate(drives):
        if d.split == split:
            f, r, _ = F.windows_of(signals[j], fs, window_s, hop, ch)
            parts.append((f, r, np.full(len(f), classes.index(d.road)), np.full(len(f), j), np.full(len(f), d.speed_m_s)))
    return Windows(*(np.concatenate(p) for p in zip(*parts)))


def fit(cfg, kind: str, train: Windows, n_classes: int, progress=None):
    r = cfg.response
    if kind == "linear":
        return M.fit_linear(train.feats, train.label, n_classes, r.l2, r.seed)
    return M.fit_cnn(train.raw, train.label, n_classes, r.cnn_epochs, r.cnn_batch_size, r.cnn_lr, r.seed, progress)


def inputs(kind: str, w: Windows) -> np.ndarray:
    return w.feats if kind == "linear" else w.raw


@dataclass
class Scored:
    model: object
    temperature: float
    logits: np.ndarray     # on the test windows
    test: Windows

    @property
    def prob(self) -> np.ndarray:
        """Calibrated test probabilities."""
        return C.softmax(self.logits, self.temperature)

    @property
    def raw_prob(self) -> np.ndarray:
        """Before temperature scaling."""
        return C.softmax(self.logits)


def train_and_score(cfg, kind: str, split_windows: dict[str, Windows], n_classes: int, progress=None) -> Scored:
    model = fit(cfg, kind, split_windows["train"], n_classes, progress)
    val = split_windows["val"]
    t = C.temperature(M.logits(model, inputs(kind, val)), val.label, independent=len(np.unique(val.drive)))
    test = split_windows["test"]
    return Scored(model, t, M.logits(model, inputs(kind, test)), test)


def per_drive_accuracy(s: Scored) -> pd.DataFrame:
    frame = pd.DataFrame({"drive": s.test.drive, "speed_m_s": s.test.speed,
                          "correct": (s.prob.argmax(1) == s.test.label).astype(float)})
    return frame.groupby(["drive", "speed_m_s"], as_index=False)["correct"].mean()


def summary(s: Scored, cfg, confidence: float, iso_rank: np.ndarray) -> dict:
    """Accuracy (window share, and its interval over test drives), at the speeds never trained on, ECE before
    and after scaling, and the largest distance in ISO classes between prediction and truth."""
    pred = s.prob.argmax(1)
    drives = per_drive_accuracy(s)
    unseen = drives["speed_m_s"].isin(cfg.response.test_speeds_m_s)
    mean, lo, hi = interval(drives["correct"], confidence)
    umean, ulo, uhi = interval(drives.loc[unseen, "correct"], confidence)
    ece, _ = C.reliability(s.prob, s.test.label)
    raw_ece, _ = C.reliability(s.raw_prob, s.test.label)
    w_unseen = np.isin(s.test.speed, cfg.response.test_speeds_m_s)
    return {"accuracy": float((pred == s.test.label).mean()), "accuracy_drive_mean": mean, "accuracy_lo": lo,
            "accuracy_hi": hi, "accuracy_unseen_speeds": float((pred[w_unseen] == s.test.label[w_unseen]).mean()),
            "accuracy_unseen_lo": ulo, "accuracy_unseen_hi": uhi, "accuracy_unseen_drive_mean": umean,
            "ece": ece, "ece_uncalibrated": raw_ece, "temperature": s.temperature,
            "max_class_distance": int(np.abs(iso_rank[pred] - iso_rank[s.test.label]).max()),
            "n_test_windows": int(len(pred)), "n_test_drives": int(len(drives))}


def paired_difference(a: Scored, b: Scored, confidence: float) -> tuple[float, float, float]:
    """a's accuracy minus b's, per test drive (the same windows), with its t-interval over drives."""
    da, db = per_drive_accuracy(a), per_drive_accuracy(b)
    return t_interval(da["correct"].to_numpy() - db["correct"].to_numpy(), confidence)


def by_speed(s: Scored, cfg, confidence: float) -> pd.DataFrame:
    rows = []
    for speed, g in per_drive_accuracy(s).groupby("speed_m_s"):
        m, lo, hi = interval(g["correct"], confidence)
        rows.append({"speed_m_s": speed, "trained": speed in cfg.response.speeds_m_s, "accuracy": m, "lo": lo,
                     "hi": hi, "n_drives": len(g)})
    return pd.DataFrame(rows)


def confusion(s: Scored, classes: list[str]) -> pd.DataFrame:
    n = len(classes)
    m = np.zeros((n, n), dtype=int)
    np.add.at(m, (s.test.label, s.prob.argmax(1)), 1)
    return pd.DataFrame(m, index=pd.Index(classes, name="true"), columns=classes).reset_index()


def predictions(s: Scored, drives: list[Drive], classes: list[str]) -> pd.DataFrame:
    frame = pd.DataFrame({"drive_seed": [drives[j].seed for j in s.test.drive], "road": [classes[k] for k in s.test.label],
                          "speed_m_s": s.test.speed, "predicted": [classes[k] for k in s.prob.argmax(1)]})
    for k, c in enumerate(classes):
        frame[f"p_{c}"] = s.prob[:, k]
    return frame
