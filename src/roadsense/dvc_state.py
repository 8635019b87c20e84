"""One state for both front ends: a successful `snakemake` run is recorded in dvc.lock and the DVC cache.

Without it, `dvc status` after `snakemake -j2` lists every stage as changed (there is no dvc.lock),
`dvc repro` reruns the whole DAG and `dvc push` uploads nothing. The Snakefile's `onsuccess` calls
`record`, which runs `dvc commit -f` on the stages of the run's DAG: Snakemake has just made every one
of them up to date, so DVC may take their outputs as the results of their current deps and params.
(The other direction, DVC's outputs seen as current by Snakemake, is dag.refresh_params.)
"""

from __future__ import annotations

import subprocess
import sys

from . import repo_root
from .dag import write_config
from .io import one_line


def dvc_names(jobs) -> list[str]:
    """DVC stage names (`ga@gravel`) of Snakemake jobs given as (rule, wildcards dict) pairs."""
    from .dag import STAGES

    names = []
    for rule, wildcards in jobs:
        if rule in STAGES:
            names.append(f"{rule}@{wildcards['road']}" if STAGES[rule].per_road else rule)
    return sorted(set(names))


def skip_reason(cfg, threads: int | None = None) -> str | None:
    """Why this run's outputs must not go into dvc.lock, or None. `threads`: the fewest Snakemake granted a
    parallel stage (-jN caps them at N)."""
    from . import config, dag

    if not (repo_root() / ".dvc").is_dir():
        return "not a DVC project (no .dvc/)"
    if threads is not None and threads < cfg.stage_threads:
        return (f"the parallel stages ran on {threads} thread(s), not on stage_threads = {cfg.stage_threads} (-jN "
                "caps them at N), so their outputs are not what dvc.yaml's stages make; use -jN with N >= stage_threads")
    if cfg.model_dump(mode="json") != config.load().model_dump(mode="json"):
        return ("the run used --config values that params.yaml does not hold, so its outputs are not what dvc.yaml's "
                "stages make from params.yaml (dvc status lists them as changed; put the values in params.yaml "
                "and run snakemake again, or dvc repro)")
    if not dag.dvc_yaml_current(cfg):
        return "dvc.yaml does not match params.yaml: run `roadsense dvc-yaml`, then `dvc commit -f`"
    return None


def granted_threads(dag_jobs) -> int | None:
    """The fewest threads Snakemake granted a parallel stage among its DAG's jobs (-jN caps stage_threads at N)."""
    from . import dag

    return min((j.threads for j in dag_jobs if getattr(dag.STAGES.get(j.rule.name), "parallel", False)), default=None)


def record(cfg, jobs, threads: int | None = None) -> bool:
    """`dvc commit -f` the stages of the finished run's DAG; a note (never a failure) when it cannot be done:
    the outputs are good either way. True when dvc.lock was written."""
    try:
        return _record(cfg, jobs, threads)
    except Exception as exc:  # noqa: BLE001 — the run succeeded; only its DVC record is missing
        print(f"roadsense: warning: dvc.lock not updated ({one_line(exc, 300)}); the outputs are "
              "kept: run `dvc commit -f` to record them", file=sys.stderr)
        return False


def _record(cfg, jobs, threads: int | None) -> bool:
    names = dvc_names(jobs)
    reason = skip_reason(cfg, threads)
    if reason or not names:
        print(f"roadsense: dvc.lock not updated: {reason or 'no stage ran'}", file=sys.stderr)
        return False
    write_config(cfg)   # DVC's params file, recorded with the run (dag.config_stage)
    names = ["config", *names]
    # in a Python of its own (DVC's logging stays out of snakemake's); `dvc commit -f <targets>` re-reads dvc.yaml
    # and dvc.lock for each target (2.9 s each on a 2-core machine: 32 stages took 2 min 18 s, this takes 7 s)
    proc = subprocess.run([sys.executable, "-c", "import sys; from roadsense.dvc_state import commit; commit(sys.argv[1:])",
                           *names], cwd=repo_root(), capture_output=True, text=True)
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
        print(f"roadsense: warning: `dvc commit -f` of {len(names)} stages failed ({tail[0]}); the outputs are kept: "
              "run `dvc commit -f` to record them", file=sys.stderr)
        return False
    print(f"roadsense: {len(names)} stages recorded in dvc.lock and the DVC cache (dvc status: up to date)",
          file=sys.stderr)
    return True


def commit(names: list[str]) -> None:
    """`dvc commit --force --no-relink` of the named stages with one read of dvc.yaml and one write of dvc.lock
    (what `dvc commit -f` does for all stages when given no target). --no-relink: a relink rewrites every
    output in the targets' order, and an input rewritten after its consumer's outputs makes Snakemake rerun it."""
    from dvc.repo import Repo, lock_repo

    with Repo(str(repo_root())) as repo, lock_repo(repo):
        stages = {s.name: s for s in repo.index.stages}
        missing = sorted(set(names) - set(stages))
        if missing:
            raise SystemExit(f"dvc.yaml has no stage(s) {', '.join(missing)}")
        todo = [stages[n] for n in names]
        for stage in todo:
            stage.save()
            stage.commit(relink=False)
        for path, dvcfile in {s.dvcfile.path: s.dvcfile for s in todo}.items():  # one object per stage, not per file
            dvcfile.dump_stages([s for s in todo if s.dvcfile.path == path], update_pipeline=False)
