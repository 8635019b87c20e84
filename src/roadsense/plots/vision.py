"""Figures of the vision half: contact sheet, Fig. 7 (augmentation), autoencoder reconstructions,
Fig. 9 (training curves), Fig. 10 (12 random validation predictions), confusion matrix.
They read result files only."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..io import save_figure
from .style import plt


def _show(ax, img, title=None):
    ax.imshow(img)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.grid(False)
    if title:
        ax.set_title(title, fontsize=8)


def contact_sheet(images, labels, classes, out, per_class: int = 8) -> None:
    fig, axes = plt.subplots(len(classes), per_class, figsize=(1.3 * per_class, 1.4 * len(classes)), squeeze=False)
    for c, name in enumerate(classes):
        idx = np.flatnonzero(labels == c)[:per_class]
        for j in range(per_class):
            ax = axes[c, j]
            if j < len(idx):
                _show(ax, images[idx[j]])
            else:
                ax.axis("off")
        axes[c, 0].set_ylabel(name)
    fig.suptitle("Road images (samples per class)")
    save_figure(out, fig)


def crop_examples(examples_npz, images, labels, meta, out) -> None:
    """One photo per class with data.crop's outline on it, above the square the recogniser gets from it."""
    data = np.load(examples_npz)
    classes = [c for c in meta["classes"] if f"{c}|frame" in data]
    fig, axes = plt.subplots(2, max(len(classes), 1), figsize=(2.6 * max(len(classes), 1), 4.4), squeeze=False,
                             gridspec_kw={"height_ratios": [1.3, 1]})
    for j, c in enumerate(classes):
        _show(axes[0, j], data[f"{c}|frame"], c)
        ring = np.vstack([data[f"{c}|outline"], data[f"{c}|outline"][:1]])
        axes[0, j].plot(ring[:, 0] - 0.5, ring[:, 1] - 0.5, color="yellow", lw=1.5)
        first = np.flatnonzero(labels == meta["classes"].index(c))
        if len(first):
            _show(axes[1, j], images[first[0]])
        else:
            axes[1, j].axis("off")
    axes[1, 0].set_ylabel(f"{meta['image_size']} px")
    fig.suptitle(f"What the recogniser sees of a photo: data.crop = {meta.get('crop', 'center')}")
    save_figure(out, fig)


def fig7(samples_npz, out) -> None:
    data = np.load(samples_npz)
    keys = list(data.keys())
    classes = list(dict.fromkeys(k.split("|")[0] for k in keys))
    kinds = list(dict.fromkeys(k.split("|")[1] for k in keys))
    fig, axes = plt.subplots(len(classes), len(kinds), figsize=(1.8 * len(kinds), 1.8 * len(classes)), squeeze=False)
    letters = "abcdefgh"
    for r, name in enumerate(classes):
        for c, kind in enumerate(kinds):
            _show(axes[r, c], data[f"{name}|{kind}"], f"({letters[c]}) {kind}" if r == 0 else None)
        axes[r, 0].set_ylabel(name)
    fig.suptitle("Original and enhanced road images (Fig. 7 style)")
    save_figure(out, fig)


def autoencoder_samples(samples_npz, out) -> None:
    data = np.load(samples_npz)
    n = len(data["original"])
    fig, axes = plt.subplots(2, n, figsize=(1.4 * n, 3.0), squeeze=False)
    for j in range(n):
        _show(axes[0, j], data["original"][j])
        _show(axes[1, j], data["reconstruction"][j])
    axes[0, 0].set_ylabel("original")
    axes[1, 0].set_ylabel("decoded")
    fig.suptitle("Tied-weight autoencoder: validation images and reconstructions")
    save_figure(out, fig)


def fig9(history_csv, out) -> None:
    h = pd.read_csv(history_csv)
    v = h.dropna(subset=["val_loss"])
    smooth = max(1, len(h) // 50)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.4))
    axes[0].plot(h["iteration"], h["train_acc"].rolling(smooth, min_periods=1).mean(), label="training", lw=1)
    axes[0].plot(v["iteration"], v["val_acc"], "o-", label="validation", ms=3)
    axes[0].set(title="(a) accuracy", xlabel="iteration", ylabel="accuracy", ylim=(0, 1.02))
    axes[1].plot(h["iteration"], h["train_loss"].rolling(smooth, min_periods=1).mean(), label="training", lw=1)
    axes[1].plot(v["iteration"], v["val_loss"], "o-", label="validation", ms=3)
    axes[1].set(title="(b) loss", xlabel="iteration", ylabel="cross-entropy")
    axes[0].legend()
    fig.suptitle("Training progress (Fig. 9 style)")
    save_figure(out, fig)


def ablation(histories: dict[str, str], out) -> None:
    """Validation accuracy and training loss against iterations, one line per CNN input."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.4))
    for name, path in histories.items():
        h = pd.read_csv(path)
        v = h.dropna(subset=["val_loss"])
        axes[0].plot(v["iteration"], v["val_acc"], "o-", ms=3, label=f"{name} input")
        axes[1].plot(h["iteration"], h["train_loss"].rolling(max(1, len(h) // 50), min_periods=1).mean(), lw=1,
                     label=f"{name} input")
    axes[0].axhline(0.9, color="0.6", lw=0.8, ls=":")
    axes[0].set(title="(a) validation accuracy", xlabel="iteration", ylabel="accuracy", ylim=(0, 1.02))
    axes[1].set(title="(b) training loss", xlabel="iteration", ylabel="cross-entropy")
    axes[0].legend()
    fig.suptitle("Ablation: CNN on autoencoder-decoded vs raw images, same budget")
    save_figure(out, fig)


def fig10(samples_npz, out) -> None:
    d = np.load(samples_npz)
    classes = [str(c) for c in d["classes"]]
    n = len(d["images"])
    cols = 4
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(2.2 * cols, 2.4 * rows), squeeze=False)
    for k, ax in enumerate(axes.flat):
        if k >= n:
            ax.axis("off")
            continue
        ok = d["predicted"][k] == d["labels"][k]
        _show(ax, d["images"][k])
        ax.set_xlabel(f"{classes[d['predicted'][k]]} {d['probability'][k]:.3f}" + ("" if ok else
                      f"\n(true: {classes[d['labels'][k]]})"), color="black" if ok else "tab:red", fontsize=8)
    fig.suptitle("Random validation images: predicted class and probability (Fig. 10 style)")
    save_figure(out, fig)


def confusion(confusion_csv, out) -> None:
    confusion_frame(pd.read_csv(confusion_csv).set_index("true"), out, "Confusion matrix (validation)")


def confusion_frame(cm: pd.DataFrame, out, title: str) -> None:
    """Counts (rows: true class, columns: predicted) as an annotated heat map."""
    fig, ax = plt.subplots(figsize=(4.8, 3.6))
    im = ax.imshow(cm.to_numpy(), cmap="Blues")
    ax.set_xticks(range(len(cm.columns)), cm.columns, rotation=30)
    ax.set_yticks(range(len(cm.index)), cm.index)
    ax.grid(False)
    for (i, j), v in np.ndenumerate(cm.to_numpy()):
        ax.text(j, i, str(v), ha="center", va="center", color="white" if v > cm.to_numpy().max() / 2 else "black")
    ax.set(xlabel="predicted", ylabel="true", title=title)
    fig.colorbar(im, ax=ax, shrink=0.8)
    save_figure(out, fig)


def camera_corruption(table: pd.DataFrame, clean: dict, samples: dict, reliability: pd.DataFrame, out) -> None:
    """Accuracy (with its interval; dashed: each frame read mapped, where the table has it) and ECE against severity
    per corruption (dotted: as the fusion receives the frames, those the quality gates refuse uniform), the clean
    test photos' reliability
    diagram before and after the temperature, and one test photo under each corruption."""
    fig = plt.figure(figsize=(15, 6.2))
    rows = fig.add_gridspec(2, 1)
    top, bottom = rows[0].subgridspec(1, 3), rows[1].subgridspec(1, len(samples))
    acc, ece, rel = (fig.add_subplot(top[0, k]) for k in range(3))
    for kind, g in table.groupby("corruption", sort=False):
        line, = acc.plot(g["severity"], g["accuracy"], marker="o", label=kind)
        acc.fill_between(g["severity"], g["lo"], g["hi"], color=line.get_color(), alpha=0.12)
        ece.plot(g["severity"], g["ece"], marker="o", color=line.get_color(), label=kind)
        ece.plot(g["severity"], g["ece_gated"], ls=":", color=line.get_color())   # refused frames uniform
        if "accuracy_mapped" in g:    # the fused filter's second view (camera.mapped_view)
            acc.plot(g["severity"], g["accuracy_mapped"], ls="--", marker=".", color=line.get_color())
    if "accuracy_mapped" in table:
        acc.plot([], [], ls="--", marker=".", color="0.3", label="each frame mapped")
    ece.plot([], [], ls=":", color="0.3", label="as fused (refused frames uniform)")
    ece.legend(fontsize=7)
    acc.axhline(clean["accuracy"], color="0.3", ls="--", lw=0.8, label="clean")
    acc.set(xlabel="severity", ylabel="test accuracy", title="Camera accuracy under corruption", ylim=(0, 1.02))
    ece.axhline(clean["ece"], color="0.3", ls="--", lw=0.8, label="clean")
    ece.set(xlabel="severity", ylabel="ECE (temperature-scaled)", title="Calibration under corruption")
    acc.legend(fontsize=7, ncols=2)
    for name, g in reliability.groupby("probabilities", sort=False):   # marker area: the photos in the bin
        line, = rel.plot(g["confidence"], g["accuracy"], lw=0.8, label=name)
        rel.scatter(g["confidence"], g["accuracy"], s=8 + 120 * g["n"] / reliability["n"].max(), color=line.get_color())
    rel.plot([0, 1], [0, 1], color="0.5", lw=0.8, ls="--")
    rel.set(xlabel="confidence (bins of 1/15; marker area: photos in the bin)", ylabel="accuracy",
            title="Reliability (clean test photos)", xlim=(0, 1.02), ylim=(0, 1.02))
    rel.legend(fontsize=7)
    for j, (name, img) in enumerate(samples.items()):
        _show(fig.add_subplot(bottom[0, j]), img, name)
    save_figure(out, fig)
