"""One tiny DAG per front end for the whole e2e session (shared by the xdist workers): `make reproduce`
(Snakemake) and `dvc repro`, each from a fresh copy with `preset: tiny` committed in params.yaml. They are
never changed; a test module that changes files works on its own `clone` of one (outputs, .snakemake/,
dvc.lock, the DVC cache and the MLflow store copied, mtimes kept, so both tools take the clone as up to date)."""

import json
import os
import re
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest
import yaml
from filelock import FileLock

from roadsense import config, dag
from roadsense.testing import copy_kernel_cache, project_env
from tests.conftest import BIN, REPO, copy_project, run

# the stages of the default DAG (predict runs only when predict.images is set)
STAGES = dag.active_stages(config.load(["preset=tiny"]))
TINY = ["--config", "preset=tiny"]
LONG = 3000  # s: a whole tiny DAG takes ~1.5 min alone, 15+ on a shared 2-core machine


def commit_tiny_preset(project: Path) -> None:
    params = project / "params.yaml"
    params.write_text(params.read_text().replace("preset: default", "preset: tiny", 1))
    run(["git", "-c", "user.email=t@t", "-c", "user.name=t", "commit", "-qam", "tiny preset"], project)


def store_env(project: Path) -> dict[str, str]:
    return {"MLFLOW_TRACKING_URI": f"sqlite:///{project / 'mlflow.db'}"}


def make(target, project, env, *args, timeout=900):
    """A README command (`make reproduce`, `make test`) in a project copy, with the venv already installed:
    .venv links to the test's own venv and -o skips the install step."""
    if not (project / ".venv").exists():
        (project / ".venv").symlink_to(BIN.parent, target_is_directory=True)
    return run(["make", "-o", ".venv/bin/.installed", target, *args], project, env=env, timeout=timeout)


def clone(src: Path, dest: Path) -> tuple[Path, dict[str, str]]:
    """A copy of a finished project to change: (project, env with its own copy of the MLflow store). The
    copied store's runs keep their artifacts in `src`, which stays as it is for the session."""
    shutil.copytree(src, dest, symlinks=True)
    return dest, store_env(dest)


def built_once(tmp_path_factory, worker_id: str, name: str, build) -> tuple[Path, str]:
    """A session project that no test changes, built once for the whole run: with pytest-xdist (`make test`
    runs two workers) the first worker to need it builds it under a file lock in the run's shared temp
    folder (the parent of the workers' own), and the others wait for it and take the same folder.
    `worker_id`: xdist's fixture, "master" in a run without workers. build(folder) -> (project, output)."""
    if worker_id == "master":
        return build(tmp_path_factory.mktemp(name))
    shared = tmp_path_factory.getbasetemp().parent
    done = shared / f"{name}.json"
    with FileLock(str(shared / f"{name}.lock")):
        if not done.is_file():
            folder = shared / f"{name}-{worker_id}"  # a failed build's folder is not reused
            folder.mkdir()
            project, output = build(folder)
            done.write_text(json.dumps([str(project), output]))
    project, output = json.loads(done.read_text())
    return Path(project), output


def _smk_tiny(folder: Path) -> tuple[Path, str]:
    project = copy_project(folder / "a check out")
    commit_tiny_preset(project)
    proc = make("reproduce", project, store_env(project), "PRESET=tiny", timeout=LONG)
    copy_kernel_cache(project, REPO)  # the kernels it compiled, for the copies made after it
    return project, proc.stderr


def _dvc_tiny(folder: Path) -> tuple[Path, str]:
    project = copy_project(folder / "project")
    commit_tiny_preset(project)
    proc = run(["dvc", "repro"], project, env=store_env(project), timeout=LONG)
    copy_kernel_cache(project, REPO)
    return project, proc.stdout


@pytest.fixture(scope="session")
def smk_tiny(tmp_path_factory, worker_id):
    """The tiny DAG and its report as `make reproduce PRESET=tiny` makes them, in a checkout path with spaces:
    (project, `make`'s stderr, which holds Snakemake's)."""
    return built_once(tmp_path_factory, worker_id, "smk", _smk_tiny)


@pytest.fixture(scope="session")
def dvc_tiny(tmp_path_factory, worker_id):
    """The tiny DAG as `dvc repro` makes it: (project, dvc's stdout)."""
    return built_once(tmp_path_factory, worker_id, "dvc", _dvc_tiny)


def job_counts(dry_run_output: str) -> dict[str, int]:
    table = re.search(r"Job stats:\n.*?\n-+\s+-+\n(.*?)\n\s*total", dry_run_output, re.S)
    if not table:
        return {}
    return {name: int(n) for name, n in (line.split() for line in table.group(1).strip().splitlines())}


def ran_stages(out: str) -> set[str]:
    """The stages `dvc repro` ran, DVC's `config` stage aside (it composes results/config.yaml, DVC's params file,
    whenever params.yaml or a conf file changed; dag.config_stage)."""
    return set(re.findall(r"Running stage '([^']+)'", out)) - {"config"}


def expected_targets(project):
    roads = list(yaml.safe_load((project / "params.yaml").read_text())["roads"])
    return [p for s in STAGES.values() for p in dag._expand((*s.outs, *s.metrics), roads, None)]


def interrupt_after(cmd, project, env, ready, timeout=300, sig=signal.SIGINT):
    """Start `cmd`, wait until `ready()` holds (then a little longer), and Ctrl-C (or `sig`) its process group."""
    # a shell starts background jobs with SIGINT ignored, and an ignored signal stays ignored across exec:
    # restore the default so the Ctrl-C below reaches snakemake/dvc and the stage however pytest was started
    proc = subprocess.Popen(cmd, cwd=project, env=project_env(project, env), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.time()
    while not ready():
        assert proc.poll() is None, f"{cmd} ended before it could be interrupted"
        assert time.time() - t0 < timeout, "never got ready"
        time.sleep(0.2)
    time.sleep(0.3)
    os.killpg(proc.pid, sig)
    rc = proc.wait(120)
    for _ in range(300):   # the stage's own clean-up may outlive snakemake's exit: wait for the whole group
        if not _running_in_group(proc.pid):
            return rc
        time.sleep(0.1)
    pytest.fail(f"{cmd}: processes left 30 s after the interrupt")


def _running_in_group(pgid: int) -> bool:
    """A live (not zombie) process in process group `pgid` (Linux /proc)."""
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            state, _, group = stat.read_text().rsplit(")", 1)[1].split()[:3]
        except (OSError, IndexError):
            continue
        if int(group) == pgid and state != "Z":
            return True
    return False


def checkpoints(project):
    return list((project / "results/checkpoints/classifier").glob("*.pt"))


def temps(project):
    return [p for p in (project / "results").rglob(".*.tmp-*")]
