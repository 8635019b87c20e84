"""Wall time of the DAG (or part of it) from clean, in a temp copy of the project, then the time of
the up-to-date check that follows (nothing changed: nothing may rerun).

With snakemake (default) it prints the total wall time plus each job's wall time and peak RSS from
Snakemake's benchmark files. Run from the repo root with the venv active:

    python benchmarks/pipeline_wall.py                      # whole DAG, default preset
    python benchmarks/pipeline_wall.py --target vision_report
    python benchmarks/pipeline_wall.py --preset tiny --tool dvc
"""

import argparse
import csv
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from roadsense.testing import copy_project, run  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", default="default")
    ap.add_argument("--target", default="all")
    ap.add_argument("--tool", choices=("snakemake", "dvc"), default="snakemake")
    ap.add_argument("--keep", action="store_true", help="keep the temp copy")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="roadsense-wall-"))
    project = copy_project(tmp / "project")
    env = {"MLFLOW_TRACKING_URI": f"sqlite:///{project / 'mlflow.db'}"}
    if args.tool == "dvc":
        params = project / "params.yaml"
        params.write_text(params.read_text().replace("preset: default", f"preset: {args.preset}", 1))
        build = ["dvc", "repro"] + ([] if args.target == "all" else [args.target])
        check = build
    else:
        build = ["snakemake", "-j2", args.target, "--config", f"preset={args.preset}"]
        check = ["snakemake", "-n", args.target, "--config", f"preset={args.preset}"]
    t0 = time.perf_counter()
    run(build, project, env=env, timeout=7200)
    wall = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = run(check, project, env=env).stdout
    check_s = time.perf_counter() - t0
    idle = "Nothing to be done" in out if args.tool == "snakemake" else "Running stage" not in out
    rows = []
    for tsv in sorted((project / "results/benchmarks").rglob("*.tsv")):
        with open(tsv) as fh:
            rec = next(csv.DictReader(fh, delimiter="\t"))
        rows.append((str(tsv.relative_to(project / "results/benchmarks"))[:-4], float(rec["s"]), rec["max_rss"]))
    print(f"{args.tool} preset={args.preset} target={args.target}: total wall {wall:.1f} s ({wall / 60:.2f} min)")
    print(f"up-to-date check `{' '.join(check)}`: {check_s:.1f} s, nothing rerun: {idle}")
    for name, s, rss in sorted(rows, key=lambda r: -r[1]):
        print(f"  {name:28s} {s:8.1f} s   max RSS {rss} MB")
    if not args.keep:
        subprocess.run(["rm", "-rf", str(tmp)], check=False)


if __name__ == "__main__":
    main()
