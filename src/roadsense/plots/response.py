"""The response recogniser's figure: accuracy against window length and speed (with intervals over test drives),
its confusion matrix, and the reliability diagram of its calibrated probabilities. Reads result files only."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..io import save_figure
from .style import plt


def recognition(windows_csv, speeds_csv, confusion_csv, reliability_csv, out) -> None:
    wl, sp = pd.read_csv(windows_csv), pd.read_csv(speeds_csv)
    conf, rel = pd.read_csv(confusion_csv, index_col=0), pd.read_csv(reliability_csv)
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.6))
    ax = axes[0]
    for kind, g in wl.groupby("model", sort=False):
        ax.errorbar(g["window_s"], g["accuracy"], yerr=[g["accuracy"] - g["lo"], g["hi"] - g["accuracy"]],
                    marker="o", capsize=3, label=kind)
    ax.set(xlabel="window [s]", ylabel="test accuracy (mean over drives)", title="Accuracy against window length")
    ax.legend()
    ax = axes[1]
    for trained, g in sp.groupby("trained"):
        ax.errorbar(g["speed_m_s"], g["accuracy"], yerr=[g["accuracy"] - g["lo"], g["hi"] - g["accuracy"]],
                    marker="o" if trained else "s", ls="none", capsize=3,
                    label="trained speeds" if trained else "speeds never trained on")
    ax.set(xlabel="speed [m/s]", ylabel="test accuracy", title="Accuracy against speed")
    ax.legend()
    ax = axes[2]
    m = conf.to_numpy()
    share = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
    ax.imshow(share, cmap="Blues", vmin=0, vmax=1)
    for i in range(m.shape[0]):
        for j in range(m.shape[1]):
            ax.text(j, i, f"{m[i, j]}", ha="center", va="center", color="white" if share[i, j] > 0.5 else "black", fontsize=8)
    ax.set_xticks(range(m.shape[1]), conf.columns, rotation=30)
    ax.set_yticks(range(m.shape[0]), conf.index)
    ax.set(xlabel="predicted", ylabel="true", title="Confusion (test windows)")
    ax.grid(False)
    ax = axes[3]
    for stage, g in rel.groupby("probabilities", sort=False):
        ax.plot(g["confidence"], g["accuracy"], marker="o", label=stage)
    ax.plot([0, 1], [0, 1], color="0.5", lw=0.8, ls="--")
    ax.set(xlabel="confidence", ylabel="accuracy", title="Reliability (test windows)", xlim=(0, 1.02), ylim=(0, 1.02))
    ax.legend()
    fig.suptitle("Road recognition from the car's response")
    save_figure(out, fig)


def measured(sig, t0: float, fs: float, used: list[str], frame: pd.DataFrame, classes: list[str], source: str, out) -> None:
    """`roadsense predict-response`: the signals read (or simulated) over time, and each window's probabilities."""
    t = t0 + np.arange(sig.shape[1]) / fs
    fig, axes = plt.subplots(len(used) + 2, 1, figsize=(10, 1.5 * (len(used) + 2)), sharex=True)
    for ax, name, x in zip(axes, used, sig):
        ax.plot(t, x, lw=0.5)
        ax.set_ylabel(name.replace("_", " "), fontsize=8)
    axes[len(used)].plot(t, sig[-1], lw=0.8, color="0.3")
    axes[len(used)].set_ylabel("speed [m/s]", fontsize=8)
    ax = axes[-1]
    mid = (frame["start_s"] + frame["end_s"]) / 2
    ax.stackplot(mid, *[frame[f"p_{c}"].fillna(0.0) for c in classes], labels=classes, step="mid", alpha=0.8)
    ax.set(ylabel="probability", xlabel="time [s]", ylim=(0, 1))
    ax.legend(loc="upper left", ncols=len(classes), fontsize=7)
    fig.suptitle(f"Road from the car's response: {source}", fontsize=9)
    save_figure(out, fig)
