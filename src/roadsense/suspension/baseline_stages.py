"""The `baselines` stages: the field's semi-active controllers (semi_active.py) next to passive, the
paper's road-recognised constant current (Table 4) and the oracle, per road and on control.route.

`baselines --road R` sweeps every law's gain and the constant current on road R (the Pareto front);
`baselines_report` tunes ONE gain per law (best mean objective over the roads: a car is tuned once, not
per road), compares them per road and on the route, and draws the fronts."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .. import paths
from ..io import read_json, write_csv, write_json
from ..tracking import stage_run
from . import actuator as act
from . import metrics
from . import quarter_car as qc
from . import semi_active as sa
from .stages import _road_signal

COLUMNS = ("objective", "eq41", "constraint_excess", "ratio_body_accel", "ratio_suspension_deflection",
           "ratio_tyre_deflection")


def _settings(cfg, name: str) -> tuple[list[str], sa.Settings]:
    """Row kinds and the controller settings of one road's sweep."""
    s, lo_hi = cfg.semi_active, cfg.ga.current_bounds_a
    ga_current = read_json(paths.fill(paths.GA_RESULT, road=name))["best_current_a"]
    kinds, parts = [], []

    def add(kind, law, gains):
        kinds.extend([kind] * len(np.atleast_1d(gains)))
        parts.append(sa.Settings.of(law, gains))

    add("constant", "constant", np.linspace(*lo_hi, s.constant_grid))
    add("table4", "constant", [ga_current])
    if cfg.road(name).paper_current_a is not None:
        add("paper", "constant", [cfg.road(name).paper_current_a])
    for law in s.laws:
        add(law, law, s.current_gains_a if sa.GAIN_UNIT[law] == "A" else s.damping_gains_n_s_per_m)
    return kinds, sa.Settings.concat(parts)


def _closed_loop(cfg, road_half, settings: sa.Settings, **kw) -> dict[str, np.ndarray]:
    m = cfg.mr_damper
    return sa.simulate(road_half, cfg.simulation.dt_s, metrics.car_from(cfg), settings, mix=cfg.semi_active.hybrid_mix,
                       current_bounds_a=cfg.ga.current_bounds_a, actuator=act.Actuator.of(cfg),
                       sign_smoothing_m=m.sign_smoothing_m, stiffness=m.stiffness_term, include_f0=m.include_f0, **kw)


def sweep(cfg, name: str) -> None:
    r = cfg.road(name)
    params = cfg.subtree(f"roads.{name}", "car", "simulation", "mr_damper", "ga", "semi_active",
                         "control.actuator", "control.response_time_s")
    with stage_run("baselines", cfg, name, params) as run:
        obj = metrics.Objective(_road_signal(cfg, name), cfg, r.weights)
        kinds, settings = _settings(cfg, name)
        res = _closed_loop(cfg, obj.road_half, settings, skip_s=cfg.simulation.settle_s)
        score = obj.score(res["rms"])
        frame = pd.DataFrame({"road": name, "kind": kinds, "gain": settings.gain, "mean_current_a": res["mean_current_a"],
                              **{f"rms_{m}": res["rms"][:, i] for i, m in enumerate(metrics.METRICS)},
                              **{c: score[c] for c in COLUMNS}})
        passive = pd.DataFrame([{"road": name, "kind": "passive", "gain": cfg.car.passive_damping_n_s_per_m,
                                 **{f"rms_{m}": v for m, v in zip(metrics.METRICS, obj.passive)},
                                 **{c: float(obj.score(obj.passive[None])[c][0]) for c in COLUMNS}}])
        frame = pd.concat([passive, frame], ignore_index=True)
        write_csv(paths.fill(paths.BASELINE_SWEEP, road=name), frame)
        best = frame.loc[frame.groupby("kind")["objective"].idxmin()]
        run.log_metrics({f"best_objective.{k}": v for k, v in zip(best["kind"], best["objective"])})
        print(f"baselines {name}: " + ", ".join(f"{k} {v:.4f}" for k, v in zip(best["kind"], best["objective"])))


def tuned_gains(sweeps: pd.DataFrame, laws) -> dict[str, float]:
    """Per law, the one gain with the lowest mean objective over the roads."""
    rows = sweeps[sweeps["kind"].isin(list(laws))]
    mean = rows.groupby(["kind", "gain"])["objective"].mean().reset_index()
    return {k: float(g.loc[g["objective"].idxmin(), "gain"]) for k, g in mean.groupby("kind")}


def _route_rows(cfg, gains: dict[str, float]) -> list[dict]:
    """Each law at its tuned gain on control.route, scored like the control stage (same route, same penalty)."""
    from ..control.stages import route_setup

    rs = route_setup(cfg)
    car, dt = metrics.car_from(cfg), cfg.simulation.dt_s
    table4 = {r: float(read_json(paths.fill(paths.GA_RESULT, road=r))["best_current_a"]) for r in cfg.roads}
    schedules = {"oracle": act.apply(np.array([table4[r] for r in rs.route.roads])[rs.segment], dt, act.Actuator.of(cfg))}
    for law, gain in gains.items():   # the controller's applied current per step replays exactly through qc.trace
        schedules[law] = _closed_loop(cfg, rs.road_half, sa.Settings.of(law, [gain]), keep_currents=True)["currents_a"][0]
    rows = [{"road": "route", "strategy": "passive", "gain": cfg.car.passive_damping_n_s_per_m,
             "objective": rs.score(cfg, rs.passive)[1], "mean_current_a": np.nan}]
    for s, current in schedules.items():
        tr = qc.trace(rs.road_half, dt, car, metrics.mr_damper_from(cfg, current))
        rows.append({"road": "route", "strategy": s, "gain": gains.get(s, np.nan), "objective": rs.score(cfg, tr)[1],
                     "mean_current_a": float(np.mean(current[rs.keep]))})
    return rows


def report(cfg) -> None:
    from ..plots import suspension as plots

    params = cfg.subtree("roads", "car", "simulation", "mr_damper", "ga", "semi_active", "control.route",
                         "control.actuator", "control.response_time_s")
    with stage_run("baselines_report", cfg, None, params) as run:
        sweeps = pd.concat([pd.read_csv(paths.fill(paths.BASELINE_SWEEP, road=r)) for r in cfg.roads], ignore_index=True)
        gains = tuned_gains(sweeps, cfg.semi_active.laws)
        rows = []
        for (road, kind), g in sweeps.groupby(["road", "kind"], sort=False):
            if kind == "constant":
                continue
            pick = g if kind in ("passive", "table4", "paper") else g[np.isclose(g["gain"], gains[kind])]
            row = pick.iloc[0]
            rows.append({"road": road, "strategy": kind, "gain": row["gain"],
                         **{c: row[c] for c in (*COLUMNS, "mean_current_a")}})
        rows += _route_rows(cfg, gains)
        table = pd.DataFrame(rows)
        write_csv(paths.BASELINE_TABLE, table)
        headline = {f"{r.road}.{r.strategy}.objective": float(r.objective) for r in table.itertuples()}
        write_json(paths.BASELINE_METRICS, {"tuned_gains": gains, **headline})
        plots.pareto(sweeps, gains, paths.FIG_PARETO)
        run.log_metrics(headline)
        run.log_artifact(paths.BASELINE_TABLE, paths.FIG_PARETO)
        print("baselines tuned gains: " + ", ".join(f"{k} {v:g} {sa.GAIN_UNIT[k]}" for k, v in gains.items()))
