"""Figures of the suspension half, in the style of the paper's Figs. 3, 4b, 11 and 12.
They read result files only."""

from __future__ import annotations

import pandas as pd

from ..io import save_figure
from .style import STRATEGY_STYLE, plt

QUANTITIES = {"body_accel": ("body acceleration", "m/s²", 1.0),
              "suspension_deflection": ("suspension deflection", "mm", 1e3),
              "tyre_deflection": ("tyre deflection", "mm", 1e3)}


def fig3(loops_csv, out) -> None:
    loops = pd.read_csv(loops_csv)
    freqs = sorted(loops["frequency_hz"].unique())
    fig, axes = plt.subplots(2, len(freqs), figsize=(3.6 * len(freqs), 6), squeeze=False)
    for j, f in enumerate(freqs):
        sub = loops[loops["frequency_hz"] == f]
        for i, grp in sub.groupby("current_a"):
            axes[0, j].plot(grp["velocity_m_s"], grp["force_n"] / 1e3, label=f"{i:g} A")
            axes[1, j].plot(grp["displacement_m"] * 1e3, grp["force_n"] / 1e3, label=f"{i:g} A")
        axes[0, j].set(title=f"(a) force–velocity, {f:g} Hz", xlabel="velocity [m/s]", ylabel="force [kN]")
        axes[1, j].set(title=f"(b) force–displacement, {f:g} Hz", xlabel="displacement [mm]", ylabel="force [kN]")
    axes[0, 0].legend(title="current")
    fig.suptitle("MR damper (Kwok model, eq. 2.2), 20 mm sinusoidal displacement")
    save_figure(out, fig)


def fig4b(road_csvs: dict[str, str], out) -> None:
    fig, axes = plt.subplots(len(road_csvs), 1, figsize=(8, 1.6 * len(road_csvs)), sharex=True, squeeze=False)
    for ax, (name, path) in zip(axes[:, 0], road_csvs.items()):
        frame = pd.read_csv(path)
        ax.plot(frame["distance_m"], frame["elevation_m"] * 1e3, lw=0.7)
        ax.set(ylabel="mm", title=f"{name}")
    axes[-1, 0].set_xlabel("distance [m]")
    fig.suptitle("Road roughness profiles (Fig. 4b style)")
    save_figure(out, fig)


def fig11(series_csvs: dict[str, str], out, window_s: float = 3.0) -> None:
    fig, axes = plt.subplots(len(series_csvs), 3, figsize=(12, 2.0 * len(series_csvs)), squeeze=False)
    for row, (name, path) in enumerate(series_csvs.items()):
        frame = pd.read_csv(path)
        frame = frame[frame["time_s"] <= frame["time_s"].iloc[0] + window_s]
        for col, (q, (label, unit, scale)) in enumerate(QUANTITIES.items()):
            ax = axes[row, col]
            for strat, style in STRATEGY_STYLE.items():
                ax.plot(frame["time_s"], frame[f"{q}_{strat}"] * scale, **style)
            ax.set(ylabel=f"{unit}", title=f"{name}: {label}")
    for col in range(3):
        axes[-1, col].set_xlabel("time [s]")
    axes[0, 0].legend()
    fig.suptitle("Suspension performance, passive vs semi-active (Fig. 11 style: (a) acceleration, "
                 "(b) suspension deflection, (c) tyre deflection)")
    save_figure(out, fig)


def fig12(psd_csvs: dict[str, str], out) -> None:
    fig, axes = plt.subplots(len(psd_csvs), 2, figsize=(10, 2.3 * len(psd_csvs)), squeeze=False)
    for row, (name, path) in enumerate(psd_csvs.items()):
        frame = pd.read_csv(path)
        frame = frame[(frame["frequency_hz"] > 0) & (frame["frequency_hz"] <= 30)]
        for col, (q, unit) in enumerate((("body_accel", "(m/s²)²/Hz"), ("tyre_deflection", "m²/Hz"))):
            ax = axes[row, col]
            for strat, style in STRATEGY_STYLE.items():
                ax.semilogy(frame["frequency_hz"], frame[f"{q}_{strat}"], **style)
            ax.set(ylabel=unit, title=f"{name}: {QUANTITIES[q][0]} PSD")
    for col in range(2):
        axes[-1, col].set_xlabel("frequency [Hz]")
    axes[0, 0].legend()
    fig.suptitle("PSD comparison (Fig. 12 style)")
    save_figure(out, fig)
