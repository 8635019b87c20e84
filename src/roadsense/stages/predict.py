"""`roadsense predict --images DIR --out OUT`: the trained recogniser on any folder of photos.

DIR is flat (photos directly in it) or has class folders (mapped to roads through data.class_roads),
or both. A class folder of no road the recogniser knows (a surface it was never trained on) is predicted
but not scored: what the car would do there is worth seeing, and it has no right answer among the
roads. Writes OUT/predictions.csv (file under DIR, true road (empty where none), predicted road, one
probability column per road, and the road's Table 4 current when the GA results exist), OUT/metrics.json (counts;
with class folders of known roads also accuracy, macro F1 and the confusion matrix; per other folder
its predicted counts) and OUT/confusion.png. Photos go through the same reader
as data.source folders (same bad-file checks and data.skip_bad_files switch) and then exactly the
training input path (models.recognise). As a DAG stage it runs on predict.images into results/predict/.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from .. import paths
from ..io import InputError, atomic_path, file_sha256, out_folder, read_json, sha256_of, write_csv, write_json
from ..sources import IMAGE_EXTS, MAP_HINT, class_dirs, listing, resolve, road_of

if TYPE_CHECKING:
    from ..vision.head import Head

UNLABELLED = "(no class folder)"
ADAPTED_MODEL = "model_adapted.pt"   # beside the predictions: --adapt bn / tent never write over the trained model
ADAPTED_READOUT = "readout_adapted.json"   # beside the predictions: --adapt stats's heads (vision/head.py aligned)
HEAD = "head.json"                   # beside the predictions: the read-out --labelled fitted
CONFUSION_UNADAPTED, CONFUSION_CNN = "confusion_unadapted.png", "confusion_cnn.png"   # the trained CNN's own reading


def _labelled_files(root: Path, class_roads: dict[str, str], known: list[str], option: str, log=print
                    ) -> tuple[list[Path], list[str | None], list[str | None]]:
    """Every photo of `root` (given as `option`), its true road (None for loose photos at the top and in a class
    folder of no road in `known`) and the name of such a folder of another kind (None elsewhere). What is there and
    not read (files of other types, folders below the class folders) is logged, not dropped in silence."""
    files = listing(root)
    roads = {d.name: road_of(d.name, class_roads, known) for d in class_dirs(root)}   # per folder, not per photo
    truth: list[str | None] = []
    other: list[str | None] = []
    for p in files:
        road = None if p.parent == root else roads[p.parent.name]
        truth.append(road if road in known else None)
        other.append(p.parent.name if road is not None and road not in known else None)
    if not files:
        empty = [d.name for d in class_dirs(root)]
        raise InputError(f"predict: {option} {root}: no photos ({', '.join(IMAGE_EXTS)}) in it"
                         + (f" or its class folders ({', '.join(empty)})" if empty else ""))
    _log_not_read(root, option, log)
    return files, truth, other


def _log_not_read(root: Path, option: str, log) -> None:
    """One line each for the files of other types beside the photos and the folders below the class folders."""
    others = [p for d in (root, *class_dirs(root)) for p in d.iterdir()
              if p.is_file() and not p.name.startswith(".") and p.suffix.lower() not in IMAGE_EXTS]
    if others:
        kinds = sorted({p.suffix.lower() or p.name for p in others})
        log(f"predict: {option} {root}: not read: {len(others)} file(s) of other types ({', '.join(kinds)}); "
            f"photos are {', '.join(IMAGE_EXTS)}")
    deeper = [d for c in class_dirs(root) for d in class_dirs(c)]
    if deeper:
        log(f"predict: {option} {root}: not read: {len(deeper)} folder(s) below the class folders "
            f"({', '.join(d.relative_to(root).as_posix() for d in deeper[:5])}{', ...' if len(deeper) > 5 else ''}); "
            "a photo folder is <class>/<photo>")


def _table4_currents(classes: list[str]) -> dict[str, float] | None:
    """Each road's GA current (Table 4), when every recognised road has a GA result."""
    found = {c: Path(paths.fill(paths.GA_RESULT, road=c)) for c in classes}
    if not all(p.is_file() for p in found.values()):
        return None
    return {c: float(read_json(p)["best_current_a"]) for c, p in found.items()}


def run_predict(cfg, images_dir: str | Path, out_dir: str | Path, figure: str | Path | None = None, log=print,
                method: str = "none", labelled_dir: str | Path | None = None, readout: str | Path | None = None) -> dict:
    """Predict every photo of `images_dir` into `out_dir` (the figure: `figure`, default out_dir/confusion.png),
    the CNN adapted to them first when `method` (vision/adapt.py) is not none, or read out by a head fitted on the
    photos of `labelled_dir` (vision/head.py), or by the `readout` file an earlier run fitted; returns the metrics
    written. A run that stops on an error leaves `out_dir` as it was (io.out_folder)."""
    root, out = resolve(images_dir), Path(out_dir)
    if not root.is_dir():
        raise InputError(f"predict: --images {images_dir}: " + ("not a folder" if root.exists() else "no such folder"))
    if out.resolve() == root.resolve() or root.resolve() in out.resolve().parents:
        raise InputError(f"predict: --out {out} lies inside --images {images_dir}: a later run would read the "
                         "predictions' figures as photos; give a folder outside it")
    with out_folder(out, "predict: --out"):   # checked and made before the photos are read
        return _predict(cfg, root, images_dir, out, figure, log, method, labelled_dir, readout)


def _predict(cfg, root: Path, images_dir, out: Path, figure, log, method: str, labelled_dir, readout) -> dict:
    from ..plots import vision as plots
    from ..vision.head import ensemble, stats_and_probabilities, view_stats
    from ..vision.models import Recogniser
    from .vision import originals_ready

    if method != "none" and labelled_dir is not None:
        raise InputError(f"predict: --adapt {method} and --labelled are alternatives (a head is fitted on the "
                         "trained CNN's statistics); give one")
    if readout is not None and (method != "none" or labelled_dir is not None):
        raise InputError("predict: --readout applies a read-out already fitted; it goes without --adapt and --labelled")
    heads = _readout(readout) if readout is not None else None     # the read-out applied, when one is
    if method == "stats" and not originals_ready():
        raise InputError(f"predict: --adapt stats reads the training originals ({paths.ORIGINALS}); run the images "
                         "stage first")
    recogniser = Recogniser(cfg, cfg.classifier.seed)
    classes = recogniser.classes
    files, truth, other = _labelled_files(root, cfg.data.class_roads, classes, "--images", log)
    images, ok, skipped = _read(cfg, recogniser, files, root, log)
    if not ok:
        raise InputError(f"predict: --images {images_dir}: no photo could be read ({len(skipped)} bad file(s) "
                         "skipped, data.skip_bad_files)")
    files, truth, other = [files[k] for k in ok], [truth[k] for k in ok], [other[k] for k in ok]
    if method != "none" and len(files) < cfg.predict.adapt_min_images:
        raise InputError(f"predict: --adapt {method} needs at least predict.adapt_min_images = "
                         f"{cfg.predict.adapt_min_images} photos for their statistics, got {len(files)}")
    inputs = recogniser.cnn_inputs(images, progress=True)
    read_out = method == "stats" or labelled_dir is not None or heads is not None   # heads read the CNN's statistics
    if read_out:
        identity, probs = stats_and_probabilities(recogniser, inputs, progress=True, desc="recognising")
    else:
        probs = recogniser.probabilities(inputs, progress=True)
    before = probs if method != "none" or read_out else None    # the trained CNN's own reading, kept beside
    if method != "none":
        _refuse_one_road(cfg, probs, truth, recogniser.classes, method)
    head = None
    if labelled_dir is not None:
        head = _fitted_head(cfg, recogniser, labelled_dir, files, images, out, log)
        heads = [head]
    elif heads is not None:
        _refuse_other_model(recogniser, heads, identity, readout)
    if read_out:
        stats = view_stats(recogniser, images, heads[0].views if heads else cfg.predict.head_views, identity)
        if method == "stats":
            heads = _aligned(cfg, recogniser, stats, out, log)
        probs = ensemble(heads, stats)
    elif method != "none":
        probs = _adapted(cfg, recogniser, inputs, method, out, log)
    pred = probs.argmax(1)
    kinds = sorted({o for o in other if o is not None})
    if kinds:
        log(f"predict: class folder(s) {', '.join(kinds)} of no road the recogniser knows "
            f"({', '.join(classes)}): predicted, not scored ({MAP_HINT.format(folder='<folder>')})")
    stale = ((CONFUSION_UNADAPTED,) if method == "none" else ()) + (
        (ADAPTED_MODEL,) if method not in ("bn", "tent") else ()) + ((ADAPTED_READOUT,) if method != "stats" else ()) + (
        (HEAD, CONFUSION_CNN) if labelled_dir is None else ())
    for name in stale:       # an earlier run's into this folder, not this one's (removed once this run has its result)
        if readout is None or (out / name).resolve() != Path(readout).resolve():   # (but the read-out applied)
            (out / name).unlink(missing_ok=True)
    frame = pd.DataFrame({"file": [p.relative_to(root).as_posix() for p in files],
                          "true": [t or "" for t in truth], "predicted": [classes[k] for k in pred]})
    for k, c in enumerate(classes):
        frame[f"p_{c}"] = probs[:, k].round(6)
    currents = _table4_currents(classes)
    if currents is not None:
        frame["current_a"] = [currents[classes[k]] for k in pred]
    write_csv(out / "predictions.csv", frame)

    labelled = np.array([t is not None for t in truth], bool)
    y = np.array([classes.index(t) for t in np.asarray(truth, object)[labelled]], int)
    metrics: dict = {"n_images": len(files), "n_skipped": len(skipped), "skipped": skipped, "classes": classes,
                     "adapt": method, **_scores(pred, labelled, y, classes),
                     **_calibration(probs[labelled], y, camera_temperature=before is None or method in ("bn", "tent"))}
    if head is not None:
        metrics["head"] = {"labelled": str(labelled_dir), "file": str(out / HEAD), "block": head.block, "c": head.c,
                           "cv_accuracy": head.cv_accuracy, "temperature": head.temperature}
        if labelled.any():
            uncalibrated = replace(head, temperature=1.0).probabilities(stats)
            metrics["head"]["ece_uncalibrated"] = _calibration(uncalibrated[labelled], y, False)["ece"]
    if readout is not None:
        metrics["readout"] = {"file": str(readout), "heads": len(heads), "blocks": [h.block for h in heads]}
    if kinds:   # per folder of another kind: how many photos the recogniser reads as each road
        folder = np.asarray(other, object)
        metrics["other_folders"] = {name: {c: int(((folder == name) & (pred == k)).sum()) for k, c in enumerate(classes)}
                                    for name in kinds}
    figure = Path(figure or out / "confusion.png")
    title = f"Predictions on {root.name}"
    if before is not None:   # the trained recogniser's own reading, beside the adapted one or the head's
        key, name, label = (("before_head", CONFUSION_CNN, "the CNN's own read-out") if method == "none"
                            else ("before_adapt", CONFUSION_UNADAPTED, "unadapted"))
        metrics[key] = _scores(before.argmax(1), labelled, y, classes)
        plots.confusion_frame(_counts(before.argmax(1), truth, other, classes), out / name, title=f"{title}, {label}")
        title += (f", head fitted on {Path(labelled_dir).name}" if head is not None else
                  f", read out by {Path(readout).name}" if readout is not None else f", adapted ({method})")
    write_json(out / "metrics.json", metrics)
    plots.confusion_frame(_counts(pred, truth, other, classes), figure, title=title)
    return metrics


def _counts(pred, truth: list[str | None], other: list[str | None], classes: list[str]) -> pd.DataFrame:
    """Photos per (true road, a folder of another kind, or UNLABELLED; predicted road)."""
    rows = [t if t else f"{o} (not a road it knows)" if o else UNLABELLED for t, o in zip(truth, other)]
    kinds = sorted({r for r, o in zip(rows, other) if o})
    order = [c for c in classes if c in set(truth)] + kinds + ([UNLABELLED] if UNLABELLED in rows else [])
    counts = pd.DataFrame(0, index=order, columns=classes)
    for r, k in zip(rows, pred):
        counts.loc[r, classes[k]] += 1
    return counts


def _scores(pred, labelled: np.ndarray, y: np.ndarray, classes: list[str]) -> dict:
    """Predicted counts; with class folders (`labelled` photos, true class indices `y`) also accuracy, macro F1,
    recall and the confusion matrix."""
    from ..vision.evaluate import confusion, per_class_scores

    out: dict = {"predicted_counts": {c: int((pred == k).sum()) for k, c in enumerate(classes)}}
    if labelled.any():
        cm = confusion(y, pred[labelled], len(classes))
        scores = per_class_scores(cm, classes)
        present = scores["support"] > 0    # macro F1 over the classes the folder has
        out.update({"n_labelled": int(labelled.sum()), "accuracy": float((pred[labelled] == y).mean()),
                    "macro_f1": float(scores.loc[present, "f1"].mean()),
                    "confusion": {"labels": classes, "matrix": cm.tolist()},
                    "recall": {r["class"]: float(r["recall"]) for _, r in scores[present].iterrows()}})
    return out


def _calibration(probs: np.ndarray, y: np.ndarray, camera_temperature: bool = True) -> dict:
    """With class folders (the labelled photos' probabilities, their true classes): the ECE of the softmax, and
    after the camera stage's temperature (fitted on the synthetic validation photos) when that stage has run and
    the probabilities are the CNN's (`camera_temperature`): how far its calibration carries to these photos."""
    from .. import calibration as C

    if not len(y):
        return {}
    out = {"ece": C.reliability(probs, y)[0]}
    if camera_temperature and Path(paths.CAMERA_METRICS).is_file():
        t = float(read_json(paths.CAMERA_METRICS)["temperature"])
        out |= {"temperature": t, "ece_calibrated": C.reliability(C.rescaled(probs, t), y)[0]}
    return out


ONE_ROAD = "adaptation needs a mix of roads (a folder of one road is normalised into another)"


def _refuse_one_road(cfg, probs: np.ndarray, truth: list[str | None], classes: list[str], method: str) -> None:
    """Refuses a folder whose class folders put most photos on one road (`truth`), or that the trained model reads
    as mostly one road (run_predict refuses too few): statistics of one road normalise that road's look away, and
    adaptation then hurts (docs/own-data.md)."""
    limit = cfg.predict.adapt_max_share
    known = [t for t in truth if t is not None]
    road, n = max(((c, known.count(c)) for c in classes), key=lambda x: x[1])
    if n / len(probs) > limit:
        raise InputError(f"predict: --adapt {method} refused: the class folders put {n / len(probs):.0%} of the "
                         f"photos on {road} (more than predict.adapt_max_share = {limit}); {ONE_ROAD}")
    share = np.bincount(probs.argmax(1), minlength=len(classes)) / len(probs)
    top = int(share.argmax())
    if share[top] > limit:
        raise InputError(f"predict: --adapt {method} refused: the trained model reads {share[top]:.0%} of the photos "
                         f"as {classes[top]} (more than predict.adapt_max_share = {limit}); {ONE_ROAD}")


def _aligned(cfg, recogniser, stats: list[list[np.ndarray]], out: Path, log) -> list[Head]:
    """--adapt stats: the label-free read-out (vision/head.py aligned) fitted on the project's training originals
    (C chosen on its validation originals), standardised by these photos' statistics (view_stats of
    predict.head_views), saved as out/ADAPTED_READOUT."""
    from ..vision.head import aligned, block_stats, save_all
    from .vision import originals_for

    originals, labels, meta = originals_for(recogniser)
    train, val = (np.asarray(meta[k], dtype=int) for k in ("train", "val"))

    def compute():
        return [block_stats(recogniser, recogniser.cnn_inputs(originals[i], progress=True), progress=True)
                for i in (train, val)]
    source, held = _cached_originals_stats(recogniser, compute, log)
    pc = cfg.predict
    heads = aligned(source, labels[train], held, labels[val], stats, recogniser.classes, pc.head_views, pc.head_c)
    for h in heads:
        h.auto_contrast = recogniser.auto_contrast
    save_all(heads, out / ADAPTED_READOUT)
    log(f"predict: read-out fitted on {len(train)} training originals (C per block "
        f"{', '.join(f'{h.c:g}' for h in heads)}, chosen on {len(val)} validation originals), each block standardised "
        f"by these {len(stats[0][0])} photos' statistics -> {out / ADAPTED_READOUT}")
    return heads


STATS_CACHE = "results/cache"   # the originals' block statistics for --adapt stats, one file per model and originals


def _cached_originals_stats(recogniser, compute, log) -> list[list[np.ndarray]]:
    """compute() -> [train, val] block statistics of the originals, kept under STATS_CACHE by a digest of what they
    depend on (the trained models' and the originals' bytes, the precisions): most of an --adapt stats run is
    reading the originals, and they are the same from one folder of photos to the next."""
    from .vision import ORIGINALS_FILES

    files = [paths.CNN_MODEL, *([paths.AE_MODEL] if recogniser.ae is not None else []),
             *(Path(paths.ORIGINALS, n) for n in ORIGINALS_FILES)]
    import torch

    key = sha256_of([recogniser.precision, recogniser.ae_precision, recogniser.image_size, str(recogniser.device),
                     torch.__version__, *map(file_sha256, files)])
    path = Path(STATS_CACHE, f"originals-stats-{key[:20]}.npz")
    if path.is_file():
        with np.load(path) as z:
            parts = [[z[f"{part}/{b}"] for b in range(int(z[f"{part}/blocks"]))] for part in ("train", "val")]
        log(f"predict: the originals' statistics from {path} (the same models and originals as when it was written)")
        return parts
    parts = compute()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path, ".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **{f"{part}/{b}": x for part, stats in zip(("train", "val"), parts) for b, x in enumerate(stats)},
                     **{f"{part}/blocks": len(stats) for part, stats in zip(("train", "val"), parts)})
    return parts


def _adapted(cfg, recogniser, inputs, method: str, out: Path, log) -> np.ndarray:
    """The recogniser adapted to `inputs` without labels (vision/adapt.py), saved as out/model_adapted.pt; its
    probabilities."""
    from ..vision import adapt
    from ..vision.models import save_classifier

    pc = cfg.predict
    model = recogniser.cnn
    if method == "bn":
        adapt.adabn(model, recogniser.batches(inputs), recogniser.autocast)
    else:
        gen = np.random.default_rng(pc.seed)
        adapt.tent(model, recogniser.batches(inputs, order=lambda: gen.permutation(len(inputs))),
                   recogniser.autocast, pc.tent_epochs, pc.tent_lr, log, final=recogniser.batches(inputs))
    save_classifier(model, recogniser.classes, recogniser.image_size, cfg.classifier.input, cfg.data.auto_contrast,
                    out / ADAPTED_MODEL)
    log(f"predict: adapted ({method}) on {len(inputs)} photos -> {out / ADAPTED_MODEL}")
    return recogniser.probabilities(inputs, progress=True)


def _readout(path: str | Path) -> list[Head]:
    """The heads of a read-out file: a head.json (one head) or a readout_adapted.json (several)."""
    from ..vision.head import load_all

    try:
        heads = load_all(Path(path))
    except (OSError, ValueError, TypeError, KeyError) as e:
        raise InputError(f"predict: --readout {path}: not a head.json or readout_adapted.json of roadsense predict "
                         f"({type(e).__name__}: {e})") from None
    if not heads or any(h.views != heads[0].views for h in heads):
        raise InputError(f"predict: --readout {path}: its heads read different views (or none)")
    return heads


def _refuse_other_model(recogniser, heads: list[Head], identity: list[np.ndarray], path) -> None:
    """Refuses read-out `heads` (its file: `path`) fitted on another model than `recogniser`: other roads, or
    statistics of other widths than the photos' (`identity`: their block_stats), or with the other data.auto_contrast."""
    for h in heads:
        if h.auto_contrast != recogniser.auto_contrast:
            raise InputError(f"predict: --readout {path}: fitted through a recogniser of data.auto_contrast = "
                             f"{h.auto_contrast}, {paths.CNN_MODEL} has {recogniser.auto_contrast}")
        if h.classes != list(recogniser.classes) or h.block > len(identity) or \
                len(h.mean) != identity[h.block - 1].shape[1]:
            raise InputError(f"predict: --readout {path}: fitted on another model (roads {h.classes}, block {h.block} of "
                             f"{len(h.mean)} statistics) than {paths.CNN_MODEL} (roads {recogniser.classes}, "
                             f"{len(identity)} blocks)")


def _read(cfg, recogniser, files: list[Path], root: Path, log):
    """The photos as the recogniser reads them (data.source's reader, bad-file rules and crop): read_images' result."""
    from ..vision.crop import from_cfg
    from ..vision.data import limits
    from ..vision.folder import read_images

    return read_images(files, recogniser.image_size, limits(cfg), cfg.data.skip_bad_files, log,
                       desc=f"reading {root.name}", crop=from_cfg(cfg.data))


def _digests(files: list[Path], images: np.ndarray) -> list[set[str]]:
    """Per photo, the digests of its file and of its pixels as the recogniser reads them (the same photo saved in
    another lossless format, or without its metadata, has other bytes and the same pixels)."""
    import hashlib

    return [{hashlib.sha256(f.read_bytes()).hexdigest(), hashlib.sha256(img.tobytes()).hexdigest()}
            for f, img in zip(files, images)]


def _fitted_head(cfg, recogniser, labelled_dir: str | Path, scored: list[Path], scored_images: np.ndarray, out: Path,
                 log) -> Head:
    """The head (vision/head.py) fitted on the class folders of `labelled_dir`, saved as out/HEAD; refuses photos
    outside class folders of known roads, a photo twice among them (it would sit on both sides of a fold), and any
    photo also among the `scored` ones (by content)."""
    from ..vision.head import fit, view_stats

    root = resolve(labelled_dir)
    if not root.is_dir():
        raise InputError(f"predict: --labelled {labelled_dir}: not a folder of photos")
    classes = recogniser.classes
    files, truth, _ = _labelled_files(root, cfg.data.class_roads, classes, "--labelled", log)
    loose = [f for f, t in zip(files, truth) if t is None]
    if loose:
        raise InputError(f"predict: --labelled {labelled_dir}: {loose[0].relative_to(root)} is not in a class folder "
                         f"of a road the recogniser knows ({', '.join(classes)}; data.class_roads maps folder names)")
    images, ok, _ = _read(cfg, recogniser, files, root, log)
    files = [files[k] for k in ok]
    y = np.array([classes.index(truth[k]) for k in ok], int)
    seen: dict[str, Path] = {}
    for f, digests in zip(files, _digests(files, images)):
        twin = next((seen[d] for d in digests if d in seen), None)
        if twin is not None:
            raise InputError(f"predict: --labelled {labelled_dir}: {f.relative_to(root)} and {twin.relative_to(root)} "
                             "are the same photo; keep one (a photo twice would sit on both sides of a fold)")
        seen |= dict.fromkeys(digests, f)
    twins = [(f, seen[next(iter(d & seen.keys()))]) for f, d in zip(scored, _digests(scored, scored_images))
             if d & seen.keys()]
    if twins:
        (f, twin), more = twins[0], len(twins) - 1
        raise InputError(f"predict: --labelled {labelled_dir}: {twin.relative_to(root)} is also predicted ({f})"
                         + (f", and {more} more photo(s) like it" if more else "")
                         + "; the read-out must not be fitted on the photos it is scored on")
    pc = cfg.predict
    head = fit(view_stats(recogniser, images, pc.head_views), y, classes, pc.head_views, pc.head_c, pc.head_folds,
               pc.seed, source=f"predict: --labelled {labelled_dir}")
    head.auto_contrast = recogniser.auto_contrast
    head.save(out / HEAD)
    log(f"predict: head fitted on {len(y)} labelled photos: block {head.block}, C {head.c:g}, its cross-validated "
        f"accuracy {head.cv_accuracy:.3f} (the best of {len(head.cv)} candidates: optimistic), temperature "
        f"{head.temperature:.2f} (fitted on its out-of-fold probabilities) -> {out / HEAD}")
    return head


def summary(metrics: dict) -> str:
    head = f"{metrics['n_images']} photo{'s' if metrics['n_images'] != 1 else ''}"
    if "accuracy" in metrics:
        head += f", accuracy {metrics['accuracy']:.4f}, macro F1 {metrics['macro_f1']:.4f} on {metrics['n_labelled']} in class folders"
        if "ece_calibrated" in metrics:
            head += f", ECE {metrics['ece']:.3f} ({metrics['ece_calibrated']:.3f} at the camera's temperature)"
        if "before_adapt" in metrics:
            head += f" (adapted: {metrics['adapt']}; unadapted {metrics['before_adapt']['accuracy']:.4f})"
        if "before_head" in metrics:
            by = (f"head on block {metrics['head']['block']}" if "head" in metrics
                  else f"read out by {metrics['readout']['file']}")
            head += f" ({by}; the CNN's own read-out {metrics['before_head']['accuracy']:.4f})"
    if "other_folders" in metrics:
        n = sum(sum(c.values()) for c in metrics["other_folders"].values())
        head += f"; {n} in folders of no road it knows ({', '.join(metrics['other_folders'])}), not scored"
    return head + (f"; {metrics['n_skipped']} skipped" if metrics["n_skipped"] else "")


def cli(cfg, images: str | None = None, out: str | None = None, adapt: str | None = None,
        labelled: str | None = None, readout: str | None = None) -> None:
    """`roadsense predict`: --images/--out/--adapt/--labelled/--readout, by default predict.images into
    results/predict/ (the DAG stage, whose figure goes to reports/figures/) adapted as predict.adapt says, read out
    by a head on predict.labelled when set; logged as a `predict` MLflow run."""
    from ..run_record import stage_run

    images = images or cfg.predict.images
    if not images:
        raise InputError("predict: no photos given; pass --images DIR (or set predict.images)")
    figure = None if out else paths.FIG_PREDICT_CONFUSION
    out = out or str(Path(paths.PREDICTIONS).parent)
    adapt = adapt or cfg.predict.adapt
    labelled = labelled or cfg.predict.labelled
    params = {**cfg.subtree("predict", "data.class_roads"), "images": images, "predict.adapt": adapt,
              "predict.labelled": labelled, "readout": readout}
    with stage_run("predict", cfg, None, params) as run:
        metrics = run_predict(cfg, images, out, figure, method=adapt, labelled_dir=labelled, readout=readout)
        run.log_metrics({k: metrics[k] for k in ("n_images", "n_skipped", "accuracy", "macro_f1", "ece",
                                                 "ece_calibrated") if k in metrics})
        before = metrics.get("before_adapt", {})
        run.log_metrics({f"unadapted_{k}": before[k] for k in ("accuracy", "macro_f1") if k in before})
        cnn = metrics.get("before_head", {})
        run.log_metrics({f"cnn_head_{k}": cnn[k] for k in ("accuracy", "macro_f1") if k in cnn})
        if "head" in metrics:
            run.log_metrics({f"head_{k}": metrics["head"][k] for k in ("block", "cv_accuracy", "temperature",
                                                                       "ece_uncalibrated") if k in metrics["head"]})
    print(f"predict: {summary(metrics)} -> {out}/predictions.csv")
