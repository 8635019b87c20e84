"""The whole DAG on the tiny preset through the real snakemake and dvc binaries, in a temp copy."""

import json
import re

import pytest
import yaml
from mlflow.tracking import MlflowClient

from roadsense import dag
from tests.conftest import copy_project, run

TINY = ["--config", "preset=tiny"]


def job_counts(dry_run_output: str) -> dict[str, int]:
    table = re.search(r"Job stats:\n.*?\n-+\s+-+\n(.*?)\n\s*total", dry_run_output, re.S)
    if not table:
        return {}
    return {name: int(n) for name, n in (line.split() for line in table.group(1).strip().splitlines())}


def expected_targets(project):
    roads = list(yaml.safe_load((project / "params.yaml").read_text())["roads"])
    return [p for s in dag.STAGES.values() for p in dag._expand((*s.outs, *s.metrics), roads, None)]


@pytest.fixture(scope="module")
def smk_project(tmp_path_factory):
    project = copy_project(tmp_path_factory.mktemp("smk"))
    env = {"MLFLOW_TRACKING_URI": f"sqlite:///{project / 'mlflow.db'}"}
    run(["snakemake", "-j2", *TINY], project, env=env)
    return project, env


def test_snakemake_builds_every_output(smk_project):
    project, _ = smk_project
    missing = [t for t in expected_targets(project) if not (project / t).exists()]
    assert not missing
    table = (project / "results/suspension/table4.csv").read_text().splitlines()
    assert table[0].startswith("road,iso_class,w1,w2,current_a,paper_current_a") and len(table) == 5
    for road in ("asphalt", "pebble"):
        res = json.loads((project / f"results/suspension/ga/{road}.json").read_text())
        assert 0.0 <= res["best_current_a"] <= 2.0
    metrics = json.loads((project / "results/classifier/metrics.json").read_text())
    assert 0.0 <= metrics["accuracy"] <= 1.0 and metrics["n_val"] == 4 * 8 and metrics["input"] == "decoded"


def test_snakemake_second_run_has_nothing_to_do(smk_project):
    project, env = smk_project
    proc = run(["snakemake", "-n", *TINY], project, env=env)
    assert "Nothing to be done" in proc.stdout + proc.stderr


def test_snakemake_one_road_param_reruns_only_that_road(smk_project):
    project, env = smk_project
    proc = run(["snakemake", "-n", *TINY, 'overrides=["roads.gravel.weights=[0.4,0.6]"]'], project, env=env)
    assert job_counts(proc.stdout) == {"ga": 1, "simulate": 1, "suspension_report": 1, "all": 1}
    assert "wildcards: road=gravel" in proc.stdout and "road=asphalt" not in proc.stdout
    proc = run(["snakemake", "-n", *TINY, 'overrides=["ga.seed=5"]'], project, env=env)
    assert job_counts(proc.stdout) == {"ga": 4, "simulate": 4, "suspension_report": 1, "all": 1}


def test_snakemake_logged_one_mlflow_run_per_stage_under_one_parent(smk_project):
    project, env = smk_project
    client = MlflowClient(tracking_uri=env["MLFLOW_TRACKING_URI"])
    exp = client.get_experiment_by_name("roadsense")
    runs = client.search_runs([exp.experiment_id], max_results=1000)
    parents = [r for r in runs if r.data.tags.get("roadsense.role") == "pipeline"]
    children = [r for r in runs if r.data.tags.get("roadsense.role") == "stage"]
    assert len(parents) == 1
    assert sorted(r.info.run_name for r in children) == sorted(
        f"{s}@{road}" if dag.STAGES[s].per_road else s
        for s in dag.STAGES for road in (["asphalt", "cement", "gravel", "pebble"] if dag.STAGES[s].per_road else [None]))
    ga = next(r for r in children if r.info.run_name == "ga@gravel")
    assert ga.data.params["ga.population"] == "12" and "best_current_a" in ga.data.metrics
    assert len(client.get_metric_history(ga.info.run_id, "best_objective")) == 5  # generations + initial
    report = next(r for r in children if r.info.run_name == "suspension_report")
    assert "table4.md" in {a.path for a in client.list_artifacts(report.info.run_id)}


@pytest.fixture(scope="module")
def dvc_project(tmp_path_factory):
    project = copy_project(tmp_path_factory.mktemp("dvc"))
    params = project / "params.yaml"
    params.write_text(params.read_text().replace("preset: default", "preset: tiny", 1))
    run(["git", "commit", "-qam", "tiny preset"], project)
    env = {"MLFLOW_TRACKING_URI": f"sqlite:///{project / 'mlflow.db'}"}
    proc = run(["dvc", "repro"], project, env=env)
    return project, env, proc.stdout


def ran_stages(out: str) -> set[str]:
    return set(re.findall(r"Running stage '([^']+)'", out))


def test_dvc_repro_builds_every_output(dvc_project):
    project, _, out = dvc_project
    assert len(ran_stages(out)) == sum(4 if s.per_road else 1 for s in dag.STAGES.values())
    assert not [t for t in expected_targets(project) if not (project / t).exists()]


def test_dvc_nothing_changed_nothing_runs_and_one_road_param_reruns_only_that_road(dvc_project):
    project, env, _ = dvc_project
    assert "up to date" in run(["dvc", "status"], project, env=env).stdout
    assert ran_stages(run(["dvc", "repro"], project, env=env).stdout) == set()
    params = project / "params.yaml"
    params.write_text(params.read_text().replace("weights: [0.3, 0.7]", "weights: [0.4, 0.6]", 1))
    ran = ran_stages(run(["dvc", "repro"], project, env=env).stdout)
    assert {"ga@gravel", "suspension_report"} <= ran <= {"ga@gravel", "simulate@gravel", "suspension_report"}


def test_dvc_push_then_pull_into_a_fresh_clone(dvc_project, tmp_path):
    project, env, _ = dvc_project
    remote = tmp_path / "remote"
    run(["dvc", "remote", "modify", "--local", "local", "url", str(remote)], project)
    run(["dvc", "push"], project, env=env)
    run(["git", "add", "dvc.lock", "params.yaml"], project)
    run(["git", "-c", "user.email=t@t", "-c", "user.name=t", "commit", "-qm", "results"], project)
    clone = tmp_path / "clone"
    run(["git", "clone", "-q", str(project), str(clone)], tmp_path)
    run(["dvc", "remote", "modify", "--local", "local", "url", str(remote)], clone)
    run(["dvc", "pull"], clone, env=env)
    assert (clone / "reports/table4.md").read_text() == (project / "reports/table4.md").read_text()
    assert "up to date" in run(["dvc", "status"], clone, env=env).stdout
