"""A read-out fitted on a few labelled photos of the target camera (few-shot): a linear model on the trained CNN's
texture statistics, in place of the CNN's own fully connected layers.

The channel means and standard deviations of a conv block's output are a texture descriptor (the first two
moments of its feature maps, as in style transfer's Gram statistics, Gatys et al. 2015). Those of the early blocks
carry from the generator's images to photos better than the features the CNN's last layer reads, and a linear
model on them needs few photos: on the dev photos (docs/benchmarks.md, "Real photos that count") 10 photos per
class read the rest 0.765 (0.716 without the views below), against 0.58 for the same model on the last layer's
features and 0.645-0.66 for the whole recogniser retrained with them. Which block, and the L2 strength, are
chosen by stratified k-fold cross-validation on the labelled photos alone: the photos scored choose nothing.
Deterministic (lbfgs, seeded folds).

Views (predict.head_views): each photo is also read as its mirror images and quarter turns (the flips and
rotations of Table 2's augmentation; a road surface has no preferred orientation in a square crop): every view of a
labelled photo is a training sample, and a photo's probabilities are the mean over its views (in the
cross-validation too, whose folds split photos, never one photo's views).

Without labels (`predict --adapt stats`, aligned()): one head per block fitted on the generator's training
originals, each with the target photos' own mean and deviation in place of the originals' (each domain
standardised by itself, as AdaBN does inside the network, here on the read-out's inputs); a photo's probabilities
the mean over the blocks' heads. It assumes the target photos hold a mix of roads like the training's."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from ..calibration import log_probs, rescaled, temperature
from ..io import InputError, read_json, write_json


@torch.no_grad()
def stats_and_probabilities(recogniser, inputs_u8, progress: bool = False, desc: str = "texture statistics"
                            ) -> tuple[list[np.ndarray], np.ndarray]:
    """Per conv block (after its pool), the channel means and standard deviations over the feature map of each
    CNN input (cnn_inputs' output): a list of (N, 2 × channels) arrays, block 1 first; and the CNN's class
    probabilities of the same pass (as Recogniser.probabilities gives them)."""
    from tqdm import tqdm

    from .models import BATCH

    layers = list(recogniser.cnn.features)
    pools = [m for m in layers if isinstance(m, torch.nn.MaxPool2d)]
    widths = [[m.out_channels for m in layers[:layers.index(p)] if isinstance(m, torch.nn.Conv2d)][-1] for p in pools]
    out: list[list[np.ndarray]] = [[np.zeros((0, 2 * w), np.float32)] for w in widths]   # no photos: no rows
    n_classes = [m for m in recogniser.cnn.modules() if isinstance(m, torch.nn.Linear)][-1].out_features
    probs = [np.zeros((0, n_classes), np.float32)]

    def keep(i):
        def hook(_m, _inp, o):
            o = o.float()
            out[i].append(torch.cat([o.mean((2, 3)), o.std((2, 3), correction=0)], 1).cpu().numpy())
        return hook
    hooks = [p.register_forward_hook(keep(i)) for i, p in enumerate(pools)]
    recogniser.cnn.eval()
    try:
        for x in tqdm(recogniser.batches(inputs_u8)(), desc=desc, unit="batch", disable=not progress,
                      total=-(-len(inputs_u8) // BATCH), mininterval=2.0):
            with recogniser.autocast():
                logits = recogniser.cnn(x)
            probs.append(torch.softmax(logits.float(), dim=1).cpu().numpy())
    finally:
        for h in hooks:
            h.remove()
    return [np.concatenate(o) for o in out], np.concatenate(probs)


def block_stats(recogniser, inputs_u8, progress: bool = False) -> list[np.ndarray]:
    """stats_and_probabilities' statistics alone."""
    return stats_and_probabilities(recogniser, inputs_u8, progress)[0]


VIEWS = {"identity": lambda a: a, "hflip": lambda a: a[:, :, ::-1], "vflip": lambda a: a[:, ::-1],
         "rot90": lambda a: np.rot90(a, 1, (1, 2)), "rot270": lambda a: np.rot90(a, 3, (1, 2))}


def view_stats(recogniser, images_u8, views: list[str], identity=None) -> list[list[np.ndarray]]:
    """block_stats of each view of uint8 photos (N, S, S, 3) of the model's size, through cnn_inputs: [view][block].
    `identity`: the photos' own block_stats when the caller has them (that view is not read again)."""
    def stats(v):
        if v == "identity" and identity is not None:
            return identity
        return block_stats(recogniser, recogniser.cnn_inputs(np.ascontiguousarray(VIEWS[v](images_u8))))
    return [stats(v) for v in views]


MAX_TEMPERATURE = 100.0   # a bound, not a fit: see fit()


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
    cv: list[dict]               # every candidate: block, c, accuracy (cross-validated; aligned(): on validation)
    views: list[str]
    temperature: float = 1.0     # >= 1, fitted on the chosen candidate's out-of-fold probabilities (fit)
    auto_contrast: bool = False  # read through a recogniser of data.auto_contrast = true (its statistics differ)

    @property
    def cv_accuracy(self) -> float:
        """The chosen candidate's cross-validated accuracy (the best of the candidates: optimistic)."""
        return max(r["accuracy"] for r in self.cv)

    def probabilities(self, stats: list[list[np.ndarray]]) -> np.ndarray:
        """Class probabilities from view_stats(..., self.views): the mean over the views."""
        if len(stats) != len(self.views):
            raise ValueError(f"the head reads {len(self.views)} views ({', '.join(self.views)}), given {len(stats)}")
        return self.read([s[self.block - 1] for s in stats])

    def read(self, xs: list[np.ndarray]) -> np.ndarray:
        """The mean over views of the logistic regression's probabilities, at the head's temperature; xs: [view]
        (N, D) of the head's block."""
        def one(x):
            z = (x - np.asarray(self.mean)) / np.asarray(self.scale)
            z = z @ np.asarray(self.coef).T + np.asarray(self.intercept)
            p = np.exp(z - z.max(1, keepdims=True))
            return p / p.sum(1, keepdims=True)
        p = np.mean([one(x) for x in xs], axis=0)
        return (p if self.temperature == 1.0 else rescaled(p, self.temperature)).astype(np.float32)

    def fields(self) -> dict:
        """What save writes: auto_contrast only when on (a head of the images as they come is saved as before)."""
        out = asdict(self)
        if not out["auto_contrast"]:
            del out["auto_contrast"]
        return out

    def save(self, path: Path) -> None:
        write_json(path, self.fields())

    @staticmethod
    def load(path: Path) -> "Head":
        return Head.checked(read_json(path))

    @staticmethod
    def checked(fields: dict) -> "Head":
        """A head from its saved fields; ValueError (one line) where its parts do not fit together (a file edited
        by hand or cut short)."""
        h = Head(**fields)
        k, d = len(h.classes), len(h.mean)
        unknown = [v for v in h.views if v not in VIEWS]
        if not h.views or unknown:
            raise ValueError(f"views {h.views}: expected one or more of {', '.join(VIEWS)}")
        if not (isinstance(h.block, int) and h.block >= 1):
            raise ValueError(f"block {h.block!r}: expected a conv block number from 1")
        if len(h.scale) != d or np.shape(h.coef) != (k, d) or len(h.intercept) != k:
            raise ValueError(f"{k} roads and {d} statistics need coef {k} x {d}, scale {d} and intercept {k}; got "
                             f"coef {' x '.join(map(str, np.shape(h.coef)))}, scale {len(h.scale)}, intercept "
                             f"{len(h.intercept)}")
        if not h.temperature > 0:
            raise ValueError(f"temperature {h.temperature!r}: expected > 0")
        return h


def save_all(heads: list[Head], path: Path) -> None:
    """Several heads read together (aligned()'s): {"heads": [...]}."""
    write_json(path, {"heads": [h.fields() for h in heads]})


def load_all(path: Path) -> list[Head]:
    """The heads of a file Head.save (one head) or save_all wrote, each checked (Head.checked)."""
    data = read_json(path)
    return [Head.checked(h) for h in data["heads"]] if "heads" in data else [Head.checked(data)]


def fit(stats: list[list[np.ndarray]], y: np.ndarray, classes: list[str], views: list[str], cs: list[float],
        folds: int, seed: int, source: str = "the labelled photos") -> Head:
    """The block and C with the best `folds`-fold stratified cross-validated accuracy on (stats, y) (stats:
    view_stats' [view][block]; ties: the earlier block, then the smaller C: the simpler read-out), refitted on all,
    its probabilities softened by the temperature (>= 1) that fits its out-of-fold probabilities best (a logistic
    regression on a few photos is overconfident on the next ones; the folds are photos it was not fitted on)."""
    from sklearn.model_selection import StratifiedKFold

    counts = np.bincount(y, minlength=len(classes))
    if counts.min() < 2:
        missing = [c for c, n in zip(classes, counts) if n < 2]
        raise InputError(f"{source}: at least 2 photos per road are needed to fit the read-out, "
                         f"{', '.join(f'{c} has {counts[classes.index(c)]}' for c in missing)}")
    split = list(StratifiedKFold(int(min(folds, counts.min())), shuffle=True, random_state=seed).split(y, y))

    def out_of_fold(b, c):
        p = np.zeros((len(y), len(classes)))
        for tr, va in split:
            p[va] = _fitted([s[b][tr] for s in stats], y[tr], classes, b, c, views).read([s[b][va] for s in stats])
        return p

    oof = {(b, float(c)): out_of_fold(b, c) for b in range(len(stats[0])) for c in sorted(cs)}
    cv = [{"block": b + 1, "c": c, "accuracy": float((p.argmax(1) == y).mean())} for (b, c), p in oof.items()]
    best = max(cv, key=lambda r: r["accuracy"])      # max keeps the first of equals: earlier block, smaller C
    head = _fitted([s[best["block"] - 1] for s in stats], y, classes, best["block"] - 1, best["c"], views)
    head.cv = cv
    # Softened only: where every held-out photo is right, the out-of-fold NLL falls without limit as T -> 0, and a
    # few photos cannot say how much sharper the head should be. At most MAX_TEMPERATURE: where nearly all are
    # wrong the fit runs away too (1e7 on a toy case), and the float32 probabilities, all but uniform, could tie
    # (test_head checks the ranking kept at the bound).
    t = temperature(log_probs(oof[best["block"] - 1, best["c"]]), y)
    head.temperature = float(np.clip(t, 1.0, MAX_TEMPERATURE))
    return head


def aligned(source: list[np.ndarray], y: np.ndarray, val: list[np.ndarray], y_val: np.ndarray,
            target: list[list[np.ndarray]], classes: list[str], views: list[str], cs: list[float]) -> list[Head]:
    """Label-free read-out: per block, the head fitted on the `source` originals' statistics (block_stats'
    [block]) with the C of the best accuracy on the `val` originals (ties: the smaller), then standardised by the
    `target` photos' own statistics (view_stats' [view][block], every view's rows)."""
    heads = []
    for b in range(len(source)):
        cands = [_fitted([source[b]], y, classes, b, c, ["identity"]) for c in sorted(cs)]
        accs = [float((h.read([val[b]]).argmax(1) == y_val).mean()) for h in cands]
        head = cands[int(np.argmax(accs))]            # argmax keeps the first of equals: the smaller C
        x = np.concatenate([s[b] for s in target])
        scale = x.std(0)
        head.mean, head.scale = x.mean(0).tolist(), np.where(scale > 0, scale, 1.0).tolist()   # as StandardScaler
        head.views, head.cv = list(views), [{"block": b + 1, "c": h.c, "accuracy": a} for h, a in zip(cands, accs)]
        heads.append(head)
    return heads


def ensemble(heads: list[Head], stats: list[list[np.ndarray]]) -> np.ndarray:
    """The mean of the heads' probabilities (each head reads its own block of view_stats' [view][block])."""
    return np.mean([h.probabilities(stats) for h in heads], axis=0).astype(np.float32)


def _fitted(xs: list[np.ndarray], y: np.ndarray, classes: list[str], block: int, c: float, views: list[str]) -> Head:
    """Standardiser and logistic regression on every view's rows of one block (xs: [view] (N, D))."""
    from sklearn.linear_model import LogisticRegression
    from sklearn.preprocessing import StandardScaler

    x, labels = np.concatenate(xs), np.tile(y, len(xs))
    scaler = StandardScaler().fit(x)
    lr = LogisticRegression(C=c, max_iter=5000).fit(scaler.transform(x), labels)
    coef, intercept = lr.coef_, lr.intercept_
    if len(classes) == 2:   # scikit-learn keeps one row for two classes: as logits, p(second) = sigmoid(z)
        coef, intercept = np.concatenate([-coef, coef]) / 2, np.concatenate([-intercept, intercept]) / 2
    return Head(classes=list(classes), block=block + 1, c=float(c), mean=scaler.mean_.tolist(),
                scale=scaler.scale_.tolist(), coef=coef.tolist(), intercept=intercept.tolist(), cv=[],
                views=list(views))
