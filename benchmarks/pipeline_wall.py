"""Wall time of the DAG (or part of it) from clean, in a temp copy of the project, then the time of
the up-to-date check that follows (nothing changed: nothing may rerun).

With snakemake (default) it prints the total wall time plus each job's wall time and peak RSS from
Snakemake's benchmark files. Run from the repo root with the venv active:

    python benchmarks/pipeline_wall.py                      # whole DAG, default preset
    python benchmarks/pipeline_wall.py --target vision_report
    python benchmarks/pipeline_wall.py --preset tiny --tool dvc
"""

import argparse
import time

from roadsense.testing import run, stage_benchmarks, temp_project


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", default="default")
    ap.add_argument("--target", default="all")
    ap.add_argument("--tool", choices=("snakemake", "dvc"), default="snakemake")
    ap.add_argument("--keep", action="store_true", help="keep the temp copy")
    args = ap.parse_args()
    with temp_project("roadsense-wall-", args.keep) as (project, env):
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
        print(f"{args.tool} preset={args.preset} target={args.target}: total wall {wall:.1f} s ({wall / 60:.2f} min)")
        print(f"up-to-date check `{' '.join(check)}`: {check_s:.1f} s, nothing rerun: {idle}")
        for name, (s, rss) in sorted(stage_benchmarks(project).items(), key=lambda kv: -kv[1][0]):
            print(f"  {name:28s} {s:8.1f} s   max RSS {rss} MB")


if __name__ == "__main__":
    main()
