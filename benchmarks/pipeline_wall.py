"""Wall time of the DAG (or part of it) from clean, in a temp copy of the project, then the time of
the up-to-date check that follows (nothing changed: nothing may rerun).

With snakemake (default) it prints the total wall time, then the schedule from Snakemake's benchmark files: each
job's start and end (its benchmark file is written as it ends; start = end - its wall), wall, CPU time (the
stage's own, the last line of its log: Snakemake's benchmark samples it and misses what ran after its last
sample) and peak RSS; the critical path (the longest chain of jobs through the stage registry's inputs and outputs, by their walls);
the wall against that path; and the cores busy on average (the jobs' CPU time over wall x cores). Run from the repo
root with the venv active:

    python benchmarks/pipeline_wall.py                      # whole DAG, default preset
    python benchmarks/pipeline_wall.py --target vision_report
    python benchmarks/pipeline_wall.py --preset tiny --tool dvc
    python benchmarks/pipeline_wall.py --project DIR        # the schedule of a finished `snakemake -j2` run in DIR
"""

import argparse
import time
from pathlib import Path

from roadsense import config
from roadsense.testing import critical_path, run, schedule, temp_project


def report(project: Path, cfg, cores: int) -> None:
    jobs = schedule(project, cfg)
    if not jobs:
        raise SystemExit(f"{project}/results/benchmarks: no benchmark files (run snakemake there first)")
    t0 = min(j["start"] for j in jobs.values())
    wall = max(j["end"] for j in jobs.values()) - t0
    print(f"  {'job':28s} {'start s':>8s} {'end s':>8s} {'wall s':>8s} {'CPU s':>8s} {'max RSS MB':>11s}")
    for job, j in sorted(jobs.items(), key=lambda kv: kv[1]["start"]):
        print(f"  {job:28s} {j['start'] - t0:8.1f} {j['end'] - t0:8.1f} {j['wall']:8.1f} {j['cpu']:8.1f} {j['rss']:>11s}")
    length, path = critical_path(jobs)
    cpu = sum(j["cpu"] for j in jobs.values())
    print(f"critical path {length:.1f} s: {' -> '.join(path)}")
    print(f"jobs' span {wall:.1f} s = {wall / length:.2f} x the critical path; cores busy on average "
          f"{100 * cpu / (wall * cores):.0f} % ({cpu:.0f} CPU s over {wall:.0f} s x {cores} cores)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", default="default")
    ap.add_argument("--target", default="all")
    ap.add_argument("--tool", choices=("snakemake", "dvc"), default="snakemake")
    ap.add_argument("--cores", type=int, default=2, help="snakemake -j, and the cores the busy share is of")
    ap.add_argument("--project", type=Path, help="only report the schedule of a finished snakemake run there")
    ap.add_argument("--keep", action="store_true", help="keep the temp copy")
    args = ap.parse_args()
    cfg = config.load([f"preset={args.preset}"], params_file=args.project / "params.yaml" if args.project else None)
    if args.project:   # its own params.yaml: the roads it ran are the jobs to look for
        return report(args.project, cfg, args.cores)
    with temp_project("roadsense-wall-", args.keep) as (project, env):
        if args.tool == "dvc":
            params = project / "params.yaml"
            params.write_text(params.read_text().replace("preset: default", f"preset: {args.preset}", 1))
            build = ["dvc", "repro"] + ([] if args.target == "all" else [args.target])
            check = build
        else:
            build = ["snakemake", f"-j{args.cores}", args.target, "--config", f"preset={args.preset}"]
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
        if args.tool == "snakemake":   # under DVC a stage drops its benchmark file (dag.drop_benchmark)
            report(project, cfg, args.cores)


if __name__ == "__main__":
    main()
