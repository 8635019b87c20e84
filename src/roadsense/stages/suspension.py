"""CLI glue for the suspension half: each function is one DAG stage (reads declared inputs,
writes declared outputs atomically, logs one MLflow run)."""

from __future__ import annotations

import numpy as np
import pandas as pd
from tqdm import tqdm

from .. import paths
from ..io import InputError, read_json, write_csv, write_json, write_text
from ..roads import profile
from ..suspension import ga, metrics, mr_damper
from ..suspension import quarter_car as qc
from ..run_record import stage_run


def road(cfg, name: str) -> None:
    r = cfg.road(name)
    with stage_run("road", cfg, name) as run:
        distance, elevation, meta = profile.build(cfg, name)
        out = paths.fill(paths.ROAD_CSV, road=name)
        write_csv(out, pd.DataFrame({"distance_m": distance, "elevation_m": elevation}))
        write_json(paths.fill(paths.ROAD_META, road=name), meta)
        run.log_metrics({k: meta[k] for k in ("gd_n0_fitted_m3", "rms_elevation_m")})
        print(f"road {name}: {r.source}, {len(distance)} samples, Gd(n0) fitted {meta['gd_n0_fitted_m3']:.3g} m^3")


def damper(cfg) -> None:
    t = cfg.damper_test
    with stage_run("damper", cfg) as run:
        loops = mr_damper.sinusoid_loops(t.currents_a, t.frequencies_hz, t.amplitude_m,
                                         cfg.mr_damper.sign_smoothing_m)
        write_csv(paths.DAMPER_LOOPS, loops)
        peak = loops.groupby("current_a")["force_n"].agg(lambda f: f.abs().max())
        run.log_metrics({f"peak_force_n_at_{i:g}A": v for i, v in peak.items()})


def _road_signal(cfg, name: str) -> np.ndarray:
    frame = pd.read_csv(paths.fill(paths.ROAD_CSV, road=name))
    return profile.time_signal(frame["distance_m"].to_numpy(), frame["elevation_m"].to_numpy(),
                               cfg.road(name).speed_m_s, cfg.simulation.dt_s)


def optimise(cfg, name: str) -> None:
    r, g = cfg.road(name), cfg.ga
    with stage_run("ga", cfg, name) as run:
        obj = metrics.Objective(_road_signal(cfg, name), cfg, r.weights)
        bar = tqdm(total=g.generations, desc=f"GA {name}", unit="gen", mininterval=1.0)
        res = ga.minimize(obj, tuple(g.current_bounds_a), g.population, g.generations, g.elites, g.crossover_p,
                          g.mutation_p, g.mutation_sigma_a, g.tournament_size, g.seed, progress=lambda _: bar.update())
        bar.close()
        best = obj.terms([res.best_x])
        result = {"road": name, "best_current_a": res.best_x, "objective": res.best_f,
                  "eq41": float(best["eq41"][0]), "constraint_excess": float(best["constraint_excess"][0]),
                  "weights": list(r.weights), "n_evaluations": res.n_evaluations,
                  "ratio": {m: float(best[f"ratio_{m}"][0]) for m in metrics.METRICS},
                  "rms_passive": dict(zip(metrics.METRICS, map(float, obj.passive))),
                  "rms_semi_active": dict(zip(metrics.METRICS, map(float, best["rms"][0])))}
        hist = pd.DataFrame({"generation": np.arange(len(res.history["best_f"])), **res.history})
        write_csv(paths.fill(paths.GA_HISTORY, road=name), hist)
        write_json(paths.fill(paths.GA_RESULT, road=name), result)
        run.log_metrics({"best_current_a": res.best_x, "objective": res.best_f})
        run.log_series("best_objective", res.history["best_f"])
        run.log_series("mean_objective", res.history["mean_f"])
        print(f"GA {name}: best current {res.best_x:.4f} A, objective {res.best_f:.4f} "
              f"({res.n_evaluations} evaluations)")


def simulate(cfg, name: str) -> None:
    """Passive vs semi-active (GA current) on this road: time series, PSDs, RMS."""
    sim = cfg.simulation
    with stage_run("simulate", cfg, name) as run:
        current = read_json(paths.fill(paths.GA_RESULT, road=name))["best_current_a"]
        signal = _road_signal(cfg, name)
        car = metrics.car_from(cfg)
        dampers = {"passive": qc.Damper.passive(cfg.car.passive_damping_n_s_per_m),
                   "semi_active": metrics.mr_damper_from(cfg, [current])}
        traces = {k: qc.trace(signal, sim.dt_s, car, d) for k, d in dampers.items()}
        keep = traces["passive"]["time_s"] >= sim.settle_s
        if keep.sum() < 2:
            raise InputError(f"roads.{name}: length_m / speed_m_s leaves no time after simulation.settle_s")
        cols = {"time_s": traces["passive"]["time_s"][keep], "road_m": traces["passive"]["road_m"][keep]}
        series = {"body_accel": "body_accel_m_s2", "suspension_deflection": "suspension_deflection_m",
                  "tyre_deflection": "tyre_deflection_m"}
        for strat, tr in traces.items():
            for m, col in series.items():
                cols[f"{m}_{strat}"] = tr[col][keep]
        frame = pd.DataFrame(cols)
        psd = {}
        for strat in traces:
            for m in ("body_accel", "tyre_deflection"):
                f, p = metrics.psd(frame[f"{m}_{strat}"].to_numpy(), sim.dt_s, sim.welch_segment_s)
                psd["frequency_hz"], psd[f"{m}_{strat}"] = f, p
        rms = {strat: {m: float(np.sqrt(np.mean(frame[f"{m}_{strat}"] ** 2))) for m in series} for strat in traces}
        rms["current_a"] = current
        rms["ratio"] = {m: rms["semi_active"][m] / rms["passive"][m] for m in series}
        write_csv(paths.fill(paths.SIM_TIMESERIES, road=name), frame)
        write_csv(paths.fill(paths.SIM_PSD, road=name), pd.DataFrame(psd))
        write_json(paths.fill(paths.SIM_RMS, road=name), rms)
        run.log_metrics({f"ratio_{m}": v for m, v in rms["ratio"].items()})
        run.log_metrics({f"rms_{s}_{m}": rms[s][m] for s in traces for m in series})


def report(cfg) -> None:
    """Table 4 next to the paper's, the RMS table and the Fig. 3/4b/11/12-style figures."""
    from ..plots import suspension as plots

    names = list(cfg.roads)
    with stage_run("suspension_report", cfg) as run:
        rows, rms_rows = [], []
        for name in names:
            r = cfg.road(name)
            res = read_json(paths.fill(paths.GA_RESULT, road=name))
            rms = read_json(paths.fill(paths.SIM_RMS, road=name))
            rows.append({"road": name, "iso_class": r.iso_class, "w1": r.weights[0], "w2": r.weights[1],
                         "current_a": res["best_current_a"], "paper_current_a": r.paper_current_a,
                         "objective": res["objective"],
                         "ratio_body_accel": rms["ratio"]["body_accel"],
                         "ratio_suspension_deflection": rms["ratio"]["suspension_deflection"],
                         "ratio_tyre_deflection": rms["ratio"]["tyre_deflection"]})
            for strat in ("passive", "semi_active"):
                rms_rows.append({"road": name, "strategy": strat, **{f"rms_{m}": v for m, v in rms[strat].items()}})
        table = pd.DataFrame(rows)
        write_csv(paths.TABLE4_CSV, table)
        write_csv(paths.RMS_CSV, pd.DataFrame(rms_rows))
        write_text(paths.TABLE4_MD, table4_markdown(table, cfg))
        headline = {f"{row.road}.current_a": row.current_a for row in table.itertuples()}
        headline |= {f"{row.road}.ratio_body_accel": row.ratio_body_accel for row in table.itertuples()}
        headline |= {f"{row.road}.ratio_tyre_deflection": row.ratio_tyre_deflection for row in table.itertuples()}
        write_json(paths.SUSPENSION_METRICS, headline)
        plots.fig3(paths.DAMPER_LOOPS, paths.FIG3)
        plots.fig4b({n: paths.fill(paths.ROAD_CSV, road=n) for n in names}, paths.FIG4B)
        plots.fig11({n: paths.fill(paths.SIM_TIMESERIES, road=n) for n in names}, paths.FIG11)
        plots.fig12({n: paths.fill(paths.SIM_PSD, road=n) for n in names}, paths.FIG12)
        run.log_metrics(headline)
        run.log_artifact(paths.TABLE4_CSV, paths.TABLE4_MD, paths.FIG3, paths.FIG4B, paths.FIG11, paths.FIG12)


def table4_markdown(table: pd.DataFrame, cfg) -> str:
    lines = [
        "# Table 4 — weighting coefficients and optimised control current",
        "",
        f"Preset `{cfg.preset}`, params hash `{cfg.params_hash()}`. GA: population {cfg.ga.population}, "
        f"{cfg.ga.generations} generations, {cfg.ga.elites} elites, crossover {cfg.ga.crossover_p}, "
        f"mutation {cfg.ga.mutation_p}, current in {list(cfg.ga.current_bounds_a)} A. Constraint: "
        f"{cfg.ga.deflection_sigmas:g} x RMS suspension deflection <= {cfg.ga.travel_limit_m} m. "
        f"Suspension spring {cfg.car.spring_n_per_m:g} N/m (Table 3 prints 2000 N/m; see params.yaml).",
        "",
        "Ratios are semi-active / passive RMS (below 1 = better than passive).",
        "",
        "| road | ISO class | w1 | w2 | our current [A] | paper current [A] | BA ratio | SWS ratio | DTD ratio |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in table.itertuples():
        paper = "—" if pd.isna(r.paper_current_a) else f"{r.paper_current_a:.4f}"
        lines.append(f"| {r.road} | {r.iso_class} | {r.w1:g} | {r.w2:g} | {r.current_a:.4f} | {paper} | "
                     f"{r.ratio_body_accel:.3f} | {r.ratio_suspension_deflection:.3f} | {r.ratio_tyre_deflection:.3f} |")
    return "\n".join(lines) + "\n"
