"""Road images from the configured sources (data.source: synthetic, photo folders, or both), behind one
interface. Every class is a road: folder classes are mapped through data.class_roads, and images of one
road from several sources (the generator's and a folder's, or two folders') form one class."""

from __future__ import annotations

from functools import partial

import numpy as np

from .. import threads
from ..io import InputError
from ..sources import SYNTHETIC, as_list, resolve, road_of
from . import folder, synth
from .crop import Crop, from_cfg


def limits(cfg) -> folder.ReadLimits:
    return folder.ReadLimits(min_side_px=cfg.data.min_side_px, max_megapixels=cfg.data.max_megapixels)


def load_originals(cfg, log=print) -> tuple[np.ndarray, np.ndarray, list[str], dict]:
    """images uint8 (N, S, S, 3) RGB, labels (index into the class list), class names (roads, in the
    order of `roads`) and provenance metadata (per source: what it gave, skipped files)."""
    d, roads = cfg.data, list(cfg.roads)
    crop = from_cfg(d)
    parts, meta_sources, skipped = [], [], []
    for entry in as_list(d.source):
        if entry == SYNTHETIC:
            unknown = [c for c in roads if c not in synth.ROAD_TYPES]
            if unknown:
                raise InputError(f"data.source = synthetic renders {', '.join(synth.ROAD_TYPES)}; roads {unknown} have "
                                 "no generator: point data.source at an image folder")
            images, labels = synth.generate_set(roads, d.originals_per_class, d.image_size, d.seed,
                                                render=partial(scene_crop, crop) if d.scene else None,
                                                workers=threads.count(1))
            parts.append((images, np.asarray(roads)[labels]))
            meta_sources.append({"source": SYNTHETIC, "n_images": len(labels), "scene": d.scene,
                                 "iso_class": {c: synth.ISO_CLASS[c] for c in roads}})
            continue
        root = resolve(entry)
        images, labels, names, bad = folder.load_folder(root, d.image_size, min_per_class=1, skip_bad=d.skip_bad_files,
                                                        log=log, limits=limits(cfg), crop=crop)
        mapped = [road_of(n, d.class_roads, roads) for n in names]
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
            {"source": d.source, "crop": crop.describe(), "sources": meta_sources, "skipped": skipped})


def crop_examples(cfg, classes: list[str], max_width: int = 480) -> dict[str, np.ndarray]:
    """Per class, one whole photo as the crop takes it (the first of the first source with that class: a generator
    scene, a surface photo, or a folder's first file) shrunk to <= max_width px wide, and the crop's outline in it:
    {"<class>|frame": (H, W, 3) uint8, "<class>|outline": (4, 2) float32}, for the report's crop figure."""
    import cv2

    from .scene import generate_scene

    d, crop, out = cfg.data, from_cfg(cfg.data), {}
    for entry in as_list(d.source):
        if entry == SYNTHETIC:
            found = {}
            for c in classes:
                if c in synth.ROAD_TYPES:
                    seed = synth.image_seed(d.seed, synth.ROAD_TYPES.index(c), 0)
                    found[c] = (generate_scene(c, d.image_size, seed, crop.region) if d.scene else
                                synth.generate_image(c, d.image_size, seed))
        else:
            names, files = folder.list_folder(resolve(entry))
            found = {}
            for name, class_files in zip(names, files):
                road = road_of(name, d.class_roads, classes)
                for path in class_files:
                    try:
                        found.setdefault(road, folder.read_rgb8(path, limits(cfg)))
                        break
                    except folder.BadImage:
                        continue
        for c, frame in found.items():
            if f"{c}|frame" in out or c not in classes:
                continue
            whole = not d.scene and entry == SYNTHETIC          # a surface photo is used whole
            outline = (np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32) * frame.shape[1::-1] if whole
                       else crop.outline(*frame.shape[:2]))
            scale = min(1.0, max_width / frame.shape[1])
            if scale < 1.0:
                frame = cv2.resize(frame, (round(frame.shape[1] * scale), round(frame.shape[0] * scale)),
                                   interpolation=cv2.INTER_AREA)
            out[f"{c}|frame"], out[f"{c}|outline"] = frame, (outline * scale).astype(np.float32)
    return out


def scene_crop(crop: Crop, road: str, size: int, seed: int) -> np.ndarray:
    """`crop` of the generator's forward-view scene (render for synth.generate_set, with the crop bound)."""
    from .scene import generate_scene

    return crop(generate_scene(road, size, seed, crop.region), size)
