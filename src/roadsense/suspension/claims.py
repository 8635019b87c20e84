"""The qualitative claims of section 4.2 (Figs. 11, 12, Table 4) as measurable quantities.

Each claim is a set of named quantities (one per road, or per pair of roads) and the side of a threshold the
paper says they lie on. On one realisation a claim holds when every quantity is on that side; over many
independent realisations (`judge`) it holds when every quantity's confidence interval is on that side,
fails when any interval lies on the other side, and is undecided otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from .intervals import interval

GOOD, POOR = ("asphalt", "cement"), ("gravel", "pebble")
ORDER = ("asphalt", "cement", "gravel", "pebble")


@dataclass(frozen=True)
class Claim:
    text: str
    values: dict[str, float]   # quantity name (a road, or "asphalt→cement") -> value; empty: roads not configured
    threshold: float
    below: bool                # the paper says each value is below the threshold (else above)
    unit: str = ""

    @property
    def holds(self) -> bool | None:
        if not self.values:
            return None
        return all((v < self.threshold) == self.below for v in self.values.values())

    @property
    def numbers(self) -> str:
        if not self.values:
            return "roads not configured"
        return ", ".join(f"{k} {v:.3f}{self.unit}" for k, v in self.values.items())


def claims(table4: pd.DataFrame, band_ratio) -> list[Claim]:
    """The claims on one realisation. table4: per road current_a and the semi-active / passive RMS ratios;
    band_ratio(road, column, band): semi-active over passive mean PSD in a frequency band."""
    t = table4.set_index("road")
    have = lambda roads: all(r in t.index for r in roads)  # noqa: E731
    out = []

    def ratio(text, roads, col, below):
        out.append(Claim(text, {r: float(t.loc[r, col]) for r in roads} if have(roads) else {}, 1.0, below))

    ratio("Comfort better on asphalt and cement (RMS body-accel ratio < 1, Fig. 11a)", GOOD, "ratio_body_accel", True)
    ratio("Body acceleration degraded on gravel and pebble (ratio > 1, Fig. 11a)", POOR, "ratio_body_accel", False)
    ratio("Tyre deflection reduced on gravel and pebble (RMS ratio < 1, Fig. 11c)", POOR, "ratio_tyre_deflection", True)
    close = {}
    if have(GOOD):
        for r in GOOD:
            close[f"{r} SWS"] = abs(float(t.loc[r, "ratio_suspension_deflection"]) - 1)
            close[f"{r} DTD"] = abs(float(t.loc[r, "ratio_tyre_deflection"]) - 1)
    out.append(Claim("Suspension and tyre deflection on asphalt/cement similar to passive (|ratio − 1| < 0.1, "
                     "Fig. 11b/c)", close, 0.1, True))
    for roads, col, band, below, text in [
            (GOOD, "body_accel", (1.0, 2.0), True, "Body PSD lower in 1–2 Hz on asphalt/cement (Fig. 12a/b)"),
            (GOOD, "tyre_deflection", (10.0, 15.0), False,
             "Tyre-deflection PSD higher in 10–15 Hz on asphalt/cement (Fig. 12a/b)"),
            (POOR, "tyre_deflection", (5.0, 25.0), True,
             "Tyre-deflection PSD lower at high frequency (5–25 Hz) on gravel/pebble (Fig. 12c/d)")]:
        out.append(Claim(text, {r: band_ratio(r, col, band) for r in roads} if have(roads) else {}, 1.0, below))
    order = [r for r in ORDER if r in t.index]
    steps = {f"{a}→{b}": float(t.loc[b, "current_a"] - t.loc[a, "current_a"]) for a, b in zip(order, order[1:])}
    out.append(Claim("Optimal current rises from asphalt to pebble (Table 4; current steps > 0)", steps, 0.0, False,
                     " A"))
    return out


def judge(values: pd.DataFrame, confidence: float) -> pd.DataFrame:
    """values: one row per (claim, quantity, realisation) with columns claim, text, quantity, value, threshold,
    below. Returns per claim: each quantity's mean [interval] and the verdict (holds / fails / undecided)."""
    rows = []
    for (claim, text), g in values.groupby(["claim", "text"], sort=True):
        parts, sides = [], []
        for q, gq in g.groupby("quantity", sort=False):
            m, lo, hi = interval(gq["value"], confidence)
            thr, below = float(gq["threshold"].iloc[0]), bool(gq["below"].iloc[0])
            right = hi < thr if below else lo > thr
            wrong = lo > thr if below else hi < thr
            sides.append("right" if right else "wrong" if wrong else "open")
            parts.append(f"{q} {m:.3f} [{lo:.3f}, {hi:.3f}]")
        verdict = ("holds" if all(s == "right" for s in sides) else "fails" if "wrong" in sides else "undecided")
        rows.append({"claim": claim, "text": text, "n": int(g.groupby("quantity")["value"].size().min()),
                     "intervals": "; ".join(parts), "verdict": verdict})
    return pd.DataFrame(rows)


def long_rows(claims_: list[Claim], **key) -> list[dict]:
    """One row per (claim, quantity): the input of judge."""
    return [{**key, "claim": j, "text": c.text, "quantity": q, "value": v, "threshold": c.threshold, "below": c.below}
            for j, c in enumerate(claims_) for q, v in c.values.items()]

