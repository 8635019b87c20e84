"""The `baselines` stages: the field's semi-active controllers (semi_active.py) next to passive, the
paper's road-recognised constant current (Table 4) and the oracle, per road and on control.route.

`baselines --road R` sweeps every law's gain on road R, from semi_active's grids, extended and refined until
the best gain is interior or at a physical bound (verdict.bracket: the state is in the `bracket` column of the
law's best row), and the constant current across its bounds (the Pareto front); `baselines_report` puts each
law at its ONE gain for every road (the verdict stage's tuning under params.yaml's assumptions: a car is tuned
once, on realisations other than these roads) on each road and on the route, and draws the fronts. These are
single realisations; the intervals are the verdict stages'."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .. import paths
from ..io import read_json, write_csv, write_json
from ..suspension import actuator as act
from ..suspension import metrics
from ..suspension import quarter_car as qc
from ..suspension import semi_active as sa
from ..suspension import verdict as vd
from ..run_record import stage_run
from .routes import route_setup
from .suspension import _road_signal

COLUMNS = ("objective", "eq41", "constraint_excess", "ratio_body_accel", "ratio_suspension_deflection",
           "ratio_tyre_deflection")


def _frame(name: str, kinds: list[str], gains, res: dict, score: dict) -> pd.DataFrame:
    return pd.DataFrame({"road": name, "kind": kinds, "gain": gains, "mean_current_a": res["mean_current_a"],
                         **{f"rms_{m}": res["rms"][:, i] for i, m in enumerate(metrics.METRICS)},
                         **{c: score[c] for c in COLUMNS}})


def sweep(cfg, name: str) -> None:
    r, s = cfg.road(name), cfg.semi_active
    with stage_run("baselines", cfg, name) as run:
        obj = metrics.Objective(_road_signal(cfg, name), cfg, r.weights)
        fixed = {"constant": list(np.linspace(*cfg.ga.current_bounds_a, s.constant_grid)),
                 "table4": [read_json(paths.fill(paths.GA_RESULT, road=name))["best_current_a"]]}
        if r.paper_current_a is not None:
            fixed["paper"] = [r.paper_current_a]
        parts = []
        for kind, gains in fixed.items():
            res = sa.configured(cfg, obj.road_half, sa.Settings.of("constant", gains), skip_s=cfg.simulation.settle_s)
            parts.append(_frame(name, [kind] * len(gains), gains, res, obj.score(res["rms"])))
        seen: dict[str, dict[float, tuple]] = {law: {} for law in s.laws}

        def objectives(grids):
            out = {}
            for law, g in grids.items():
                todo = [x for x in g if x not in seen[law]]
                if todo:
                    res = sa.configured(cfg, obj.road_half, sa.Settings.of(law, todo), skip_s=cfg.simulation.settle_s)
                    for j, x in enumerate(todo):
                        seen[law][x] = {k: v[j] for k, v in res.items()}
                out[law] = np.array([[float(obj.score(seen[law][x]["rms"][None])["objective"][0]) for x in g]])
            return out

        best = vd.bracket(objectives, {law: (vd.start_grid(cfg, law), *vd.gain_bounds(cfg, law)) for law in s.laws},
                          cfg.verdict.refine_rounds)
        for law in s.laws:
            gains = sorted(seen[law])
            res = {k: np.array([seen[law][x][k] for x in gains]) for k in ("rms", "mean_current_a")}
            part = _frame(name, [law] * len(gains), gains, res, obj.score(res["rms"]))
            part["bracket"] = np.where(np.isclose(part["gain"], best[law][0][0]), best[law][0][2], "")
            parts.append(part)
        frame = pd.concat(parts, ignore_index=True)
        passive = pd.DataFrame([{"road": name, "kind": "passive", "gain": cfg.car.passive_damping_n_s_per_m,
                                 **{f"rms_{m}": v for m, v in zip(metrics.METRICS, obj.passive)},
                                 **{c: float(obj.score(obj.passive[None])[c][0]) for c in COLUMNS}}])
        frame = pd.concat([passive, frame], ignore_index=True)
        write_csv(paths.fill(paths.BASELINE_SWEEP, road=name), frame)
        best_rows = frame.loc[frame.groupby("kind")["objective"].idxmin()]
        run.log_metrics({f"best_objective.{k}": v for k, v in zip(best_rows["kind"], best_rows["objective"])})
        print(f"baselines {name}: " + ", ".join(f"{k} {v:.4f}" for k, v in zip(best_rows["kind"], best_rows["objective"]))
              + "; brackets: " + ", ".join(f"{law} {best[law][0][2]}" for law in s.laws))


def tuned_gains(cfg) -> dict[str, float]:
    """Per law, its one gain for every road: the verdict stage's tuning under params.yaml's assumptions."""
    t = pd.read_csv(paths.VERDICT_TUNED)
    t = t[(t["set"] == 0) & (t["tuning"] == "one") & t["strategy"].isin(list(cfg.semi_active.laws))]
    return {law: float(g["gain"].iloc[0]) for law, g in t.groupby("strategy", sort=False)}


def _route_rows(cfg, gains: dict[str, float]) -> list[dict]:
    """Each law at its tuned gain on control.route, scored like the control stage (same route, same penalty)."""
    rs = route_setup(cfg)
    car, dt = metrics.car_from(cfg), cfg.simulation.dt_s
    table4 = {r: float(read_json(paths.fill(paths.GA_RESULT, road=r))["best_current_a"]) for r in cfg.roads}
    schedules = {"oracle": act.apply(np.array([table4[r] for r in rs.route.roads])[rs.segment], dt, act.Actuator.of(cfg))}
    for law, gain in gains.items():   # the controller's applied current per step replays exactly through qc.trace
        schedules[law] = sa.configured(cfg, rs.road_half, sa.Settings.of(law, [gain]), keep_currents=True)["currents_a"][0]
    rows = [{"road": "route", "strategy": "passive", "gain": cfg.car.passive_damping_n_s_per_m,
             "objective": rs.score(cfg, rs.passive)[1], "mean_current_a": np.nan}]
    for s, current in schedules.items():
        tr = qc.trace(rs.road_half, dt, car, metrics.mr_damper_from(cfg, current))
        rows.append({"road": "route", "strategy": s, "gain": gains.get(s, np.nan), "objective": rs.score(cfg, tr)[1],
                     "mean_current_a": float(np.mean(current[rs.keep]))})
    return rows


def report(cfg) -> None:
    from ..plots import suspension as plots

    with stage_run("baselines_report", cfg) as run:
        sweeps = pd.concat([pd.read_csv(paths.fill(paths.BASELINE_SWEEP, road=r)) for r in cfg.roads], ignore_index=True)
        gains = tuned_gains(cfg)
        rows, tuned_rows = [], []
        for (road, kind), g in sweeps.groupby(["road", "kind"], sort=False):
            if kind in ("passive", "table4", "paper"):
                row = g.iloc[0]
                rows.append({"road": road, "strategy": kind, "gain": row["gain"],
                             **{c: row[c] for c in (*COLUMNS, "mean_current_a")}})
        for road in cfg.roads:   # each law at its one gain on the DAG's road
            obj = metrics.Objective(_road_signal(cfg, road), cfg, cfg.road(road).weights)
            for law, gain in gains.items():
                res = sa.configured(cfg, obj.road_half, sa.Settings.of(law, [gain]), skip_s=cfg.simulation.settle_s)
                sc = obj.score(res["rms"])
                row = {"road": road, "strategy": law, "gain": gain, **{c: float(sc[c][0]) for c in COLUMNS},
                       "mean_current_a": float(res["mean_current_a"][0])}
                rows.append(row)
                tuned_rows.append({**row, "kind": law})
        rows += _route_rows(cfg, gains)
        table = pd.DataFrame(rows)
        write_csv(paths.BASELINE_TABLE, table)
        headline = {f"{r.road}.{r.strategy}.objective": float(r.objective) for r in table.itertuples()}
        write_json(paths.BASELINE_METRICS, {"tuned_gains": gains, **headline})
        plots.pareto(sweeps, pd.DataFrame(tuned_rows), paths.FIG_PARETO)
        run.log_metrics(headline)
        run.log_artifact(paths.BASELINE_TABLE, paths.FIG_PARETO)
        print("baselines tuned gains: " + ", ".join(f"{k} {v:g} {sa.GAIN_UNIT[k]}" for k, v in gains.items()))
