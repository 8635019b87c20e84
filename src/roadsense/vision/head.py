"""A read-out fitted on a few labelled photos of the target camera (few-shot): a linear model on the trained CNN's
texture statistics, in place of the CNN's own fully connected layers.

The channel means and standard deviations of a conv block's output are a texture descriptor (the first two
moments of its feature maps, as in style transfer's Gram statistics, Gatys et al. 2015). Those of the early blocks
carry from the generator's images to photos better than the features the CNN's last layer reads, and a linear
model on them needs few photos: on the dev photos (docs/benchmarks.md, "Real photos that count") 10 photos per
class read 0.74 against 0.58 for the same model on the last layer's features and 0.66 for the whole recogniser
retrained with them. Which block, and the L2 strength, are chosen by stratified k-fold cross-validation on the
labelled photos alone: the photos scored choose nothing. Deterministic (lbfgs, seeded folds)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from ..io import InputError, read_json, write_json


@torch.no_grad()
def block_stats(recogniser, inputs_u8) -> list[np.ndarray]:
    """Per conv block (after its pool), the channel means and standard deviations over the feature map of each
    CNN input (cnn_inputs' output): a list of (N, 2 × channels) arrays, block 1 first."""
    pools = [m for m in recogniser.cnn.features if isinstance(m, torch.nn.MaxPool2d)]
    out: list[list[np.ndarray]] = [[] for _ in pools]

    def keep(i):
        return lambda _m, _inp, o: out[i].append(torch.cat([o.float().mean((2, 3)), o.float().std((2, 3), correction=0)], 1)
                                                 .cpu().numpy())
    hooks = [p.register_forward_hook(keep(i)) for i, p in enumerate(pools)]
    recogniser.cnn.eval()
    try:
        for x in recogniser.batches(inputs_u8)():
            with recogniser.autocast():
                recogniser.cnn(x)
    finally:
        for h in hooks:
            h.remove()
    return [np.concatenate(o) if o else np.zeros((0, 0), np.float32) for o in out]


@dataclass
class Head:
    """Multinomial logistic regression on one block's standardised statistics."""
    classes: list[str]
    block: int                   # 1-based conv block
    c: float                     # inverse L2 strength (scikit-learn's C)
    mean: list[float]
    scale: list[float]
    coef: list[list[float]]      # (classes, features)
    intercept: list[float]
    cv: list[dict]               # every candidate: block, c, cross-validated accuracy

    def probabilities(self, stats: list[np.ndarray]) -> np.ndarray:
        x = (stats[self.block - 1] - np.asarray(self.mean)) / np.asarray(self.scale)
        z = x @ np.asarray(self.coef).T + np.asarray(self.intercept)
        z -= z.max(1, keepdims=True)
        p = np.exp(z)
        return (p / p.sum(1, keepdims=True)).astype(np.float32)

    def save(self, path: Path) -> None:
        write_json(path, asdict(self))

    @staticmethod
    def load(path: Path) -> "Head":
        return Head(**read_json(path))


def fit(stats: list[np.ndarray], y: np.ndarray, classes: list[str], cs: list[float], folds: int, seed: int,
        source: str = "the labelled photos") -> Head:
    """The block and C with the best `folds`-fold stratified cross-validated accuracy on (stats, y) (ties: the
    earlier block, then the smaller C: the simpler read-out), refitted on all of them."""
    from sklearn.linear_model import LogisticRegression
    from sklearn.model_selection import StratifiedKFold, cross_val_score
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    counts = np.bincount(y, minlength=len(classes))
    if counts.min() < 2:
        missing = [c for c, n in zip(classes, counts) if n < 2]
        raise InputError(f"{source}: at least 2 photos per road are needed to fit the read-out, "
                         f"{', '.join(f'{c} has {counts[classes.index(c)]}' for c in missing)}")
    k = int(min(folds, counts.min()))
    split = StratifiedKFold(k, shuffle=True, random_state=seed)

    def model(c):
        return make_pipeline(StandardScaler(), LogisticRegression(C=c, max_iter=5000))

    cv = [{"block": b + 1, "c": float(c), "accuracy": float(cross_val_score(model(c), stats[b], y, cv=split).mean())}
          for b in range(len(stats)) for c in sorted(cs)]
    best = max(cv, key=lambda r: r["accuracy"])      # max keeps the first of equals: earlier block, smaller C
    pipe = model(best["c"]).fit(stats[best["block"] - 1], y)
    scaler, lr = pipe[0], pipe[1]
    coef, intercept = lr.coef_, lr.intercept_
    if len(classes) == 2:   # scikit-learn keeps one row for two classes: as logits, p(second) = sigmoid(z)
        coef, intercept = np.concatenate([-coef, coef]) / 2, np.concatenate([-intercept, intercept]) / 2
    return Head(classes=list(classes), block=best["block"], c=best["c"], mean=scaler.mean_.tolist(),
                scale=scaler.scale_.tolist(), coef=coef.tolist(), intercept=intercept.tolist(), cv=cv)
