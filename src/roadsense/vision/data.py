"""Road images from the configured sources (data.source: synthetic, photo folders, or both), behind one
interface. Every class is a road: folder classes are mapped through data.class_roads, and images of one
road from several sources (the generator's and a folder's, or two folders') form one class."""

from __future__ import annotations

import numpy as np

from ..io import InputError
from ..sources import SYNTHETIC, as_list, resolve, road_of
from . import folder, synth


def limits(cfg) -> folder.ReadLimits:
    return folder.ReadLimits(min_side_px=cfg.data.min_side_px, max_megapixels=cfg.data.max_megapixels)


def load_originals(cfg, log=print) -> tuple[np.ndarray, np.ndarray, list[str], dict]:
    """images uint8 (N, S, S, 3) RGB, labels (index into the class list), class names (roads, in the
    order of `roads`) and provenance metadata (per source: what it gave, skipped files)."""
    d, roads = cfg.data, list(cfg.roads)
    parts, meta_sources, skipped = [], [], []
    for entry in as_list(d.source):
        if entry == SYNTHETIC:
            unknown = [c for c in roads if c not in synth.ROAD_TYPES]
            if unknown:
                raise InputError(f"data.source = synthetic renders {', '.join(synth.ROAD_TYPES)}; roads {unknown} have "
                                 "no generator: point data.source at an image folder")
            images, labels = synth.generate_set(roads, d.originals_per_class, d.image_size, d.seed)
            parts.append((images, np.asarray(roads)[labels]))
            meta_sources.append({"source": SYNTHETIC, "n_images": len(labels),
                                 "iso_class": {c: synth.ISO_CLASS[c] for c in roads}})
            continue
        root = resolve(entry)
        images, labels, names, bad = folder.load_folder(root, d.image_size, min_per_class=1, skip_bad=d.skip_bad_files,
                                                        log=log, limits=limits(cfg))
        mapped = [road_of(n, d.class_roads) for n in names]
        parts.append((images, np.asarray(mapped)[labels]))
        skipped += bad
        meta_sources.append({"source": entry, "path": str(root), "n_images": len(labels),
                             "classes": dict(zip(names, mapped))})
    road_names = np.concatenate([p[1] for p in parts])
    classes = [r for r in roads if r in set(road_names.tolist())]
    if len(classes) < 2:
        raise InputError(f"data.source = {d.source}: images of {len(classes)} road(s) ({', '.join(classes)}); a "
                         "recogniser needs at least 2")
    for c in classes:
        if (road_names == c).sum() < 2:  # one original on each side of the split
            raise InputError(f"data.source: road '{c}' has {(road_names == c).sum()} usable image(s); a train/val "
                             "split needs at least 2")
    index = {c: k for k, c in enumerate(classes)}
    labels = np.fromiter((index[r] for r in road_names.tolist()), np.int64, len(road_names))
    return (np.concatenate([p[0] for p in parts]), labels, classes,
            {"source": d.source, "sources": meta_sources, "skipped": skipped})
