"""bf16 against fp32 inference on a trained project: the decode stage's path (autoencoder, uint8) and the
CNN's evaluation at each precision, on that project's augmented validation images. Needs a project (or
copy) where the default DAG ran through evaluate (results/vision/augmented/val, results/vision/autoencoder/
model.pt, results/classifier/model.pt trained on decoded input). Prints the accuracy of every
(decode precision, CNN precision) pair; the fp32/fp32 one should match the project's
results/classifier/metrics.json. The CNN is built from this checkout's params.yaml (same classifier
width / fc_width as the project's). Training in bf16 is measured by benchmarks/recognition_sweep.py.

    python benchmarks/precision_inference.py <project> [--threads 2]
"""

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from roadsense import config, paths
from roadsense.vision.shards import ShardDataset
from roadsense.vision.torch_utils import setup
from roadsense.vision.train import decode_stream, predict


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("project", type=Path)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    os.environ["ROADSENSE_THREADS"] = str(args.threads)
    from roadsense.vision.models import load_autoencoder, load_classifier

    cfg = config.load(["classifier.device=cpu"])   # this checkout's: its CNN shape must be the project's
    os.chdir(args.project)                           # results/ paths are relative
    device = setup(cfg.classifier.seed, "cpu")
    ae = load_autoencoder(device)
    cnn, classes, _ = load_classifier(cfg, device)
    val = ShardDataset(paths.AUG_VAL)
    stored = json.loads(Path(paths.CLASSIFIER_METRICS).read_text())["accuracy"]
    print(f"{args.project}: {len(val)} validation images of {val.image_shape}, {len(classes)} classes; "
          f"stored accuracy {stored:.4f}")
    for dec in ("fp32", "bf16"):
        t0 = time.perf_counter()
        pairs = list(decode_stream(ae, val, 256, device, dec))
        dec_s = time.perf_counter() - t0
        images, labels = np.stack([p[0] for p in pairs]), np.array([p[1] for p in pairs])
        decoded = _Memory(images, labels)
        for prec in ("fp32", "bf16"):
            t0 = time.perf_counter()
            probs, y = predict(cnn, decoded, cfg.classifier.batch_size, device, prec)
            acc = float((probs.argmax(1) == y).mean())
            print(f"decode {dec} ({dec_s:.1f} s), CNN {prec} ({time.perf_counter() - t0:.1f} s): accuracy {acc:.4f}",
                  flush=True)


class _Memory:
    """In-memory stand-in for a ShardDataset (just what train.predict reads)."""

    def __init__(self, images, labels):
        self.images, self.labels = images, labels

    def batches(self, batch_size, shuffle=False):
        for lo in range(0, len(self.labels), batch_size):
            yield self.images[lo: lo + batch_size], self.labels[lo: lo + batch_size]


if __name__ == "__main__":
    main()
