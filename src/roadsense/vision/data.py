"""Road images from the configured source, behind one interface: synthetic or a folder."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import InputError
from . import folder, synth


def load_originals(cfg, log=print) -> tuple[np.ndarray, np.ndarray, list[str], dict]:
    """images uint8 (N, S, S, 3) RGB, labels, class names and provenance metadata."""
    d = cfg.data
    if d.source == "synthetic":
        classes = list(cfg.roads)
        unknown = [c for c in classes if c not in synth.ROAD_TYPES]
        if unknown:
            raise InputError(f"data.source = synthetic renders {', '.join(synth.ROAD_TYPES)}; roads {unknown} have no "
                             "generator: point data.source at an image folder")
        images, labels = synth.generate_set(classes, d.originals_per_class, d.image_size, d.seed)
        meta = {"source": "synthetic", "iso_class": {c: synth.ISO_CLASS[c] for c in classes}, "skipped": []}
        return images, labels, classes, meta
    root = Path(d.source)
    # a class needs one original on each side of the split
    images, labels, classes, skipped = folder.load_folder(root, d.image_size, min_per_class=2,
                                                          skip_bad=d.skip_bad_files, log=log)
    return images, labels, classes, {"source": str(root.resolve()), "skipped": skipped}
