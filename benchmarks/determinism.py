"""Run-to-run determinism at a real preset (the tests check it on tiny only): the same Snakemake targets
run twice, each in its own clean temp copy of the project, one after the other; then every results file
is compared byte for byte. Run from the repo root with the venv active:

    python benchmarks/determinism.py                      # default preset, the vision DAG (evaluate)
    python benchmarks/determinism.py --targets evaluate ablation --preset default

Prints the files that differ (and, for JSON, the values that differ), the count that match, and each
run's wall time. Exit status 1 if anything differs beyond wall-clock fields: timing files (Snakemake
benchmarks, logs) are not compared, and a JSON key or CSV column in WALL_CLOCK (a stage's measured time)
may differ; files that differ only there are listed apart.
"""

import argparse
import hashlib
import io
import json
import re
import sys
import time
from pathlib import Path

import pandas as pd

from roadsense.testing import run, temp_project

SKIP_PARTS = {"benchmarks", "logs"}
SECONDS = re.compile(r"\d+(\.\d+)? s\b")
WALL_CLOCK = {"train_s", "elapsed_s", "duration_s", "train_wall_s", "autoencoder_s", "images_per_s"}


def digests(results: Path) -> dict[str, str]:
    return {str(p.relative_to(results)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(results.rglob("*")) if p.is_file() and not SKIP_PARTS & set(p.relative_to(results).parts)}


def json_diff(a: object, b: object, at: str = "") -> list[str]:
    """The differences between two JSON values, as "key: a vs b" lines; in text, durations ("129 s") are
    wall-clock too (the ablation's verdict quotes its CNN times)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for k in sorted(set(a) | set(b)) for d in json_diff(a.get(k), b.get(k), f"{at}.{k}")]
    if isinstance(a, str) and isinstance(b, str) and SECONDS.sub("N s", a) == SECONDS.sub("N s", b):
        return []
    return [] if a == b else [f"{at.lstrip('.')}: {a!r} vs {b!r}"]


def beyond_wall_clock(name: str, a: str, b: str) -> list[str]:
    """The differences of one file's two versions that are not wall-clock fields."""
    if name.endswith(".json"):
        return [d for d in json_diff(json.loads(a), json.loads(b)) if d.split(":")[0].split(".")[-1] not in WALL_CLOCK]
    if name.endswith(".csv"):
        fa, fb = (pd.read_csv(io.StringIO(t)) for t in (a, b))
        fa, fb = (f.drop(columns=[c for c in f.columns if c in WALL_CLOCK]) for f in (fa, fb))
        return [] if fa.equals(fb) else ["values differ beyond the wall-clock columns"]
    return ["bytes differ"]


def one_run(preset: str, targets: list[str], label: str) -> tuple[dict[str, str], dict[str, str], float]:
    """(digests, text of the JSON/CSV files, wall s) of one clean run."""
    with temp_project(f"roadsense-determinism-{label}-") as (project, env):
        since = time.time()
        run(["snakemake", "-j2", *targets, "--config", f"preset={preset}"], project, env=env, timeout=7200)
        wall = time.time() - since
        res = project / "results"
        sums = digests(res)
        return sums, {k: (res / k).read_text() for k in sums if k.endswith((".json", ".csv"))}, wall


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", default="default")
    ap.add_argument("--targets", nargs="+", default=["evaluate"])
    args = ap.parse_args()
    (da, ma, wa), (db, mb, wb) = (one_run(args.preset, args.targets, label) for label in ("a", "b"))
    changed = sorted(k for k in set(da) | set(db) if da.get(k) != db.get(k))
    def why(k):   # ma / mb hold the JSON and CSV texts only: any other file is compared by its digest
        if k not in da or k not in db:
            return ["in one run only"]
        return beyond_wall_clock(k, ma[k], mb[k]) if k in ma else ["bytes differ"]
    real = {k: why(k) for k in changed}
    differ = [k for k in changed if real[k]]
    print(f"preset {args.preset}, targets {' '.join(args.targets)}: run a {wa:.0f} s, run b {wb:.0f} s")
    print(f"{len(set(da) | set(db)) - len(changed)} results files identical, {len(changed) - len(differ)} differ "
          f"only in wall-clock fields ({', '.join(k for k in changed if not real[k]) or 'none'}), {len(differ)} differ")
    for k in differ:
        print(f"  {k}" + "".join(f"\n      {d}" for d in real[k][:8]))
    sys.exit(1 if differ else 0)


if __name__ == "__main__":
    main()
