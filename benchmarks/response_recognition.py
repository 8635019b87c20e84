"""Road recognition from the car's response at a preset: both recognisers (linear band powers, 1-D CNN) on the
windows of response.window_s, per roughness mode (`class`: log-uniform across the class, params.yaml's default;
`geomean`: every drive at the class's geometric mean). Prints per model and mode: test accuracy (mean over test
drives, 95 % interval), the same at the speeds never trained on, ECE after temperature scaling, the largest error in
ISO classes, training time; and the simulation's wall time and throughput.

The currents are the GA's (results/suspension/ga/*.json) when a run left them, else Table 4's (said so).
Run: python benchmarks/response_recognition.py [--preset default] [--modes class geomean] [overrides ...]
"""

import argparse
import json
import resource
import time
from pathlib import Path

import numpy as np
import torch

from roadsense import config, paths
from roadsense.response import signals as S
from roadsense.response import study
from roadsense.stages import response as stage


def currents(cfg) -> tuple[np.ndarray, str]:
    files = [Path(paths.fill(paths.GA_RESULT, road=r)) for r in cfg.roads]
    if all(f.is_file() for f in files):
        return np.array([json.loads(f.read_text())["best_current_a"] for f in files]), "the GA's (results/)"
    return np.array([cfg.road(r).paper_current_a for r in cfg.roads]), "Table 4's (no GA results here)"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", default="default")
    ap.add_argument("--modes", nargs="+", default=["class", "geomean"])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("overrides", nargs="*")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print("mode     model   test accuracy [95 % interval]   unseen speeds [95 %]     ECE     max err  train [s]")
    for mode in args.modes:
        cfg = config.load([f"preset={args.preset}", f"response.roughness={mode}", *args.overrides])
        cur, origin = currents(cfg)
        t0 = time.perf_counter()
        drives, sig = S.simulate_all(cfg, cur)
        sim_s = time.perf_counter() - t0
        names = stage.classes(cfg)
        rank = study.iso_rank(cfg, names)
        split = {s: study.windows(cfg, drives, sig, names, s, cfg.response.window_s) for s in S.SPLITS}
        for kind in stage.KINDS:
            t1 = time.perf_counter()
            scored = study.train_and_score(cfg, kind, split, len(names))
            train_s = time.perf_counter() - t1
            m = study.summary(scored, cfg, cfg.verdict.confidence, rank)
            print(f"{mode:8s} {kind:7s} {m['accuracy_drive_mean']:.4f} [{m['accuracy_lo']:.4f}, {m['accuracy_hi']:.4f}]"
                  f"       {m['accuracy_unseen_drive_mean']:.4f} [{m['accuracy_unseen_lo']:.4f}, "
                  f"{m['accuracy_unseen_hi']:.4f}]  {m['ece']:.4f}  {m['max_class_distance']}        {train_s:.1f}")
        simulated = len(drives) * (cfg.simulation.settle_s + cfg.response.drive_s)
        print(f"{mode:8s} {len(drives)} drives ({m['n_test_drives']} test, {m['n_test_windows']} test windows) "
              f"simulated in {sim_s:.1f} s ({simulated / sim_s:.0f} s of driving per s); currents {origin}")
    print(f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


if __name__ == "__main__":
    main()
