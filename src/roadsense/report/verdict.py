"""reports/verdict.md and the reproduction report's opening paragraph: does semi-active control pay, under
which assumptions, by how much, and where the paper's Table 4 is reached. Every sentence is generated from the
verdict stages' results (suspension/verdict.py)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .. import paths
from ..control.route_verdict import measured_roads
from ..plots.suspension import LAW_LABEL
from ..suspension.assumptions import band
from ..suspension.verdict import VerdictSet, headline_set, paper_set

TUNING = {"one": "one gain", "scheduled": "road-scheduled"}
MARK = {"beats": "**beats**", "worse": "worse", "no difference": "no difference"}


def _law(strategy: str, tuning: str) -> str:
    name = "constant current" if strategy == "constant" else LAW_LABEL.get(strategy, strategy)
    return f"{name} ({TUNING.get(tuning, tuning)})"


def _ci(m, lo, hi) -> str:
    return f"{m:.3f} [{lo:.3f}, {hi:.3f}]"


def _set_label(r) -> str:
    return VerdictSet(r.response_time_s, r.reference, bool(r.stiffness_term), r.travel_limit_m).label


def table4_reached(cfg, optima: pd.DataFrame) -> pd.DataFrame:
    """Per set: for each road, the 5-95 % band of the per-realisation optimal constant current, and whether
    every paper current lies inside its band."""
    rows = []
    for set_id, g in optima.groupby("set", sort=False):
        inside, cells = [], {}
        for road, gr in g.groupby("road", sort=False):
            med, lo, hi = band(gr["current_a"])
            paper = cfg.road(road).paper_current_a
            ok = paper is not None and lo <= paper <= hi
            inside.append(ok)
            cells[road] = f"{med:.3f} [{lo:.3f}, {hi:.3f}]" + (" ✓" if ok else "")
        rows.append({"set": set_id, **{k: g[k].iloc[0] for k in ("response_time_s", "reference", "stiffness_term",
                                                                   "travel_limit_m")},
                     **cells, "all_inside": all(inside)})
    return pd.DataFrame(rows)


def paragraph(cfg, best: pd.DataFrame, reached: pd.DataFrame) -> str:
    """The answer, with numbers: where the best semi-active law beats its reference on every road, on some, or
    on none, by how much under params.yaml's and the paper's conditions, and where Table 4 is reached."""
    v = cfg.verdict
    head, paper = headline_set(cfg), paper_set(cfg)
    n_roads = best["road"].nunique()

    def at(s):
        return best[(best["response_time_s"] == s.response_time_s) & (best["reference"] == s.reference)
                    & (best["stiffness_term"] == s.stiffness_term) & (best["travel_limit_m"] == s.travel_limit_m)]

    def describe(s, name):
        g = at(s)
        if g.empty:
            return f"{name} ({s.label}) is not in the study's grid."
        wins = g[g["verdict"] == "beats"]
        parts = ", ".join(f"{r.road} {_law(r.strategy, r.tuning)} {_ci(r.mean, r.lo, r.hi)}" for r in g.itertuples())
        return (f"Under {name} ({s.label}) the best semi-active law beats the reference on {len(wins)} of {n_roads} "
                f"roads: {parts}.")

    counts = best.groupby("set").apply(lambda g: int((g["verdict"] == "beats").sum()), include_groups=False)
    labels = {r.set: _set_label(r) for r in best.drop_duplicates("set").itertuples()}
    every = [labels[k] for k, n in counts.items() if n == n_roads]
    none = [labels[k] for k, n in counts.items() if n == 0]
    gain = best[best["verdict"] == "beats"]
    lines = [describe(head, "params.yaml's assumptions"), describe(paper, "the paper's conditions")]
    listed = lambda sets: f" ({'; '.join(sets)})" if sets else ""  # noqa: E731
    lines.append(f"Over the {len(counts)} assumption sets, semi-active control pays on every road under {len(every)}"
                 f"{listed(every)}, on no road under {len(none)}{listed(none)}, and on some roads under the other "
                 f"{len(counts) - len(every) - len(none)}.")
    inside = gain[gain["reference_excess"] <= 0]
    if not inside.empty:
        lines.append(f"Where it pays, the gain is {1 - inside['mean'].max():.1%} to {1 - inside['mean'].min():.1%} of "
                     "the reference's objective" + ("." if len(inside) == len(gain) else " where the reference keeps "
                                                    "inside the travel limit."))
    over = gain[gain["reference_excess"] > 0]
    if not over.empty:   # there the reference's own travel penalty is most of what the ratio measures
        lines.append(f"Where the reference exceeds the travel limit ({len(over)} (set, road) pairs: "
                     + ", ".join(f"{r.road} at {r.travel_limit_m * 1000:g} mm" for r in over.drop_duplicates(
                         ["road", "travel_limit_m"]).itertuples())
                     + f"), the best law's ratio is {over['mean'].min():.3f} to {over['mean'].max():.3f}: "
                     "mostly the reference's travel penalty, which the semi-active car avoids.")
    ok = reached[reached["all_inside"]]
    lines.append("The paper's four Table 4 currents all lie inside the 5–95 % bands of the per-realisation optimal "
                 "current under " + (f"{len(ok)} set(s): " + "; ".join(_set_label(r) for r in ok.itertuples())
                                     if len(ok) else "no set") + ".")
    return (f"{v.realisations} judging realisations per road, {v.tune_realisations} others for tuning, "
            f"{v.confidence:.0%} intervals of the paired ratio to the reference (below 1 = better). " + " ".join(lines))


def markdown(cfg, summary: pd.DataFrame, best: pd.DataFrame, reached: pd.DataFrame, route: pd.DataFrame) -> str:
    v, head = cfg.verdict, headline_set(cfg)
    roads = list(dict.fromkeys(best["road"]))
    lines = ["# Does semi-active control pay? — the verdict with intervals", "",
             f"Preset `{cfg.preset}`, params hash `{cfg.params_hash()}`. Regenerated by the `verdict` and "
             "`verdict_route` stages (`snakemake -j2 reports/verdict.md` or `dvc repro verdict_route`).", "",
             paragraph(cfg, best, reached), "",
             "Objective: eq. 4.1 with the road's Table 4 weights against the set's reference car, plus the GA's "
             "travel penalty (the reference's own eq. 4.1 is 1, plus its own penalty where it exceeds the travel limit); "
             "every figure is a strategy's objective over the reference's on the same realisation. Each law's gain is tuned on the tuning realisations by a "
             "bracketed sweep, both as one gain for every road and per road; the best law of a road is chosen on "
             "the tuning realisations and judged on the others. ✓ / **beats**: the interval lies below 1; worse: "
             "above 1.", "",
             "## The map: best semi-active law / reference", "",
             "![map](figures/verdict_map.png)", "",
             "| response time | reference | k·x | " + " | ".join(roads) + " |", "|---|---|---|" + "---|" * len(roads)]
    grid = best[best["travel_limit_m"] == head.travel_limit_m]
    for key, g in grid.groupby(["response_time_s", "reference", "stiffness_term"], sort=True):
        g = g.set_index("road")
        cells = [f"{_law(g.loc[r, 'strategy'], g.loc[r, 'tuning'])}: {_ci(g.loc[r, 'mean'], g.loc[r, 'lo'], g.loc[r, 'hi'])} "
                 f"{MARK[g.loc[r, 'verdict']]}; Table 4 {g.loc[r, 'table4_gain']:.3f} A: "
                 f"{_ci(g.loc[r, 'table4_mean'], g.loc[r, 'table4_lo'], g.loc[r, 'table4_hi'])}" if r in g.index else "—"
                 for r in roads]
        lines.append(f"| {key[0] * 1e3:g} ms {cfg.control.actuator} | {key[1]} | {'on' if key[2] else 'off'} | "
                     + " | ".join(cells) + " |")
    lines += ["", "## Travel limit (at params.yaml's other assumptions)", "",
              "| travel limit | " + " | ".join(roads) + " |", "|---|" + "---|" * len(roads)]
    travel = best[(best["response_time_s"] == head.response_time_s) & (best["reference"] == head.reference)
                  & (best["stiffness_term"] == head.stiffness_term)]
    for lim, g in travel.groupby("travel_limit_m", sort=True):
        g = g.set_index("road")
        cells = [f"{_law(g.loc[r, 'strategy'], g.loc[r, 'tuning'])} {_ci(g.loc[r, 'mean'], g.loc[r, 'lo'], g.loc[r, 'hi'])}; "
                 f"Table 4 {g.loc[r, 'table4_gain']:.3f} A, max excess {g.loc[r, 'max_constraint_excess']:.3f}"
                 if r in g.index else "—" for r in roads]
        lines.append(f"| {lim * 1e3:g} mm | " + " | ".join(cells) + " |")
    lines += ["", "## Every law under params.yaml's assumptions", "",
              "| strategy | " + " | ".join(roads) + " |", "|---|" + "---|" * len(roads)]
    hs = summary[(summary["set"] == 0) & (summary["strategy"] != "reference")]
    for (strategy, tuning), g in hs.groupby(["strategy", "tuning"], sort=False):
        g = g.set_index("road")
        cells = [f"{_ci(g.loc[r, 'mean'], g.loc[r, 'lo'], g.loc[r, 'hi'])} {MARK[g.loc[r, 'verdict']]} (gain "
                 f"{g.loc[r, 'gain']:.4g}, {g.loc[r, 'bracket']}; vs Table 4 "
                 f"{_ci(g.loc[r, 'vs_table4_mean'], g.loc[r, 'vs_table4_lo'], g.loc[r, 'vs_table4_hi'])})"
                 if r in g.index else "—" for r in roads]
        lines.append(f"| {_law(strategy, tuning)} | " + " | ".join(cells) + " |")
    edge = summary[summary["bracket"] == "edge"]
    lines += ["", "Bracket: *interior* (the best gain has worse gains on both sides), *lower/upper bound* (the best "
              "is at a physical bound: 0 A or 2 A, or a damping gain so high that the law saturates at 2 A), or "
              f"*edge* (not bracketed after {v.refine_rounds} refinements): "
              + (f"{len(edge)} (set, road, law) tunings end at an edge." if len(edge) else "none ends at an edge.")]
    tension = summary.groupby(["set", "road"])["tyre_tension_share"].max()
    flagged = tension[tension > 0.01]
    lines += ["", "## Tyre lift-off", "",
              f"The tyre is {'unilateral' if cfg.car.tyre_lift_off else 'linear'} (`car.tyre_lift_off`). Largest share "
              "of time any strategy's linear tyre force would be tensile (the wheel would leave the road): "
              + ", ".join(f"{r} {tension.xs(r, level='road').max():.2%}" for r in roads) + ". "
              + (f"**{len(flagged)} (set, road) pairs exceed 1 %**: the linear tyre pulls the road there; set "
                 "`car.tyre_lift_off: true` to model lift-off." if len(flagged) else "None exceeds 1 %.")]
    lines += ["", "## Where the paper's Table 4 currents fall", "",
              "Per-realisation optimal constant current, median [5–95 %] (✓: the paper's current inside):", "",
              "| assumption set | " + " | ".join(f"{r} (paper {cfg.road(r).paper_current_a})" for r in roads)
              + " | all inside |", "|---|" + "---|" * (len(roads) + 1)]
    for r in reached.itertuples():
        d = r._asdict()
        lines.append(f"| {_set_label(r)} | " + " | ".join(d.get(x, "—") for x in roads)
                     + f" | {'**yes**' if r.all_inside else 'no'} |")
    lines += ["", *route_lines(cfg, route), "",
              f"Every row: `{paths.VERDICT_TUNED}`, `{paths.VERDICT_JUDGED}`, `{paths.VERDICT_SUMMARY}`, "
              f"`{paths.VERDICT_OPTIMA}`, `{paths.VERDICT_ROUTE}`."]
    return "\n".join(lines) + "\n"


def route_lines(cfg, route: pd.DataFrame) -> list[str]:
    """The route table: every strategy's route objective over the route realisations, against passive and
    against Table 4 by the true road."""
    v = cfg.verdict
    lines = [f"## The route (Fig. 8) over {v.route_realisations} realisations", "",
             f"control.route on fresh realisations of its roads, params.yaml's assumptions. Recognisers: frames "
             f"drawn from a confusion matrix, then the control stage's {cfg.control.vote_frames}-frame vote. Route "
             "objective: eq. 4.1 per segment against the passive car, time-weighted, plus the travel penalty "
             "(passive = 1).", "",
             "| strategy | current chosen by | frame accuracy | route objective | vs passive | vs Table 4 by the true road |",
             "|---|---|---|---|---|---|"]
    measured = measured_roads(cfg)
    if measured:
        return lines[:2] + [f"Not run: control.route uses the measured road profile(s) {', '.join(measured)} "
                            "(`source: csv` or `crg`), which have no fresh realisations to draw."]
    for r in route.itertuples():
        acc = "—" if np.isnan(r.frame_accuracy) else f"{r.frame_accuracy:.3f}"
        lines.append(f"| {_law(r.strategy, 'one' if r.by == 'one gain' else 'scheduled')} | {r.by} | {acc} | "
                     f"{_ci(r.mean, r.lo, r.hi)} | {MARK[r.verdict]} | "
                     f"{_ci(r.vs_oracle_mean, r.vs_oracle_lo, r.vs_oracle_hi)} ({r.vs_oracle}) |")
    return lines
