"""The whole DAG on the tiny preset through the real snakemake binary and `make reproduce`, in a temp copy."""

import json
import os
import re
import signal
import urllib.request

import pandas as pd
import pytest
from mlflow.tracking import MlflowClient

from roadsense import config, dag, paths
from roadsense.testing import mlflow_server
from tests.conftest import copy_project, run
from tests.e2e.conftest import STAGES, TINY, checkpoints, clone, expected_targets, interrupt_after, job_counts, make, temps

@pytest.fixture(scope="module")
def smk_project(smk_tiny, tmp_path_factory):
    """The session's `make reproduce PRESET=tiny` (a checkout path with spaces), cloned: these tests change it."""
    return clone(smk_tiny[0], tmp_path_factory.mktemp("smk-clone") / "a check out")


def test_make_reproduce_passes_preset_to_both_snakemake_commands(smk_project):
    project, env = smk_project
    dry = make("reproduce", project, env, "PRESET=paper", "-n").stdout
    assert dry.count("--config preset=paper") == 2, dry   # the DAG and the report
    assert "--config" not in make("reproduce", project, env, "-n").stdout  # params.yaml's preset otherwise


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
    ctl = json.loads((project / "results/control/metrics.json").read_text())
    assert set(ctl) >= {"passive", "fixed", "recognition", "oracle", "recognition_accuracy", "n_frames"}
    assert ctl["passive"]["objective"] == pytest.approx(1.0) and ctl["oracle"]["wrong_current_s"] == 0.0
    assert ctl["route_length_m"] == pytest.approx(48.0) and ctl["n_frames"] == 30
    base = pd.read_csv(project / "results/suspension/baselines/table.csv")
    assert set(base["road"]) == {"asphalt", "cement", "gravel", "pebble", "route"}
    assert set(base.loc[base["road"] == "gravel", "strategy"]) == {"passive", "table4", "paper", "sky_onoff", "skyhook",
                                                                   "groundhook", "hybrid", "add"}
    route = base[base["road"] == "route"].set_index("strategy")["objective"]
    assert route["passive"] == pytest.approx(1.0)
    assert route["oracle"] == pytest.approx(ctl["oracle"]["objective"], rel=1e-9)   # the control stage's, computed apart
    study = (project / "reports/assumptions.md").read_text()
    inside = json.loads((project / "results/assumptions/metrics.json").read_text())["n_sets_all_paper_inside"]
    assert ("Sets that put all four paper currents inside" in study) == (inside > 0)
    assert ("No set puts all four paper currents inside" in study) == (inside == 0)
    assert "| geomean Gd, k·x on, spring 20000, passive Table 3 **(params.yaml)** |" in study
    abl = json.loads((project / "results/ablation/metrics.json").read_text())
    assert set(abl["decoded"]) >= {"accuracy", "train_s", "iterations", "autoencoder_s"} and "raw" in abl
    assert abl["decoded"]["iterations"] == abl["raw"]["iterations"]
    report = (project / "reports/reproduction.md").read_text()
    for needle in ("Preset `tiny`", "params hash", "git commit", "| asphalt | 0.7 | 0.3 |", "0.0489", "Claims of section 4.2",
                   "Ablation", "Recognition in the loop", "Semi-active baselines", "skyhook on-off", "assumption sets put all four",
                   "acceleration-driven (ADD)", "Decisions where the paper is silent"):
        assert needle in report, needle
    claim_rows = [line for line in report.split("## Claims of section 4.2")[1].split("## ")[0].splitlines()
                  if line.startswith("| ") and not line.startswith("| claim")]
    assert len(claim_rows) == 8
    assert all(line.rstrip(" |").rsplit("| ", 1)[1] in ("**holds**", "**fails**", "*undecided*") for line in claim_rows)
    opening = report.split("## Does semi-active control pay?")[1].split("## ")[0]
    assert "Under params.yaml's assumptions (20 ms, Table 3 passive" in opening and "of 4 roads" in opening
    verdict = (project / "reports/verdict.md").read_text()
    for needle in ("## The map", "## The route (Fig. 8) over 2 realisations", "real photos (60% accuracy)",
                   "## Tyre lift-off", "## Where the paper's Table 4 currents fall"):
        assert needle in verdict, needle
    summary = pd.read_csv(project / "results/verdict/summary.csv")
    assert set(summary["verdict"]) <= {"beats", "worse", "no difference"} and (summary["n"] == 3).all()
    for fig in dag.FIGURES:
        assert (project / fig).stat().st_size > 10_000, fig


def test_make_reproduce_report_has_every_figure_and_table_with_its_caption(smk_project):
    project, _ = smk_project
    html = (project / "reports/report.html").read_text(errors="replace")
    esc = lambda text: json.dumps(text)[1:-1]  # noqa: E731  (the report holds captions as JSON strings)
    missing = [f for f in dag.FIGURES if os.path.basename(f) not in html]
    assert not missing
    # every figure's caption, rendered, and with this run's params filled in (tiny's GA, not the default's)
    for fig, title in paths.FIGURES.items():
        opening = re.match(r"\*\*(.+?)\*\*", dag.report_caption(fig).read_text()).group(1)
        assert esc(f"<strong>{opening}</strong>") in html and esc(title) in html, fig
    ga = config.load(["preset=tiny"]).ga
    assert esc(f"({ga.population} individuals x\n{ga.generations} generations here)") in html
    assert esc('Run: <tt class="docutils literal">preset=tiny</tt>') in html
    # the three tables rendered from their CSVs, under their labels
    for path, label in dag.REPORT_TABLES.items():
        first_cell = (project / path).read_text().splitlines()[1].split(",")[0]
        assert esc(label) in html and f"<tr><td>{first_cell}</td>" in html, path


@pytest.mark.full
def test_make_test_runs_in_a_path_with_spaces(smk_project):
    project, env = smk_project   # params.yaml says preset: tiny here, so not a test of params.yaml's default
    env = {**env, "PYTEST_ADDOPTS": "-p no:cacheprovider tests/test_config.py::test_unknown_key_in_params_file"}
    out = make("test", project, env).stdout
    assert "1 passed" in out


@pytest.mark.full
def test_make_test_installs_and_runs_in_a_path_with_spaces(tmp_path):
    """The README's set-up from a fresh copy in a path with spaces, the install step included (venv + pinned
    install with uv, ~20 s), then the check that the install is the lock, through it."""
    project = copy_project(tmp_path / "a fresh check out")
    env = {"PYTEST_ADDOPTS": "-p no:cacheprovider tests/test_install.py::test_installed_versions_equal_the_lock"}
    out = run(["make", "test"], project, env=env, timeout=1800).stdout
    assert "1 passed" in out and (project / ".venv/bin/.installed").is_file()


def test_snakemake_second_run_has_nothing_to_do(smk_project):
    project, env = smk_project
    proc = run(["snakemake", "-n", *TINY], project, env=env)
    assert "Nothing to be done" in proc.stdout + proc.stderr


def test_snakemake_one_road_param_reruns_only_that_road(smk_project):
    project, env = smk_project
    proc = run(["snakemake", "-n", *TINY, 'overrides=["roads.gravel.weights=[0.4,0.6]"]'], project, env=env)
    # the response drives and the fused route run at every road's GA current
    downstream = {"suspension_report": 1, "baselines_report": 1, "assumptions": 1, "control": 1, "reproduction": 1,
                  "response_data": 1, "response": 1, "fusion": 1, "all": 1}
    # the verdict study judges with each road's weights (but never reads the GA's seed)
    assert job_counts(proc.stdout) == {"ga": 1, "simulate": 1, "baselines": 1, "verdict": 1, "verdict_route": 1,
                                       **downstream}
    assert "wildcards: road=gravel" in proc.stdout and "road=asphalt" not in proc.stdout
    proc = run(["snakemake", "-n", *TINY, 'overrides=["ga.seed=5"]'], project, env=env)
    assert job_counts(proc.stdout) == {"ga": 4, "simulate": 4, "baselines": 4, **downstream}


def test_snakemake_logged_one_mlflow_run_per_stage_under_one_parent(smk_project):
    project, env = smk_project
    client = MlflowClient(tracking_uri=env["MLFLOW_TRACKING_URI"])
    exp = client.get_experiment_by_name("roadsense")
    runs = client.search_runs([exp.experiment_id], max_results=1000)
    parents = [r for r in runs if r.data.tags.get("roadsense.role") == "pipeline"]
    children = [r for r in runs if r.data.tags.get("roadsense.role") == "stage"]
    assert len(parents) == 1
    assert sorted(r.info.run_name for r in children) == sorted(
        f"{s}@{road}" if STAGES[s].per_road else s
        for s in STAGES for road in (["asphalt", "cement", "gravel", "pebble"] if STAGES[s].per_road else [None]))
    ga = next(r for r in children if r.info.run_name == "ga@gravel")
    assert ga.data.params["ga.population"] == "12" and "best_current_a" in ga.data.metrics
    assert len(client.get_metric_history(ga.info.run_id, "best_objective")) == 5  # generations + initial
    report = next(r for r in children if r.info.run_name == "suspension_report")
    assert "table4.md" in {a.path for a in client.list_artifacts(report.info.run_id)}


def _get(url: str, body: dict | None = None) -> dict:
    req = urllib.request.Request(url, data=None if body is None else json.dumps(body).encode(),
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=10) as resp:
        return json.loads(resp.read())


@pytest.mark.full
def test_mlflow_server_rest_api_shows_two_pipeline_runs_side_by_side(smk_project):
    """A second pipeline run with one param changed; both, with their stage runs, read back over REST."""
    project, env = smk_project
    run(["snakemake", "-j2", *TINY, 'overrides=["control.vote_frames=1"]'], project, env=env)
    with mlflow_server(env["MLFLOW_TRACKING_URI"], project) as url:
        api = f"{url}/api/2.0/mlflow"
        exp = _get(f"{api}/experiments/get-by-name?experiment_name=roadsense")["experiment"]
        runs = _get(f"{api}/runs/search", {"experiment_ids": [exp["experiment_id"]], "max_results": 1000})["runs"]
        tags = lambda r: {t["key"]: t["value"] for t in r["data"].get("tags", [])}  # noqa: E731
        parents = [r for r in runs if tags(r).get("roadsense.role") == "pipeline"]
        assert len(parents) == 2
        assert len({tags(p)["params_hash"] for p in parents}) == 2
        children = {p["info"]["run_id"]: [r for r in runs if tags(r).get("mlflow.parentRunId") == p["info"]["run_id"]]
                    for p in parents}
        sizes = sorted(len(c) for c in children.values())
        # rerun: control, verdict_route and fusion (they vote with control.vote_frames too) and reproduction
        assert sizes == [4, sum(4 if s.per_road else 1 for s in STAGES.values())]
        second = next(c for c in children.values() if len(c) == 4)
        control = next(r for r in second if r["info"]["run_name"] == "control")
        params = {p["key"]: p["value"] for p in control["data"]["params"]}
        assert params["control.vote_frames"] == "1"
        hist = _get(f"{api}/metrics/get-history?run_id={control['info']['run_id']}&metric_key=recognition_accuracy")
        assert 0.0 <= hist["metrics"][0]["value"] <= 1.0


@pytest.mark.full
def test_snakemake_interrupted_training_leaves_nothing_complete_and_resumes(smk_project):
    project, env = smk_project
    # the target goes before --config, which takes every word after it; an epoch is ~0.1 s at tiny size
    cmd = ["snakemake", "-j2", "classifier", "--workflow-profile", "workflow/profiles/default", *TINY,
           'overrides=["classifier.epochs=40"]']
    model = project / "results/classifier/model.pt"
    rc = interrupt_after(cmd, project, env, lambda: bool(checkpoints(project)))
    assert rc != 0
    assert not model.exists() and not (project / "results/classifier/history.csv").exists()
    assert checkpoints(project) and not temps(project)  # the per-epoch checkpoint survives, no temp does
    run(cmd, project, env=env)
    log = (project / "results/logs/classifier.log").read_text()
    assert re.search(r"resuming from .* after epoch [1-9]", log)
    rows = sum(1 for _ in open(project / "results/classifier/history.csv")) - 1
    assert model.exists() and rows == 40 * 4 and not checkpoints(project)


@pytest.mark.full
def test_snakemake_sigterm_in_training_keeps_the_checkpoint(smk_project):
    """SIGTERM is what scancel and a SLURM time limit send to every process of the job: the stage unwinds
    like Ctrl-C (the test above resumes from such a checkpoint)."""
    project, env = smk_project
    cmd = ["snakemake", "-j2", "classifier", *TINY, 'overrides=["classifier.epochs=41"]']   # a fresh checkpoint
    assert not checkpoints(project)
    rc = interrupt_after(cmd, project, env, lambda: bool(checkpoints(project)), sig=signal.SIGTERM)
    assert rc != 0 and not (project / "results/classifier/model.pt").exists()
    assert checkpoints(project) and not temps(project)
    assert "roadsense classifier: stopped by SIGTERM" in (project / "results/logs/classifier.log").read_text()


@pytest.mark.full
def test_snakemake_sigterm_mid_write_leaves_no_temp(smk_project):
    """SIGTERM to the whole job (as scancel sends it) while augment writes its shards: the stage's temp
    folder goes too, not only the outputs snakemake knows of. (Last of the snakemake tests: augment's
    outputs are gone afterwards.)"""
    project, env = smk_project
    cmd = ["snakemake", "-j2", "augment", *TINY, 'overrides=["augment.train_per_class=20000","augment.shard_size=256"]']
    shard_temps = lambda: list((project / "results/vision/augmented").glob(".train.tmp-*"))  # noqa: E731
    rc = interrupt_after(cmd, project, env, lambda: bool(shard_temps()), sig=signal.SIGTERM)
    assert rc != 0 and not (project / "results/vision/augmented/train").exists()
    assert not temps(project)
    assert "stopped by SIGTERM" in (project / "results/logs/augment.log").read_text()
