"""Route figure of the closed loop (Fig. 8 run on a route): true vs predicted type, the current,
and the response of each strategy. Reads result files only."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..io import save_figure
from .style import plt

STYLE = {"passive": {"color": "0.45", "lw": 0.9},
         "fixed": {"color": "tab:blue", "lw": 0.9},
         "recognition": {"color": "tab:red", "lw": 1.1},
         "oracle": {"color": "tab:green", "lw": 0.9, "ls": "--"}}


def _moving_rms(x: np.ndarray, n: int) -> np.ndarray:
    return np.sqrt(np.convolve(x**2, np.ones(n) / n, mode="same"))


def route_figure(timeseries_csv, frames_csv, roads: list[str], out, window_s: float = 0.5) -> None:
    ts, frames = pd.read_csv(timeseries_csv), pd.read_csv(frames_csv)
    t = ts["time_s"].to_numpy()
    n = max(1, int(round(window_s / (t[1] - t[0])))) if len(t) > 1 else 1
    names = list(roads) + sorted(set(frames["predicted"]) - set(roads))   # a class with no road still shows
    level = {r: i for i, r in enumerate(names)}
    fig, axes = plt.subplots(4, 1, figsize=(10, 8.5), sharex=True)
    ax = axes[0]
    ax.step(t, ts["road"].map(level), where="post", color="k", lw=1.2, label="true (under the wheel)")
    ax.scatter(frames["time_s"], frames["true"].map(level), s=40, marker="_", color="k", lw=0.8,
               label="true (what the camera saw, preview ahead)")
    wrong = frames["predicted"] != frames["true"]
    ax.scatter(frames["time_s"][~wrong], frames["predicted"][~wrong].map(level), s=9, color="tab:green",
               label="frame predicted right", zorder=3)
    ax.scatter(frames["time_s"][wrong], frames["predicted"][wrong].map(level), s=14, color="tab:red", marker="x",
               label="frame predicted wrong", zorder=3)
    ax.set(yticks=range(len(names)), yticklabels=names, title="(a) road type: true vs CNN prediction per frame")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    for s in ("fixed", "recognition", "oracle"):
        axes[1].plot(t, ts[f"current_{s}_a"], label=s, **STYLE[s])
    axes[1].set(ylabel="current [A]", title="(b) MR-damper current")
    axes[1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    for ax, (m, label, unit, scale) in zip(axes[2:], [("body_accel", "body acceleration", "m/s²", 1.0),
                                                      ("tyre_deflection", "tyre deflection", "mm", 1e3)]):
        for s, style in STYLE.items():
            ax.plot(t, _moving_rms(ts[f"{m}_{s}"].to_numpy() * scale, n), label=s, **style)
        ax.set(ylabel=f"{window_s:g} s RMS [{unit}]", title=f"({'c' if m == 'body_accel' else 'd'}) {label}")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("Recognition in the loop (Fig. 8) on a route")
    save_figure(out, fig)


def fusion(summary: pd.DataFrame, out) -> None:
    """Per corruption, frame accuracy inside the failing stretch against severity for each strategy (intervals over
    route realisations), the clean camera's as dashed lines; last panel: the route objective over the oracle's."""
    failing = summary[summary["camera"] != "clean"].copy()
    failing[["corruption", "severity"]] = failing["camera"].str.split("/", expand=True)
    failing["severity"] = failing["severity"].astype(int)
    kinds = list(dict.fromkeys(failing["corruption"]))
    strategies = [s for s in ("camera", "response", "average", "fused") if s in set(summary["strategy"])]
    fig, axes = plt.subplots(1, len(kinds) + 1, figsize=(2.6 * (len(kinds) + 1), 3.2), sharey=False, squeeze=False)
    clean = summary[summary["camera"] == "clean"].set_index("strategy")
    for ax, kind in zip(axes[0], kinds):
        for strat in strategies:
            g = failing[(failing["corruption"] == kind) & (failing["strategy"] == strat)].sort_values("severity")
            line, = ax.plot(g["severity"], g["accuracy_failing"], marker="o", ms=3, label=strat)
            ax.fill_between(g["severity"], g["accuracy_failing_lo"], g["accuracy_failing_hi"], color=line.get_color(), alpha=0.12)
        ax.axhline(clean.loc["camera", "accuracy"], color="0.4", ls="--", lw=0.8)
        ax.set(title=kind, xlabel="severity", ylim=(0, 1.02))
    axes[0, 0].set_ylabel("frame accuracy, camera failing")
    axes[0, 0].legend(fontsize=7)
    ax = axes[0, -1]
    mean = failing.groupby("strategy")["objective_vs_oracle"].mean()
    names = [s for s in strategies if s in mean.index]
    ax.bar(names, [100 * mean[s] for s in names], color=[f"C{j}" for j in range(len(names))])
    ax.bar_label(ax.containers[0], fmt="%.2f", fontsize=7)
    ax.set(title="route objective vs oracle", ylabel="% above the oracle's (mean over corruptions)")
    ax.tick_params(axis="x", rotation=30)
    fig.suptitle("Camera and response fused on the route, the camera failing over a stretch")
    save_figure(out, fig)
