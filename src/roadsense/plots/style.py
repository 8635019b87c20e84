"""Shared figure setup: headless backend, one look for every figure."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

plt.rcParams.update({"figure.dpi": 110, "figure.constrained_layout.use": True, "axes.grid": True, "grid.alpha": 0.3, "font.size": 9,
                     "axes.titlesize": 10, "legend.fontsize": 8})
STRATEGY_STYLE = {"passive": {"color": "0.35", "lw": 1.0, "label": "passive"},
                  "semi_active": {"color": "tab:red", "lw": 1.0, "label": "semi-active (GA current)"}}
