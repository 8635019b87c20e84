"""control.route over fresh realisations of its roads, with intervals: the verdict study's tuned strategies
(suspension/verdict.py) on the route, with the road recognised perfectly, by the CNN, or at real photos' error
rate. Every strategy's current goes through the same actuator."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..roads import iso8608, profile
from ..suspension import actuator as act
from ..suspension import metrics
from ..suspension import quarter_car as qc
from ..suspension import semi_active as sa
from ..suspension import verdict as vd
from ..suspension.intervals import call, interval
from . import route as rt
from .drive import drive


def recogniser(labels: list[str], matrix, roads: list[str], fallback_accuracy: float) -> np.ndarray:
    """Row-stochastic confusion over `roads` (rows: true road, columns: recognised road) from a measured
    confusion matrix (counts, classes named like roads); a road with no measured row gets fallback_accuracy on
    the diagonal and its errors spread evenly."""
    k = len(roads)
    even = np.full((k, k), (1.0 - fallback_accuracy) / max(k - 1, 1))
    np.fill_diagonal(even, fallback_accuracy if k > 1 else 1.0)
    if matrix is None:
        return even
    m = np.asarray(matrix, dtype=float)
    idx = [labels.index(r) if r in labels else -1 for r in roads]
    out = even.copy()
    for a, ia in enumerate(idx):
        if ia < 0 or m[ia].sum() == 0:
            continue
        row = np.array([m[ia, ib] if ib >= 0 else 0.0 for ib in idx])
        other = m[ia].sum() - row.sum()   # recognised as a class that is no road of the route: spread evenly
        row = row + other / k
        out[a] = row / row.sum()
    return out


def recognised_frames(confusion: np.ndarray, truth: np.ndarray, photo: np.ndarray, rng) -> np.ndarray:
    """Per frame the recognised road: one draw per photo from its road's row of the confusion, shared by every frame
    showing that photo (a photo's error repeats on each of its frames, as in the control and fusion stages; drawn
    per frame, the vote would average errors away that a camera repeats)."""
    _, first, back = np.unique(photo, return_index=True, return_inverse=True)
    draws = np.array([rng.choice(confusion.shape[1], p=confusion[truth[i]]) for i in first], dtype=int)
    return draws[back.ravel()]


ROUTE_COLUMNS = ["route", "strategy", "by", "objective", "mean_current_a", "frame_accuracy"]


def measured_roads(cfg) -> list[str]:
    """The route's roads that are measured profiles (source: csv or crg): the route study needs fresh realisations."""
    return sorted({s.road for s in cfg.control.route if cfg.road(s.road).source != "iso8608"})


def route_study(cfg, tuned: pd.DataFrame, recognisers: dict[str, np.ndarray], progress=None) -> pd.DataFrame:
    """control.route on `route_realisations` fresh realisations of its roads, under params.yaml's assumptions:
    per realisation and strategy the route objective (eq. 4.1 per segment against the passive car, plus the
    travel penalty; passive = 1). Strategies: the best fixed current ("constant one"), Table 4 by the true road
    and by each recogniser (frames drawn from its confusion matrix, then the control stage's vote), and each
    law at its one gain and road-scheduled by the true road and by each recogniser."""
    c, v, dt = cfg.control, cfg.verdict, cfg.simulation.dt_s
    if measured_roads(cfg):   # a measured profile has no fresh realisations to draw: no route study
        return pd.DataFrame(columns=ROUTE_COLUMNS)
    mine = tuned[tuned["set"] == 0]    # params.yaml's own assumptions (verdict.verdict_sets puts them first)
    gain = {(r.strategy, r.tuning, r.road): r.gain for r in mine.itertuples()}
    used = list(dict.fromkeys(s.road for s in c.route))
    car = metrics.car_from(cfg)
    actuator = act.Actuator.of(cfg)
    rows = []
    for n in range(v.route_realisations):
        seed = v.seed0 + 100_000 + n          # apart from the tuning and judging seeds
        profiles = {r: profile.synthesise(cfg, r, iso8608.realisation_seed(seed, r)) for r in used}
        route = rt.build([(s.road, s.length_m) for s in c.route], profiles, {r: cfg.road(r).speed_m_s for r in used})
        rs = drive(cfg, route)
        true_road = np.array(route.roads)[rs.segment]
        f_t = rt.frame_times(route, c.frame_rate_hz)
        f_true = np.array([used.index(route.roads[j]) for j in rt.seen_segments(route, f_t, c.preview_m)])
        photo, _ = rt.photo_stretches(route, f_t, c.preview_m, c.photo_every_m)
        rng = np.random.default_rng(seed)
        seen, accuracy = {"true road": true_road}, {"true road": 1.0}
        for name, conf in recognisers.items():   # recognised from the confusion, then the frames voted
            pred = recognised_frames(conf, f_true, photo, rng)
            cmd = rt.majority_vote(pred, c.vote_frames)
            seen[name] = np.array(used)[rt.schedule(rs.t, f_t, cmd)]
            accuracy[name] = float(np.mean(pred == f_true))

        def score(current, label, by):
            tr = qc.trace(rs.road_half, dt, car, metrics.mr_damper_from(cfg, current))
            rows.append({"route": n, "strategy": label, "by": by, "objective": rs.score(cfg, tr)[1],
                         "mean_current_a": float(np.mean(current[rs.keep])), "frame_accuracy": accuracy.get(by, np.nan)})

        score(np.full(len(rs.t), gain[("constant", "one", used[0])]), "constant", "one gain")
        for by, roads_now in seen.items():
            table4 = np.array([gain[("constant", "scheduled", r)] for r in roads_now])
            score(act.apply(table4, dt, actuator), "constant", by)
        for law in vd.STRATEGIES[1:]:
            schedules = {"one gain": np.full(len(rs.t), gain[(law, "one", used[0])])}
            schedules |= {by: np.array([gain[(law, "scheduled", r)] for r in roads_now]) for by, roads_now in seen.items()}
            settings = sa.Settings.of(law, np.zeros(len(schedules)))
            res = sa.configured(cfg, rs.road_half, settings, keep_currents=True,
                                gain_schedule=np.stack(list(schedules.values())))
            for j, by in enumerate(schedules):   # the applied currents replay exactly through qc.trace (tested)
                score(res["currents_a"][j], law, by)
        if progress:
            progress()
    return pd.DataFrame(rows)


def route_summary(route: pd.DataFrame, confidence: float) -> pd.DataFrame:
    """Per strategy: mean route objective [interval] and verdict against passive, and the paired ratio to
    Table 4 by the true road (the oracle) on the same routes."""
    cols = ["strategy", "by", "n", "mean", "lo", "hi", "verdict", "vs_oracle_mean", "vs_oracle_lo", "vs_oracle_hi",
            "vs_oracle", "frame_accuracy"]
    if route.empty:
        return pd.DataFrame(columns=cols)
    oracle = route[(route["strategy"] == "constant") & (route["by"] == "true road")].set_index("route")["objective"]
    rows = []
    for (strategy, by), g in route.groupby(["strategy", "by"], sort=False):
        m, lo, hi = interval(g["objective"], confidence)
        om, olo, ohi = interval(g["objective"].to_numpy() / oracle.reindex(g["route"]).to_numpy(), confidence)
        rows.append({"strategy": strategy, "by": by, "n": len(g), "mean": m, "lo": lo, "hi": hi, "verdict": call(lo, hi),
                     "vs_oracle_mean": om, "vs_oracle_lo": olo, "vs_oracle_hi": ohi, "vs_oracle": call(olo, ohi),
                     "frame_accuracy": float(g["frame_accuracy"].mean())})
    return pd.DataFrame(rows)
