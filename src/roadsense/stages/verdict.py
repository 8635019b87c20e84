"""The `verdict` and `verdict_route` stages: suspension/verdict.py's study, written to results/verdict/ and
reports/verdict.md."""

from __future__ import annotations

import re

import pandas as pd
from tqdm import tqdm

from .. import paths
from ..control import route_verdict as rv
from ..io import read_json, write_csv, write_json, write_text
from ..suspension import verdict as vd
from ..run_record import stage_run


def verdict(cfg) -> None:
    with stage_run("verdict", cfg) as run:
        study = vd.Study(cfg)
        n_setups = len({s.setup for s in study.sets})
        with tqdm(total=2 * n_setups + 1, desc="verdict", unit="step", mininterval=2.0) as bar:
            tuned = study.tune(bar.update)
            judged = study.judge(tuned, bar.update)
            optima = study.optimal_currents()
            bar.update()
        summary = vd.summarise(judged, tuned, cfg.verdict.confidence)
        best = vd.best_semi_active(summary)
        for path, frame in ((paths.VERDICT_TUNED, tuned), (paths.VERDICT_JUDGED, judged), (paths.VERDICT_SUMMARY, summary),
                            (paths.VERDICT_BEST, best), (paths.VERDICT_OPTIMA, optima)):
            write_csv(path, frame)
        head = best[best["set"] == 0]
        result = {**{f"headline.{r.road}.best_mean": r.mean for r in head.itertuples()},
                  **{f"headline.{r.road}.best_verdict": r.verdict for r in head.itertuples()},
                  "n_sets": int(best["set"].nunique()),
                  "n_set_roads_beating": int((best["verdict"] == "beats").sum()),
                  "n_tunings_at_edge": int((tuned["bracket"] == "edge").sum()),
                  "max_tyre_tension_share": float(summary["tyre_tension_share"].max())}
        write_json(paths.VERDICT_METRICS, result)
        from ..plots.suspension import verdict_map  # lazy: matplotlib

        p = vd.paper_set(cfg)
        verdict_map(best[best["travel_limit_m"] == vd.headline_set(cfg).travel_limit_m],
                    {"key": (p.reference, p.stiffness_term), "time": p.response_time_s}, paths.FIG_VERDICT_MAP)
        run.log_metrics({k: v for k, v in result.items() if isinstance(v, (int, float))})
        run.log_artifact(paths.VERDICT_SUMMARY, paths.FIG_VERDICT_MAP)
        print(f"verdict: {result['n_set_roads_beating']} of {len(best)} (set, road) pairs where the best semi-active "
              "law beats its reference")


def recognisers(cfg, roads: list[str]) -> dict:
    """The route's recognisers: the CNN's confusion on its validation images, and the real-photo one (the predict
    stage's confusion when predict.images is set and labelled, else verdict.real_photo_accuracy)."""
    cm = pd.read_csv(paths.CONFUSION).set_index("true")
    out = {"CNN (validation images)": rv.recogniser(list(cm.columns), cm.to_numpy(), roads, cfg.verdict.real_photo_accuracy)}
    labels, matrix = None, None
    if cfg.predict.images is not None:
        conf = read_json(paths.PREDICT_METRICS).get("confusion")
        if conf:
            labels, matrix = conf["labels"], conf["matrix"]
    name = "real photos (predict)" if matrix is not None else f"real photos ({cfg.verdict.real_photo_accuracy:.0%} accuracy)"
    out[name] = rv.recogniser(labels or [], matrix, roads, cfg.verdict.real_photo_accuracy)
    return out


def route(cfg) -> None:
    from ..report import verdict as report

    with stage_run("verdict_route", cfg) as run:
        tuned = pd.read_csv(paths.VERDICT_TUNED)
        used = list(dict.fromkeys(s.road for s in cfg.control.route))
        recs = recognisers(cfg, used)
        with tqdm(total=cfg.verdict.route_realisations, desc="verdict route", unit="route", mininterval=2.0) as bar:
            rows = rv.route_study(cfg, tuned, recs, bar.update)
        summary = rv.route_summary(rows, cfg.verdict.confidence)
        write_csv(paths.VERDICT_ROUTE, rows)
        write_csv(paths.VERDICT_ROUTE_SUMMARY, summary)
        best, optima = pd.read_csv(paths.VERDICT_BEST), pd.read_csv(paths.VERDICT_OPTIMA)
        reached = report.table4_reached(cfg, optima)
        write_text(paths.VERDICT_MD, report.markdown(cfg, pd.read_csv(paths.VERDICT_SUMMARY), best, reached, summary))
        slug = lambda text: re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")  # noqa: E731  (MLflow metric names)
        run.log_metrics({f"route.{r.strategy}.{slug(r.by)}": r.mean for r in summary.itertuples()})
        run.log_artifact(paths.VERDICT_MD, paths.VERDICT_ROUTE_SUMMARY)
        print(f"verdict route: {len(summary)} strategies over {cfg.verdict.route_realisations} routes; {paths.VERDICT_MD}")
