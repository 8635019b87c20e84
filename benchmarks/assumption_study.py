"""Wall time of the assumption study (the `assumptions` stage's computation) at a preset.

    python benchmarks/assumption_study.py                 # default preset: 25 sets x 4 roads x 20 seeds + speeds
    python benchmarks/assumption_study.py --preset tiny

Prints wall time, how many optimisations it ran, and the headline medians. Target: <= 5 min on 2 cores.
"""

import argparse
import resource
import time

from roadsense import config
from roadsense.suspension import assumptions


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--preset", default="default")
    ap.add_argument("overrides", nargs="*")
    args = ap.parse_args()
    cfg = config.load([f"preset={args.preset}", *args.overrides])
    assumptions.run(config.load([f"preset={args.preset}", "assumptions.seeds=1", *args.overrides]), progress=False)  # compile
    t0 = time.perf_counter()
    optimal, claims = assumptions.run(cfg)
    wall = time.perf_counter() - t0
    table = assumptions.summary(cfg, optimal)
    head = table[table["headline"]].set_index("road")
    print(f"[assumptions] preset {args.preset}: {len(assumptions.assumption_sets(cfg))} sets, {len(optimal)} optimisations "
          f"(scan {cfg.assumptions.scan_coarse}+{cfg.assumptions.scan_fine}), {len(claims)} claim checks: "
          f"wall {wall:.1f} s, peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    print("[assumptions] params.yaml's set, median [5-95 %]: " + ", ".join(
        f"{r} {v.median_a:.3f} [{v.p5_a:.3f}, {v.p95_a:.3f}]" for r, v in head.iterrows()))


if __name__ == "__main__":
    main()
