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


LAW_LABEL = {"sky_onoff": "skyhook on-off", "skyhook": "skyhook", "groundhook": "groundhook",
             "hybrid": "hybrid sky-ground", "add": "acceleration-driven (ADD)"}


def pareto(sweeps: pd.DataFrame, tuned: pd.DataFrame, out) -> None:
    """Per road: RMS body acceleration against RMS tyre deflection (both / passive) for constant currents and
    each law's gain sweep; passive, Table 4's GA current, the paper's current and each law at its one gain
    (tuned: rows of road, kind, ratios) marked."""
    roads = list(dict.fromkeys(sweeps["road"]))
    cols = min(2, len(roads))
    rows = -(-len(roads) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 4.0 * rows), squeeze=False)
    for ax in axes.flat[len(roads):]:
        ax.set_visible(False)
    for ax, road in zip(axes.flat, roads):
        g = sweeps[sweeps["road"] == road]
        const = g[g["kind"] == "constant"].sort_values("gain")
        ax.plot(const["ratio_tyre_deflection"], const["ratio_body_accel"], "k-", lw=1.2, label="constant 0-2 A")
        for law, label in LAW_LABEL.items():
            sub = g[g["kind"] == law].sort_values("gain")
            if sub.empty:
                continue
            line, = ax.plot(sub["ratio_tyre_deflection"], sub["ratio_body_accel"], ".-", lw=0.8, ms=4, label=label)
            pick = tuned[(tuned["road"] == road) & (tuned["kind"] == law)]
            ax.plot(pick["ratio_tyre_deflection"], pick["ratio_body_accel"], "o", mfc="none", ms=8, color=line.get_color())
        for kind, style in {"passive": dict(marker="s", color="0.35", label="passive (Table 3)"),
                            "table4": dict(marker="*", color="tab:red", ms=12, label="Table 4 (our GA)"),
                            "paper": dict(marker="D", color="tab:purple", label="paper's current")}.items():
            pt = g[g["kind"] == kind]
            if not pt.empty:
                ax.plot(pt["ratio_tyre_deflection"], pt["ratio_body_accel"], ls="none", **{"ms": 7, **style})
        # the high gains run far off to the upper right: show the region around passive and the best points
        lo_x, lo_y = g["ratio_tyre_deflection"].min(), g["ratio_body_accel"].min()
        ax.set(title=road, xlabel="RMS tyre deflection / passive", ylabel="RMS body accel / passive",
               xlim=(lo_x - 0.02, max(1.05, lo_x + 0.35)), ylim=(lo_y - 0.03, max(1.1, lo_y + 0.6)))
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Semi-active controllers on the MR damper (gain sweeps; open circles: the one tuned gain per law)")
    save_figure(out, fig)


def speed_study(optimal: pd.DataFrame, paper: dict, out) -> None:
    """Optimal constant current against speed per road (params.yaml's assumptions): median and 5-95 % band over
    road realisations, the paper's current as a line."""
    import numpy as np

    head = optimal[optimal["headline"]]
    roads = list(dict.fromkeys(head["road"]))
    fig, axes = plt.subplots(1, len(roads), figsize=(3.3 * len(roads), 3.2), squeeze=False, sharey=True)
    for ax, road in zip(axes[0], roads):
        g = head[head["road"] == road].groupby("speed_m_s")["current_a"]
        q = g.quantile([0.05, 0.5, 0.95]).unstack()
        ax.fill_between(q.index, q[0.05], q[0.95], alpha=0.3, label="5–95 % over seeds")
        ax.plot(q.index, q[0.5], "o-", ms=3, label="median")
        if paper.get(road) is not None:
            ax.axhline(paper[road], color="tab:purple", ls="--", label="paper (Table 4)")
        own = head[(head["road"] == road) & head["own_speed"]]["speed_m_s"]
        if len(own):
            ax.axvline(float(np.median(own)), color="0.5", lw=0.8, ls=":", label="this road's speed")
        ax.set(title=road, xlabel="speed [m/s]")
    axes[0, 0].set_ylabel("optimal constant current [A]")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Optimal current against speed (params.yaml's assumptions)")
    save_figure(out, fig)


def verdict_map(best: pd.DataFrame, paper: dict, out) -> None:
    """Per road, a heatmap of the best semi-active law's judged mean ratio to the reference over response time
    (columns) x reference and k x (rows), with its verdict; the paper's conditions outlined."""
    import numpy as np
    from matplotlib.patches import Rectangle

    roads = list(dict.fromkeys(best["road"]))
    times = sorted(best["response_time_s"].unique())
    rows = list(dict.fromkeys(zip(best["reference"], best["stiffness_term"])))
    fig, axes = plt.subplots(1, len(roads), figsize=(3.2 * len(roads) + 1.0, 0.55 * len(rows) + 1.6), squeeze=False)
    mark = {"beats": "✓", "worse": "✗", "no difference": "≈"}
    for ax, road in zip(axes[0], roads):
        grid = np.full((len(rows), len(times)), np.nan)
        g = best[best["road"] == road]
        for r in g.itertuples():
            i, j = rows.index((r.reference, r.stiffness_term)), times.index(r.response_time_s)
            grid[i, j] = r.mean
        span = max(0.02, float(np.nanmax(np.abs(grid - 1))))
        for r in g.itertuples():
            i, j = rows.index((r.reference, r.stiffness_term)), times.index(r.response_time_s)
            ax.text(j, i, f"{r.mean:.3f}{mark[r.verdict]}", ha="center", va="center", fontsize=7,
                    color="w" if abs(r.mean - 1) > 0.6 * span else "k")
        im = ax.imshow(grid, cmap="RdBu_r", vmin=1 - span, vmax=1 + span, aspect="auto")
        ax.set_xticks(range(len(times)), [f"{t * 1e3:g}" for t in times])
        ax.set_yticks(range(len(rows)), [f"{ref}, k·x {'on' if kx else 'off'}" for ref, kx in rows])
        ax.set(xlabel="actuator response time [ms]", title=road)
        ax.grid(False)
        if paper.get("key") in rows and paper.get("time") in times:
            ax.add_patch(Rectangle((times.index(paper["time"]) - 0.5, rows.index(paper["key"]) - 0.5), 1, 1,
                                   fill=False, lw=2.0, ec="k"))
        fig.colorbar(im, ax=ax, shrink=0.8)
    fig.suptitle("Best semi-active law / reference: eq. 4.1 + travel penalty, mean over judging realisations "
                 "(✓ interval below 1, ✗ above, ≈ neither; box: the paper's conditions)")
    save_figure(out, fig)
