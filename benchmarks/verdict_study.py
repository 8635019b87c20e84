"""Wall time of the semi-active verdict (the `verdict` and `verdict_route` stages' computation) and of the
assumption study, at a preset: the whole study the reports' verdicts come from.

    python benchmarks/verdict_study.py                  # default preset
    python benchmarks/verdict_study.py --preset tiny

Prints the wall time of each part (tuning, judging, optimal currents, the route realisations, the assumption
study), the simulations each ran, peak memory, and the headline verdicts. The route's recognisers here are
the real-photo fallback (verdict.real_photo_accuracy) and a perfect one: the CNN's confusion needs the
vision DAG. Target: the whole study <= 5 min on 2 cores.
"""

import argparse
import resource
import time

import numpy as np

from roadsense import config
from roadsense.suspension import assumptions
from roadsense.control import route_verdict as rv
from roadsense.suspension import verdict as vd


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--preset", default="default")
    ap.add_argument("overrides", nargs="*")
    args = ap.parse_args()
    cfg = config.load([f"preset={args.preset}", *args.overrides])
    warm = config.load(["preset=tiny"])   # compile / load every kernel outside the timing
    vd.Study(warm).judge(vd.Study(warm).tune())
    assumptions.run(config.load(["preset=tiny", "assumptions.seeds=1"]), progress=False)
    times = {}
    study = vd.Study(cfg)
    t0 = time.perf_counter()
    tuned = study.tune()
    times["tune"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    judged = study.judge(tuned)
    times["judge"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    study.optimal_currents()
    times["optimal currents"] = time.perf_counter() - t0
    used = list(dict.fromkeys(s.road for s in cfg.control.route))
    recs = {"perfect": np.eye(len(used)), "real photos": rv.recogniser([], None, used, cfg.verdict.real_photo_accuracy)}
    t0 = time.perf_counter()
    route = rv.route_summary(rv.route_study(cfg, tuned, recs), cfg.verdict.confidence)
    times["route"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    assumptions.run(cfg, progress=False)
    times["assumption study"] = time.perf_counter() - t0
    best = vd.best_semi_active(vd.summarise(judged, tuned, cfg.verdict.confidence))
    total = sum(times.values())
    print(f"[verdict] preset {args.preset}: {len(study.sets)} sets, {len({s.setup for s in study.sets})} simulation "
          f"setups, {len(judged)} judged (strategy, realisation) rows, {cfg.verdict.route_realisations} routes")
    for k, v in times.items():
        print(f"[verdict] {k:18s} {v:7.1f} s")
    print(f"[verdict] total {total:.1f} s ({total / 60:.2f} min); peak RSS "
          f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    head = best[best["set"] == 0]
    print("[verdict] params.yaml's set, best law per road: " + ", ".join(
        f"{r.road} {r.strategy} {r.mean:.4f} [{r.lo:.4f}, {r.hi:.4f}] {r.verdict}" for r in head.itertuples()))
    oracle = route[(route["strategy"] == "constant") & (route["by"] == "true road")].iloc[0]
    print(f"[verdict] route, Table 4 by the true road: {oracle['mean']:.4f} [{oracle['lo']:.4f}, {oracle['hi']:.4f}]")


if __name__ == "__main__":
    main()
