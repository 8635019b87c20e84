"""How the few-shot read-out (vision/head.py, `roadsense predict --labelled`) compares with the variants it was
chosen over, on a folder of labelled photos (default: the dev photos) and a project's trained models.

Per split, k photos per class are drawn as `sim_to_real.py --parts head` draws them (the first k of each class's
seeded permutation; the photos after the first --kmax are scored), and each variant is fitted on the k and scored
on the rest:

  last layer        logistic regression (C = 1, standardised) on the features the CNN's last layer reads
  block 1..5        the same on one conv block's texture statistics, each photo read once
  head, 1 view      the head as `predict --labelled` fits it (block and C cross-validated), each photo read once
  head, 5 views     the same, each photo also as its mirror images and quarter turns (predict.head_views' default)
  untrained, 1 view the head on a CNN of freshly initialised weights (the same autoencoder): what the synthetic
                    training is worth
  blocks 2+3        the head on blocks 2 and 3's statistics side by side (one candidate block), 5 views
  raw, 1 view       the head on the photos as they are, not decoded by the autoencoder (--raw-sizes: at the
                    model's size and larger; the conv blocks read any size, and their statistics are means)

    python benchmarks/head_variants.py --project /tmp/r      # a project where the default preset's vision ran

Prints one line per variant and k: the mean accuracy over the splits and each split's.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np
from sim_to_real import permutations

from roadsense import config
from roadsense.sources import class_dirs, image_files, road_of
from roadsense.testing import REPO

DEV = REPO.parent / "shared/data/pavement-photos-dev"
ALL_VIEWS = ["identity", "hflip", "vflip", "rot90", "rot270"]


def _linear(x_train, y_train, x_test):
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    return make_pipeline(StandardScaler(), LogisticRegression(C=1.0, max_iter=5000)).fit(x_train, y_train).predict(x_test)


def _raw_stats(rec, files, px, cfg) -> list[np.ndarray]:
    """The photos' block statistics read at `px` a side, not decoded by the autoencoder: the CNN's fully connected
    layers (which need the model's size) are swapped for a stand-in while the conv blocks run."""
    import torch

    from roadsense.vision.crop import from_cfg
    from roadsense.vision.data import limits
    from roadsense.vision.folder import read_images
    from roadsense.vision.exposure import auto_contrast
    from roadsense.vision.head import block_stats

    class Blocks(torch.nn.Module):
        def __init__(self, n):
            super().__init__()
            self.out = torch.nn.Linear(1, n)     # block_stats reads the class count from the last Linear

        def forward(self, x):
            return torch.zeros(len(x), self.out.out_features)

    images = read_images(files, px, limits(cfg), False, print, desc=f"reading at {px} px", crop=from_cfg(cfg.data))[0]
    fc = rec.cnn.classifier
    rec.cnn.classifier = Blocks(len(rec.classes))
    try:
        # not decoded (block_stats does not decode), but mapped as every frame the recogniser reads is
        return block_stats(rec, auto_contrast(images) if rec.auto_contrast else images)
    finally:
        rec.cnn.classifier = fc


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--project", type=Path, required=True, help="a project whose results/ hold the trained models")
    ap.add_argument("--folder", type=Path, default=DEV, help="<class>/<photo> folder (default: %(default)s)")
    ap.add_argument("--few", default="10,50", help="labelled photos per class")
    ap.add_argument("--kmax", type=int, default=50, help="photos per class never scored")
    ap.add_argument("--splits", type=int, default=5)
    ap.add_argument("--raw-sizes", default="", help="raw-input variants' photo sides, px (e.g. 64,128; none by default)")
    args = ap.parse_args()
    from roadsense.vision.crop import from_cfg
    from roadsense.vision.data import limits
    from roadsense.vision.folder import read_images
    from roadsense.vision.head import fit, view_stats
    from roadsense.vision.models import Recogniser
    from roadsense.vision.train import build_classifier

    folder = args.folder.resolve()
    cfg = config.load(["preset=default"], params_file=REPO / "params.yaml")
    os.chdir(args.project)
    rec = Recogniser(cfg, cfg.classifier.seed)
    classes = rec.classes
    per_class = {d.name: image_files(d) for d in class_dirs(folder)}
    files = [f for fs in per_class.values() for f in fs]
    images, ok, _ = read_images(files, rec.image_size, limits(cfg), False, print, desc="reading", crop=from_cfg(cfg.data))
    if len(ok) != len(files):
        raise SystemExit(f"{folder}: {len(files) - len(ok)} photos could not be read")
    y = np.array([classes.index(road_of(c, cfg.data.class_roads, classes)) for c, fs in per_class.items() for _ in fs])
    index = {f: i for i, f in enumerate(files)}
    stats = view_stats(rec, images, ALL_VIEWS)
    last = rec.with_features(images)[1]
    trained_cnn = rec.cnn
    rec.cnn = build_classifier(cfg.classifier, len(classes), rec.image_size).to(rec.device).eval()
    untrained = view_stats(rec, images, ["identity"])
    rec.cnn = trained_cnn
    pair = [[np.concatenate([s[1], s[2]], 1)] for s in stats]
    raw = {int(px): _raw_stats(rec, files, int(px), cfg) for px in args.raw_sizes.split(",") if px}
    variants = {"last layer": None, **{f"block {b + 1}": b for b in range(len(stats[0]))},
                "head, 1 view": "one", "head, 5 views": "all", "untrained, 1 view": "untrained",
                "blocks 2+3": "pair", **{f"raw {px} px, 1 view": f"raw{px}" for px in raw}}
    pc = cfg.predict
    for k in [int(k) for k in args.few.split(",")]:
        if k > args.kmax:
            raise SystemExit(f"--few {k} is more than --kmax {args.kmax}: the labelled photos would be scored")
        accs: dict[str, list[float]] = {v: [] for v in variants}
        for drawn in permutations(per_class, args.splits):
            tr, te = [], []
            for perm in drawn.values():
                tr += [index[f] for f in perm[:k]]
                te += [index[f] for f in perm[args.kmax:]]
            tr, te = np.array(tr), np.array(te)
            for name, how in variants.items():
                if how is None:
                    pred = _linear(last[tr], y[tr], last[te])
                elif isinstance(how, int):
                    pred = _linear(stats[0][how][tr], y[tr], stats[0][how][te])
                else:
                    src, views = {"one": (stats[:1], ALL_VIEWS[:1]), "all": (stats, ALL_VIEWS),
                                  "untrained": (untrained, ALL_VIEWS[:1]), "pair": (pair, ALL_VIEWS),
                                  **{f"raw{px}": ([r], ALL_VIEWS[:1]) for px, r in raw.items()}}[how]
                    head = fit([[b[tr] for b in s] for s in src], y[tr], classes, views, pc.head_c, pc.head_folds,
                               pc.seed)
                    pred = head.probabilities([[b[te] for b in s] for s in src]).argmax(1)
                accs[name].append(float((pred == y[te]).mean()))
        for name, a in accs.items():
            print(f"{k:3d} per class  {name:18s} mean {np.mean(a):.4f} over {len(a)} splits "
                  f"({', '.join(f'{x:.3f}' for x in a)})", flush=True)


if __name__ == "__main__":
    main()
