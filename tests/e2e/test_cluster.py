"""workflow/profiles/slurm: checked against the SLURM plugin's own validation (default run), and run, unchanged,
on a real single-node SLURM started on this machine (workflow/scripts/local-slurm.sh), with MLflow writing to a
real `mlflow server` (marker `cluster`: `make test-cluster`; needs root, installs slurm-wlm and munge with apt)."""

import contextlib
import os
import re
import signal
import subprocess
import time
from types import SimpleNamespace

import pytest
import yaml
from mlflow.tracking import MlflowClient
from snakemake_executor_plugin_slurm.utils import set_gres_string
from snakemake_executor_plugin_slurm.validation import validate_slurm_extra
from snakemake_interface_common.exceptions import WorkflowError

from roadsense import dag
from roadsense.testing import mlflow_server
from tests.conftest import REPO, copy_project, run
from tests.e2e.conftest import STAGES, TINY, expected_targets

PROFILE = REPO / "workflow/profiles/slurm/config.yaml"
SCRIPT = REPO / "workflow/scripts/local-slurm.sh"
# the stages that run the autoencoder or the CNN on classifier.device (issue 10's list)
GPU_STAGES = {"autoencoder", "decode", "classifier", "evaluate", "ablation", "control", "predict", "camera"}
# what a cluster without accounting needs (see the profile's comments); the profile itself is used as is
NO_ACCOUNTING = ["--slurm-status-command", "squeue", "--slurm-init-seconds-before-status-checks", "2"]


class _Resources(dict):
    """The plugin reads both job.resources.get("gres") and job.resources.gres."""

    def __getattr__(self, key):
        try:
            return self[key]
        except KeyError:
            raise AttributeError(key) from None


def _job(profile: dict, name: str):
    """A stand-in for the plugin's job object: the resources `name` gets from the profile."""
    return SimpleNamespace(name=name, resources=_Resources({**profile.get("default-resources", {}),
                                                            **profile.get("set-resources", {}).get(name, {})}))


def test_slurm_profile_asks_for_a_gpu_exactly_for_the_torch_stages_and_passes_the_plugins_validation():
    # the registry's torch stages, each of which picks the torch device
    assert {n for n, s in dag.STAGES.items() if s.torch} == GPU_STAGES
    profile = yaml.safe_load(PROFILE.read_text())
    assert set(profile["set-resources"]) <= set(dag.STAGES), "set-resources names a stage the registry lacks"
    assert "slurm_account" not in profile["default-resources"]   # guessed by the plugin, or none (no accounting)
    for name in dag.STAGES:
        job = _job(profile, name)
        validate_slurm_extra(job)                                  # what refused '--gres=gpu:1' in slurm_extra
        assert set_gres_string(job) == (" --gpus=1" if name in GPU_STAGES else ""), name
        assert job.resources["slurm_partition"] == ("gpu" if name in GPU_STAGES else "cpu"), name
    # the old profile's way is refused by the pinned plugin, so the check above can fail
    old = {"set-resources": {"classifier": {"slurm_extra": "'--gres=gpu:1'"}}}
    with pytest.raises(WorkflowError, match="generic-resources"):
        validate_slurm_extra(_job(old, "classifier"))


def test_slurm_profile_loads_in_a_snakemake_dry_run(tmp_path):
    project = copy_project(tmp_path)
    proc = run(["snakemake", "-n", "--profile", "workflow/profiles/slurm", *TINY], project)
    assert re.search(r"^total\s+\d+$", proc.stdout, re.M) and "dry-run" in proc.stdout


def _script(action: str, state, check=True) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(SCRIPT), action], env={**os.environ, "ROADSENSE_SLURM_DIR": str(state)},
                          capture_output=True, text=True, timeout=900)
    assert not check or proc.returncode == 0, f"local-slurm.sh {action} failed:\n{proc.stderr[-3000:]}"
    return proc


def _pids(state) -> dict[str, str]:
    out = _script("status", state).stdout
    return dict(line.split(": ") for line in out.strip().splitlines())


def _ours_running(state) -> list[str]:
    """Processes with the state dir on their command line (what the script starts)."""
    ps = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout.splitlines()
    return [p for p in ps if f"{state}/" in p]


@pytest.mark.cluster
def test_local_slurm_start_is_idempotent_and_stop_stops_only_its_own_daemons(tmp_path):
    state, other = tmp_path / "slurm", tmp_path / "other-munge"
    other.mkdir()
    try:
        _script("start", state)
        # a daemon this script did not start: a munged on its own socket (as a system one would be)
        subprocess.run(["mungekey", "--create", f"--keyfile={other / 'key'}"], check=True)
        subprocess.run(["munged", "--force", f"--socket={other / 'sock'}", f"--key-file={other / 'key'}",
                        f"--pid-file={other / 'pid'}", f"--log-file={other / 'log'}", f"--seed-file={other / 'seed'}"],
                       check=True)
        decoy = int((other / "pid").read_text())
        first = _pids(state)
        assert "stopped" not in first.values(), first
        _script("start", state)
        assert _pids(state) == first                               # idempotent: the same daemons
        _script("stop", state)
        assert set(_pids(state).values()) == {"stopped"} and not _ours_running(state)
        assert not os.path.lexists("/etc/slurm/slurm.conf")        # its link for job steps is gone
        os.kill(decoy, 0)                                          # the other munged still runs
        (state / "munged.pid").write_text(str(decoy))              # a stale pid file naming a process not ours
        _script("stop", state)
        os.kill(decoy, 0)
    finally:
        _script("stop", state, check=False)
        if (other / "pid").exists():   # the decoy is this test's to stop
            with contextlib.suppress(ProcessLookupError):
                os.kill(int((other / "pid").read_text()), signal.SIGTERM)


@pytest.fixture(scope="module")
def slurm(tmp_path_factory):
    """A single-node SLURM for this module, stopped afterwards however the tests end."""
    state = tmp_path_factory.mktemp("slurm")
    try:
        _script("start", state)
        yield {"ROADSENSE_SLURM_DIR": str(state), "SLURM_CONF": str(state / "slurm.conf")}
    finally:
        _script("stop", state, check=False)
        assert not _ours_running(state), "SLURM daemons left running"


def _slurm_jobs(env, run_id: str) -> list[dict]:
    """Every job of this snakemake run that slurmctld still holds (MinJobAge is an hour), as scontrol's fields."""
    out = subprocess.run(["scontrol", "-o", "show", "job"], env={**os.environ, **env}, capture_output=True,
                         text=True, check=True).stdout
    jobs = [dict(re.findall(r"(\w+)=(\S*)", line)) for line in out.splitlines() if line.strip()]
    return [j for j in jobs if j.get("JobName") == run_id]


@pytest.mark.cluster
def test_tiny_dag_runs_through_sbatch_and_logs_to_an_mlflow_server(slurm, tmp_path_factory):
    project = copy_project(tmp_path_factory.mktemp("cluster"))
    store = tmp_path_factory.mktemp("mlflow-server")
    with mlflow_server(f"sqlite:///{store / 'mlflow.db'}", store) as url:
        env = {**slurm, "MLFLOW_TRACKING_URI": url}
        t0 = time.time()
        run(["snakemake", "--profile", "workflow/profiles/slurm", *NO_ACCOUNTING, "--slurm-keep-successful-logs", *TINY],
            project, env=env, timeout=3600)
        wall = time.time() - t0
        client = MlflowClient(tracking_uri=url)
        runs = client.search_runs([client.get_experiment_by_name("roadsense").experiment_id], max_results=1000)
        report = next(r for r in runs if r.info.run_name == "suspension_report")
        artifacts = {a.path for a in client.list_artifacts(report.info.run_id)}   # served by the server's proxy

    log = max((project / ".snakemake/log").glob("*.snakemake.log"), key=os.path.getmtime).read_text()
    run_id = re.search(r"SLURM run ID: (\S+)", log).group(1)
    submitted = dict(re.findall(r"has been submitted with SLURM jobid (\d+) \(log: (.+?)\)\.", log))
    jobs = _slurm_jobs(slurm, run_id)
    names = [re.match(r"rule_([a-z_]+?)(?:_wildcards_.*)?$", j["Comment"]).group(1) for j in jobs]
    print(f"cluster run: {len(jobs)} SLURM jobs, {wall:.0f} s wall")
    # every stage job went through sbatch, ran and completed on the cluster; `all` is a local rule
    assert set(submitted) == {j["JobId"] for j in jobs}
    assert sorted(names) == sorted(n for n, s in STAGES.items() for _ in range(4 if s.per_road else 1))
    assert {j["JobState"] for j in jobs} == {"COMPLETED"}
    for job, name in zip(jobs, names):
        gpu = name in GPU_STAGES
        assert job["Partition"] == ("gpu" if gpu else "cpu"), (name, job["Partition"])
        assert ("gres:gpu:1" in job.get("TresPerJob", "")) == gpu, (name, job.get("TresPerJob"))
        assert f"rule {name}:" in open(submitted[job["JobId"]]).read()   # the job's own SLURM log
    assert not [t for t in expected_targets(project) if not (project / t).exists()]
    # MLflow: everything on the server (nothing in a local store), one parent run with one child per stage job
    assert not (project / "mlflow.db").exists() and (store / "mlflow.db").exists()
    parents = [r for r in runs if r.data.tags.get("roadsense.role") == "pipeline"]
    children = [r for r in runs if r.data.tags.get("roadsense.role") == "stage"]
    assert len(parents) == 1 and len(children) == len(jobs)
    assert {r.data.tags["mlflow.parentRunId"] for r in children} == {parents[0].info.run_id}
    assert "table4.md" in artifacts and any((store / "mlartifacts").rglob("table4.md"))
