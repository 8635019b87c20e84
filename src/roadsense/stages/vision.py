"""CLI glue for the vision half: images -> augment -> autoencoder -> decode -> classifier ->
evaluate -> vision_report. Each function reads its declared inputs, writes its declared outputs
atomically and logs one MLflow run."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from .. import paths
from ..io import InputError, atomic_path, file_sha256, read_json, sha256_of, write_csv, write_json, write_text
from ..run_record import stage_run
from ..sources import SYNTHETIC, resolve
from ..vision.shards import ShardDataset, write_shards

AUGMENTED = {"train": paths.AUG_TRAIN, "val": paths.AUG_VAL}
DECODED = {"train": paths.DEC_TRAIN, "val": paths.DEC_VAL}


def images(cfg) -> None:
    """Make (synthetic) or read (folder) the originals and split them BEFORE augmenting."""
    from ..vision.data import crop_examples, load_originals
    from ..vision.split import hold_out, stratified_split

    with stage_run("images", cfg) as run:
        imgs, labels, classes, meta = load_originals(cfg)
        train_idx, val_idx = stratified_split(labels, cfg.data.val_fraction, cfg.data.seed)
        train_idx, test_idx = hold_out(labels, train_idx, cfg.data.test_fraction, cfg.data.seed)
        with atomic_path(paths.ORIGINALS) as tmp:
            tmp.mkdir()
            np.save(tmp / "images.npy", imgs)
            np.save(tmp / "labels.npy", labels)
            np.savez(tmp / "crop_examples.npz", **crop_examples(cfg, classes))
            write_json(tmp / "meta.json", {**meta, "classes": classes, "image_size": cfg.data.image_size,
                                           "train": train_idx, "val": val_idx, "test": test_idx})
        for entry in meta["skipped"]:
            print(f"skipped bad image {entry}")
        run.log_metrics({"n_originals": len(labels), "n_train_originals": len(train_idx),
                         "n_val_originals": len(val_idx), "n_test_originals": len(test_idx), "n_classes": len(classes),
                         "n_skipped": len(meta["skipped"])})
        print(f"images: {len(labels)} originals of {len(classes)} classes ({', '.join(classes)}); "
              f"{len(train_idx)} train / {len(val_idx)} val / {len(test_idx)} test (the closed loop's camera)")


ORIGINALS_FILES = ("images.npy", "labels.npy", "meta.json")


def read_originals() -> tuple[np.ndarray, np.ndarray, dict]:
    return (np.load(f"{paths.ORIGINALS}/images.npy"), np.load(f"{paths.ORIGINALS}/labels.npy"),
            read_json(f"{paths.ORIGINALS}/meta.json"))


def originals_ready() -> bool:
    return all(Path(paths.ORIGINALS, f).is_file() for f in ORIGINALS_FILES)


def originals_for(recogniser) -> tuple[np.ndarray, np.ndarray, dict]:
    """read_originals(), refused when the trained recogniser was trained on other roads or another image size."""
    imgs, labels, meta = read_originals()
    if list(meta["classes"]) != list(recogniser.classes) or int(meta["image_size"]) != recogniser.image_size:
        raise InputError(f"{paths.CNN_MODEL}: classes {recogniser.classes} at {recogniser.image_size} px differ from "
                         f"{paths.ORIGINALS}'s {meta['classes']} at {meta['image_size']} px: rerun the vision stages")
    return imgs, labels, meta


def _ranges(cfg):
    from ..vision.augment import AugmentRanges

    a = cfg.augment
    return AugmentRanges(rotation_deg=a.rotation_deg, crop_angle_deg=a.crop_angle_deg, shift_px=a.shift_px,
                         brightness=a.brightness, hflip_p=a.hflip_p, vflip_p=a.vflip_p)


def _camera(cfg):
    from ..vision.augment import CameraRanges

    a = cfg.augment
    return CameraRanges(p=a.camera_p, min_scale=a.camera_min_scale, blur_px=a.camera_blur_px, colour=a.camera_colour,
                        noise=a.camera_noise, jpeg_min=a.camera_jpeg_quality[0], jpeg_max=a.camera_jpeg_quality[1])


def _from_folders(meta: dict) -> np.ndarray:
    """Per original (in load_originals' order: the sources one after another), whether it is a folder's photo."""
    return np.concatenate([np.full(src["n_images"], src["source"] != SYNTHETIC) for src in meta["sources"]])


def augment(cfg) -> None:
    """Table 2 augmentation of each side of the split separately, streamed into shards."""
    from ..vision.augment import augment_to_count, fig7_variants
    from ..vision.exposure import auto_contrast

    a = cfg.augment
    with stage_run("augment", cfg) as run:
        imgs, labels, meta = read_originals()
        classes, size = meta["classes"], meta["image_size"]
        ranges = _ranges(cfg)
        real = _from_folders(meta)
        for k, (split, per_class) in enumerate((("train", a.train_per_class), ("val", a.val_per_class))):
            idx = np.asarray(meta[split], dtype=int)
            weights = np.where(real[idx], cfg.data.real_weight, 1.0) if split == "train" else None
            stream = augment_to_count(imgs[idx], labels[idx], per_class, a.seed + k, ranges,
                                      camera=_camera(cfg) if split == "train" else None, mode=a.mode, weights=weights)
            if cfg.data.auto_contrast:   # after augmentation and the camera model: the ISP sees the camera's frame
                stream = ((auto_contrast(img), y) for img, y in stream)
            write_shards(AUGMENTED[split], stream, per_class * len(classes), (size, size, 3),
                         a.shard_size, classes)
        rng = np.random.default_rng(a.seed)
        first = [int(np.flatnonzero(labels[meta["train"]] == c)[0]) for c in range(len(classes))]
        variants = [fig7_variants(imgs[meta["train"][i]], rng, ranges) for i in first]
        with atomic_path(paths.FIG7_SAMPLES) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **{f"{classes[c]}|{key}": v for c, var in enumerate(variants) for key, v in var.items()})
        run.log_metrics({"n_train": a.train_per_class * len(classes), "n_val": a.val_per_class * len(classes)})


def autoencoder(cfg) -> None:
    import time

    import torch

    from ..vision.autoencoder import psnr
    from ..vision.models import save_autoencoder
    from ..vision.torch_utils import autocast, describe, setup, to_tensor, to_uint8

    ae = cfg.autoencoder
    with stage_run("autoencoder", cfg) as run:
        device = setup(ae.seed, cfg.classifier.device)
        print(f"autoencoder precision: {describe(ae.precision, device)}")
        from ..vision.train import train_autoencoder

        from ..vision import pretrained

        train, val = ShardDataset(paths.AUG_TRAIN), ShardDataset(paths.AUG_VAL)
        state = pretrained.init_state(cfg, "autoencoder", "cpu")
        t0 = time.time()
        model, history = train_autoencoder(ae, train, device, start=state and (
            lambda m: pretrained.start_autoencoder(m, state, cfg)))
        train_s = time.time() - t0
        with torch.no_grad():
            model.eval()
            x = to_tensor(np.stack([val[i][0] for i in range(min(len(val), 512))]), device)
            with autocast(device, ae.precision):  # as the decode stage will run it
                val_psnr = psnr(x, model(x).float())
                shown = np.linspace(0, len(x) - 1, 8).astype(int)
                recon = to_uint8(model(x[shown]).float())
        save_autoencoder(model, cfg.data.auto_contrast)
        run.log_model(model, "autoencoder", "roadsense-autoencoder")
        write_csv(paths.AE_HISTORY, pd.DataFrame(history))
        with atomic_path(paths.AE_SAMPLES) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, original=to_uint8(x[shown]), reconstruction=recon)
        metrics = {"final_loss": history[-1]["loss"], "train_psnr_db": history[-1]["psnr_db"], "val_psnr_db": val_psnr,
                   "train_s": train_s}
        write_json(paths.AE_METRICS, metrics)
        run.log_metrics(metrics)
        run.log_series("loss", [h["loss"] for h in history])
        run.log_series("psnr_db", [h["psnr_db"] for h in history])
        print(f"autoencoder: val PSNR {val_psnr:.2f} dB")


def decode(cfg) -> None:
    """Every augmented image through the trained autoencoder: the CNN's 'decoded' input (Fig. 8)."""
    from ..vision.models import load_autoencoder
    from ..vision.torch_utils import describe, setup
    from ..vision.train import decode_stream

    with stage_run("decode", cfg) as run:
        device = setup(cfg.autoencoder.seed, cfg.classifier.device)
        print(f"decode precision: {describe(cfg.autoencoder.precision, device)}")
        model = load_autoencoder(device)
        n_decoded = 0
        for split, src in AUGMENTED.items():
            data = ShardDataset(src)
            decoded = decode_stream(model, data, 256, device, cfg.autoencoder.precision)
            write_shards(DECODED[split], decoded, len(data), data.image_shape, cfg.augment.shard_size, data.classes)
            n_decoded += len(data)
        run.log_metrics({"n_decoded": n_decoded})


def input_dirs(cnn_input: str) -> tuple[str, str]:
    """(train, val) shard folders of the CNN's input: 'decoded' (through the autoencoder) or 'raw'."""
    dirs = DECODED if cnn_input == "decoded" else AUGMENTED
    return dirs["train"], dirs["val"]


def train_cnn(cfg, cnn_input: str, device, tag: str = "", init: bool = False):
    """Train the CNN on `cnn_input` ('decoded' | 'raw') with the classifier params, from classifier.init's weights
    when `init` (the classifier stage; the ablation starts from scratch); resumes from its own
    checkpoint (keyed by config, start and data, so an interrupted run picks up where it stopped).
    Returns (model, history rows, training set, training seconds, checkpoint): the caller removes the
    checkpoint only once everything else, the MLflow write included, is done."""
    from ..vision.train import train_classifier

    from ..vision import pretrained

    cc = cfg.classifier.model_copy(update={"input": cnn_input})
    train_dir, val_dir = input_dirs(cnn_input)
    train, val = ShardDataset(train_dir), ShardDataset(val_dir)
    state = pretrained.init_state(cfg, "classifier", device) if init else None
    start = state and (lambda m: pretrained.start_classifier(m, state, train.classes, cfg))
    key = sha256_of({"cfg": cc.model_dump(mode="json"),
                     "init": file_sha256(resolve(pretrained.init_files(cfg)["classifier"])) if state else None,
                     "data": [json.loads(Path(d, "index.json").read_text()) for d in (train_dir, val_dir)],
                     "labels": [train.labels.tolist(), val.labels.tolist()],
                     # shards of the other mapping have the same index and labels; the key as before when off
                     **({"auto_contrast": True} if cfg.data.auto_contrast else {})})[:16]
    ckpt = Path(paths.CNN_CHECKPOINTS) / f"{tag}{key}.pt"
    model, history = train_classifier(cc, train, val, device, ckpt, start=start)
    return model, history, train, history[-1]["elapsed_s"], ckpt   # elapsed: includes the runs it resumed


def _log_history(run, frame: pd.DataFrame) -> pd.DataFrame:
    run.log_series("train_loss", frame["train_loss"], frame["iteration"])
    run.log_series("train_acc", frame["train_acc"], frame["iteration"])
    val_rows = frame.dropna(subset=["val_loss"])
    run.log_series("val_loss", val_rows["val_loss"], val_rows["iteration"])
    run.log_series("val_acc", val_rows["val_acc"], val_rows["iteration"])
    return val_rows


def classifier(cfg) -> None:
    from ..vision.models import save_classifier
    from ..vision.torch_utils import describe, setup

    cc = cfg.classifier
    with stage_run("classifier", cfg) as run:
        device = setup(cc.seed, cc.device)
        print(f"classifier precision: {describe(cc.precision, device)}")
        model, history, train, wall, ckpt = train_cnn(cfg, cc.input, device, init=True)
        save_classifier(model, train.classes, train.image_shape[0], cc.input, cfg.data.auto_contrast)
        run.log_model(model, "classifier", "roadsense-classifier")
        frame = pd.DataFrame(history)
        write_csv(paths.CNN_HISTORY, frame)
        val_rows = _log_history(run, frame)
        run.log_metrics({"train_wall_s": wall, "final_val_acc": float(val_rows["val_acc"].iloc[-1]),
                         "images_per_s": len(history) * cc.batch_size / wall})
        print(f"classifier ({cc.input} input): val accuracy {val_rows['val_acc'].iloc[-1]:.4f}, {wall:.1f} s")
    ckpt.unlink(missing_ok=True)


def _iterations_to(frame: pd.DataFrame, level: float) -> int | None:
    hit = frame.dropna(subset=["val_acc"])
    hit = hit[hit["val_acc"] >= level]
    return None if hit.empty else int(hit["iteration"].iloc[0])


def ablation(cfg) -> None:
    """The CNN on the other input (raw vs decoded), same params: accuracy and training time side by side."""
    from ..plots import vision as plots
    from ..vision.torch_utils import setup
    from ..vision.train import predict

    cc = cfg.classifier
    other = "raw" if cc.input == "decoded" else "decoded"
    with stage_run("ablation", cfg) as run:
        device = setup(cc.seed, cc.device)
        model, history, _, wall, ckpt = train_cnn(cfg, other, device, tag="ablation-")
        val = ShardDataset(input_dirs(other)[1])
        probs, labels = predict(model, val, cc.batch_size, device, cc.precision)
        frame = pd.DataFrame(history)
        write_csv(paths.ABLATION_HISTORY, frame)
        main = pd.read_csv(paths.CNN_HISTORY)   # its last row's elapsed_s is the training time, resumes included
        res = {cc.input: {"accuracy": read_json(paths.CLASSIFIER_METRICS)["accuracy"],
                          "train_s": float(main["elapsed_s"].iloc[-1]), "iterations": len(main),
                          "iterations_to_90": _iterations_to(main, 0.9)},
               other: {"accuracy": float((probs.argmax(1) == labels).mean()), "train_s": wall,
                       "iterations": len(history), "iterations_to_90": _iterations_to(frame, 0.9)}}
        res["decoded"]["autoencoder_s"] = read_json(paths.AE_METRICS)["train_s"]
        d, r = res["decoded"], res["raw"]
        faster = d["iterations_to_90"] is not None and (r["iterations_to_90"] is None
                                                        or d["iterations_to_90"] < r["iterations_to_90"])
        res["supports_paper"] = bool(faster and d["accuracy"] >= r["accuracy"] - 0.01)
        res["verdict"] = (f"decoded {d['accuracy']:.3f} vs raw {r['accuracy']:.3f} validation accuracy after the same "
                          f"{d['iterations']} iterations ({d['train_s']:.0f} s vs {r['train_s']:.0f} s of CNN training; "
                          f"the autoencoder adds {d['autoencoder_s']:.0f} s; decoded images are as large as raw ones, so a "
                          f"CNN step has the same FLOPs); 90 % validation accuracy reached at iteration "
                          f"{d['iterations_to_90'] or 'never'} vs {r['iterations_to_90'] or 'never'}: the claim is "
                          f"{'supported' if res['supports_paper'] else 'not supported'} at this preset.")
        write_json(paths.ABLATION_METRICS, res)
        plots.ablation({cc.input: paths.CNN_HISTORY, other: paths.ABLATION_HISTORY}, paths.FIG_ABLATION)
        _log_history(run, frame)
        run.log_metrics({f"{k}.{m}": v for k in ("decoded", "raw") for m, v in res[k].items() if v is not None})
        run.log_artifact(paths.ABLATION_METRICS, paths.FIG_ABLATION)
        print(f"ablation: {res['verdict']}")
    ckpt.unlink(missing_ok=True)


def evaluate(cfg) -> None:
    """Accuracy, per-class precision/recall/F1, confusion matrix, and 12 random validation samples."""
    from ..vision.evaluate import confusion, per_class_scores
    from ..vision.models import load_classifier
    from ..vision.torch_utils import setup, uses_bf16
    from ..vision.train import predict

    cc = cfg.classifier
    with stage_run("evaluate", cfg) as run:
        device = setup(cc.seed, cc.device)
        model, classes, _ = load_classifier(cfg, device)
        _, val_dir = input_dirs(cc.input)
        val = ShardDataset(val_dir)
        probs, labels = predict(model, val, cc.batch_size, device, cc.precision)
        pred = probs.argmax(1)
        cm = confusion(labels, pred, len(classes))
        scores = per_class_scores(cm, classes)
        write_csv(paths.CONFUSION, pd.DataFrame(cm, index=classes, columns=classes).rename_axis("true").reset_index())
        write_csv(paths.PER_CLASS, scores)
        pick = np.sort(np.random.default_rng(cc.seed).choice(len(val), size=min(12, len(val)), replace=False))
        camera = ShardDataset(paths.AUG_VAL)  # what the camera saw, before the autoencoder
        with atomic_path(paths.PREDICTION_SAMPLES) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, images=np.stack([camera[i][0] for i in pick]), labels=labels[pick], predicted=pred[pick],
                         probability=probs[pick, pred[pick]], classes=np.array(classes))
        metrics = {"accuracy": float((pred == labels).mean()), "macro_f1": float(scores["f1"].mean()),
                   "n_val": int(len(labels)), "input": cc.input,
                   "precision": "bf16" if uses_bf16(cc.precision, device) else "fp32",
                   **{f"f1.{r['class']}": float(r["f1"]) for _, r in scores.iterrows()}}
        write_json(paths.CLASSIFIER_METRICS, metrics)
        run.log_metrics({k: v for k, v in metrics.items() if isinstance(v, float)})
        print(f"evaluate: accuracy {metrics['accuracy']:.4f} on {len(labels)} validation images")


def report(cfg) -> None:
    from ..plots import vision as plots

    with stage_run("vision_report", cfg) as run:
        imgs, labels, meta = read_originals()
        plots.crop_examples(f"{paths.ORIGINALS}/crop_examples.npz", imgs, labels, meta, paths.FIG_CROP)
        plots.contact_sheet(imgs, labels, meta["classes"], paths.FIG_CONTACT)
        plots.fig7(paths.FIG7_SAMPLES, paths.FIG7)
        plots.autoencoder_samples(paths.AE_SAMPLES, paths.FIG_AE)
        plots.fig9(paths.CNN_HISTORY, paths.FIG9)
        plots.fig10(paths.PREDICTION_SAMPLES, paths.FIG10)
        plots.confusion(paths.CONFUSION, paths.FIG_CONFUSION)
        write_text(paths.CLASSIFIER_MD, classifier_markdown(cfg, meta))
        run.log_artifact(paths.FIG_CROP, paths.FIG_CONTACT, paths.FIG7, paths.FIG_AE, paths.FIG9, paths.FIG10, paths.FIG_CONFUSION,
                         paths.CLASSIFIER_MD)


def classifier_markdown(cfg, meta) -> str:
    m = read_json(paths.CLASSIFIER_METRICS)
    ae = read_json(paths.AE_METRICS)
    per_class = pd.read_csv(paths.PER_CLASS)
    cm = pd.read_csv(paths.CONFUSION)
    a, d = cfg.augment, cfg.data
    lines = [
        "# Road recognition — autoencoder + VGG16-BN",
        "",
        f"Preset `{cfg.preset}`, data source `{meta['source']}`{' (forward-view scenes)' if cfg.data.scene else ''}, "
        f"photos cropped `{meta.get('crop', 'center')}` (reports/figures/crop.png), {len(meta['classes'])} classes "
        f"({', '.join(meta['classes'])}), {d.image_size} px. Originals split {len(meta['train'])} train / "
        f"{len(meta['val'])} validation before augmenting (the paper augments first and splits after, which "
        "lets augmented copies of one photo sit on both sides: a leak), then augmented to "
        f"{a.train_per_class} / {a.val_per_class} per class.",
        "",
        f"Autoencoder: hidden {cfg.autoencoder.hidden}, validation PSNR {ae['val_psnr_db']:.2f} dB. "
        f"CNN input: `{cfg.classifier.input}`; VGG16-BN width x{cfg.classifier.width}, FC {cfg.classifier.fc_width}.",
        "",
        "| | ours | paper |",
        "|---|---|---|",
        f"| validation accuracy | {m['accuracy']:.4f} | \"close to 1\" (Fig. 9) |",
        f"| macro F1 | {m['macro_f1']:.4f} | — |",
        "",
        per_class.to_markdown(index=False, floatfmt=".4f"),
        "",
        "Confusion matrix (rows: true class, columns: predicted):",
        "",
        cm.to_markdown(index=False),
        "",
    ]
    return "\n".join(lines)

