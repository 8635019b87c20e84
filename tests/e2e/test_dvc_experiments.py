"""DVC experiments (workspace, --temp, --queue + dvc queue start) all land in the main project's MLflow store,
with the default store path (no MLFLOW_TRACKING_URI): the temp workspaces are deleted with their files."""

import csv
import io
import subprocess
import time

import pytest
from mlflow.tracking import MlflowClient

from roadsense import paths, tracking
from roadsense.testing import project_env
from tests.e2e.conftest import clone

pytestmark = pytest.mark.full   # the full tier (make test-all)


def _env(project):
    env = project_env(project)
    env.pop("MLFLOW_TRACKING_URI", None)  # the default store, <project>/mlflow.db, is what is under test
    env.pop("ROADSENSE_ROOT", None)  # a temp workspace is the stages' root: they run there
    return env


def dvc(project, *args, check=True, timeout=1800):
    proc = subprocess.run(["dvc", *args], cwd=project, env=_env(project), capture_output=True, text=True, timeout=timeout)
    if check and proc.returncode != 0:
        raise AssertionError(f"dvc {' '.join(args)} failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return proc


def git(project, *args):
    return subprocess.run(["git", "-c", "user.email=t@t", "-c", "user.name=t", *args], cwd=project, check=True,
                          capture_output=True, text=True)


@pytest.fixture(scope="module")
def exp_project(dvc_tiny, tmp_path_factory):
    """The session's `dvc repro` (default store: <project>/mlflow.db), cloned."""
    project, _ = clone(dvc_tiny[0], tmp_path_factory.mktemp("dvc-exp") / "project")
    git(project, "add", "dvc.lock")
    git(project, "commit", "-qm", "results")  # the baseline the experiments start from (its outputs in the cache)
    return project


def test_set_param_on_a_key_the_preset_sets_is_a_one_line_error(exp_project):
    proc = dvc(exp_project, "exp", "run", "-S", "ga.population=50", check=False)
    git(exp_project, "checkout", "params.yaml")
    assert proc.returncode != 0
    line = next(ln for ln in (proc.stdout + proc.stderr).splitlines() if "has no effect" in ln)
    assert "ga.population = 50" in line and "preset 'tiny' sets ga.population" in line and "conf/preset/tiny.yaml" in line


# the Fig. 3 rig's amplitude: read by damper, then suspension_report and reproduction only (3 stages per
# experiment; a road param reran ten, 4.7 min for the four experiments)
KEY = "damper_test.amplitude_m"


def test_workspace_temp_and_queued_grid_experiments_land_in_the_main_store(exp_project):
    project = exp_project
    dvc(project, "exp", "run", "-n", "ws", "-S", f"{KEY}=0.021")
    dvc(project, "exp", "run", "--temp", "-n", "tmp", "-S", f"{KEY}=0.022")
    dvc(project, "exp", "run", "--queue", "-S", f"{KEY}=0.023,0.024")  # a 2-point grid
    dvc(project, "queue", "start")
    t0 = time.time()
    while True:
        status = dvc(project, "queue", "status").stdout
        if "Queued" not in status and "Running" not in status:
            break
        assert time.time() - t0 < 1800, status
        time.sleep(5)
    assert status.count("Success") == 2, status
    # a queue worker's last writer may outlive it (its output goes to a log file): sync waits for it (docs/experiments.md)
    subprocess.run(["roadsense", "tracking", "sync"], cwd=project, env=_env(project), check=True, timeout=300)
    client = MlflowClient(tracking_uri=f"sqlite:///{project / 'mlflow.db'}")
    exp = client.get_experiment_by_name(tracking.EXPERIMENT)
    runs = client.search_runs([exp.experiment_id], max_results=1000)
    parents = {r.data.params[KEY]: r for r in runs if r.data.tags.get(tracking.ROLE_TAG) == "pipeline"}
    assert set(parents) == {"0.02", "0.021", "0.022", "0.023", "0.024"}  # the baseline's dvc repro, then each one
    for value, parent in parents.items():
        assert parent.info.status == "FINISHED", value  # ended by the last stage
        assert "control.recognition.objective" in parent.data.metrics and "table4.current_a.gravel" in parent.data.metrics
        stages = {r.info.run_name for r in runs if r.data.tags.get("mlflow.parentRunId") == parent.info.run_id}
        if value != "0.02":
            assert stages == {"damper", "suspension_report", "reproduction"}, value   # only what reads it reran
    for value, parent in parents.items():  # the stage ran with the experiment's value (its own config, logged)
        damper = next(r for r in runs if r.info.run_name == "damper" and r.data.tags["mlflow.parentRunId"] == parent.info.run_id)
        assert damper.data.params[KEY] == value and damper.data.params["damper_test.frequencies_hz"] == "[1.0]"  # tiny's
    assert not list((project / ".dvc/tmp/exps").rglob("mlflow.db"))
    shown = list(csv.DictReader(io.StringIO(dvc(project, "exp", "show", "--csv").stdout)))
    column = f"{paths.CONFIG}:{KEY}"   # the composed value each experiment's stages ran with
    assert {"0.021", "0.022", "0.023", "0.024"} <= {row[column] for row in shown}, shown
    # a key the preset sets: params.yaml says 200, the stages ran with tiny's 12, and DVC shows both
    assert {row[f"{paths.CONFIG}:ga.population"] for row in shown} == {"12"}, shown
    assert {row["params.yaml:ga.population"] for row in shown} == {"200"}, shown
