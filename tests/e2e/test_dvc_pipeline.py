"""The whole DAG on the tiny preset through the real dvc binary, in a temp copy. A module of its own so that
pytest-xdist builds this DAG on one worker while the other builds the Snakemake one (tests/conftest.py puts
both modules first)."""

import json
import re

import pytest

from roadsense import config
from tests.conftest import run
from tests.e2e.conftest import STAGES, checkpoints, clone, expected_targets, interrupt_after, ran_stages


@pytest.fixture(scope="module")
def dvc_project(dvc_tiny, tmp_path_factory):
    """The session's `dvc repro`, cloned: these tests change it."""
    project, env = clone(dvc_tiny[0], tmp_path_factory.mktemp("dvc-clone") / "project")
    return project, env, dvc_tiny[1]


def test_dvc_repro_builds_every_output(dvc_project):
    project, _, out = dvc_project
    assert len(ran_stages(out)) == sum(4 if s.per_road else 1 for s in STAGES.values()) and "Running stage 'config'" in out
    assert not [t for t in expected_targets(project) if not (project / t).exists()]


def test_dvc_nothing_changed_nothing_runs_and_one_road_param_reruns_only_that_road(dvc_project):
    """Of the four roads' GA stages only gravel's reruns, and what is stale after it is gravel's branch and the stages
    that gather every road (the full tier's `dvc exp run` test reruns that branch)."""
    project, env, _ = dvc_project
    assert "up to date" in run(["dvc", "status"], project, env=env).stdout
    assert ran_stages(run(["dvc", "repro"], project, env=env).stdout) == set()
    params = project / "params.yaml"
    params.write_text(params.read_text().replace("weights: [0.3, 0.7]", "weights: [0.4, 0.6]", 1))
    out = run(["dvc", "repro", "ga"], project, env=env).stdout   # `ga`: the foreach group, ga@<road> for every road
    assert ran_stages(out) == {"ga@gravel"} and "Running stage 'config'" in out
    stale = set(json.loads(run(["dvc", "status", "--json"], project, env=env).stdout))
    assert {"simulate@gravel", "baselines@gravel", "suspension_report", "reproduction"} <= stale, stale
    assert not {s for s in stale if "@" in s and not s.endswith("@gravel")}, stale
    # DVC shows the values the stages ran with: the composed config, the preset's where it overrides params.yaml
    diff = json.loads(run(["dvc", "params", "diff", "--all", "--json"], project, env=env).stdout)
    composed, typed = ({k: v["new"] for k, v in diff[f].items()} for f in ("results/config.yaml", "params.yaml"))
    assert composed["roads.gravel.weights"] == "[0.4, 0.6]", composed   # DVC prints a list once (dag.dvc_param_keys)
    assert composed["ga.population"] == config.load(["preset=tiny"]).ga.population != typed["ga.population"]


@pytest.mark.full
def test_dvc_push_then_pull_into_a_fresh_clone(dvc_project, tmp_path):
    project, env, _ = dvc_project
    stale = set(json.loads(run(["dvc", "status", "--json"], project, env=env).stdout))
    assert ran_stages(run(["dvc", "repro"], project, env=env).stdout) >= stale  # what the param edit above left stale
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


@pytest.mark.full
def test_dvc_exp_run_set_param_then_metrics_and_plots_diff(dvc_project, tmp_path):
    project, env, _ = dvc_project   # HEAD holds dvc.lock and the metrics (committed by the push/pull test)
    out = run(["dvc", "exp", "run", "-n", "comfort-gravel", "-S", "roads.gravel.weights=[0.9,0.1]"], project, env=env).stdout
    assert ran_stages(out) >= {"ga@gravel", "suspension_report", "control", "reproduction"}
    assert not ran_stages(out) & {"ga@asphalt", "classifier", "images"}
    diff = json.loads(run(["dvc", "metrics", "diff", "--json"], project, env=env).stdout)
    # the gravel segments' eq. 4.1 weights changed, so the route objectives did
    assert "recognition.objective" in diff.get("results/control/metrics.json", {}), diff
    assert "comfort-gravel" in run(["dvc", "exp", "show", "--csv"], project, env=env).stdout
    plots = json.loads(run(["dvc", "plots", "diff", "--json", "-o", str(tmp_path / "plots")], project, env=env).stdout)
    for title in ("GA convergence (best objective per generation)", "CNN training (Fig. 9)"):
        assert plots["data"][title][0]["revisions"] == ["workspace", "HEAD"]


@pytest.mark.full
def test_dvc_interrupted_training_is_redone_on_the_next_repro(dvc_project):
    project, env, _ = dvc_project
    tiny = project / "conf/preset/tiny.yaml"
    tiny.write_text(tiny.read_text().replace("  epochs: 2\n", "  epochs: 40\n", 1))
    rc = interrupt_after(["dvc", "repro", "classifier"], project, env, lambda: bool(checkpoints(project)))
    assert rc != 0 and not (project / "results/classifier/model.pt").exists()
    out = run(["dvc", "repro", "classifier"], project, env=env).stdout
    assert re.search(r"resuming from .* after epoch [1-9]", out)
    assert (project / "results/classifier/model.pt").exists()
    assert "up to date" in run(["dvc", "status", "classifier"], project, env=env).stdout
