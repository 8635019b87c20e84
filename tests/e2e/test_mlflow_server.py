"""The tiny DAG writing to a real `mlflow server` (the documented way for clusters): what the runs say over
REST and in the UI (headless Chromium), the registered models, and tracking faults with real stages."""

import html
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import time
import urllib.request

import pytest

from roadsense import config, dag, run_record, tracking
from tests.conftest import BIN, copy_project, run

pytestmark = pytest.mark.full   # the full tier (make test-all)

TINY = ["--config", "preset=tiny"]


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _get(url: str, body: dict | None = None) -> dict:
    req = urllib.request.Request(url, data=None if body is None else json.dumps(body).encode(),
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=30) as resp:
        return json.loads(resp.read())


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    home = tmp_path_factory.mktemp("mlflow-server")
    port = _free_port()
    proc = subprocess.Popen([str(BIN / "mlflow"), "server", "--backend-store-uri", f"sqlite:///{home / 'server.db'}",
                             "--artifacts-destination", str(home / "artifacts"), "--host", "127.0.0.1",
                             "--port", str(port), "--workers", "1"],
                            cwd=home, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    try:
        for _ in range(480):
            try:
                urllib.request.urlopen(f"{url}/health", timeout=5)
                break
            except OSError:
                assert proc.poll() is None, "mlflow server exited"
                time.sleep(0.5)
        else:
            pytest.fail("mlflow server did not come up in 240 s")
        yield url
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(60)


@pytest.fixture(scope="module")
def pipeline(server, tmp_path_factory):
    """Three invocations: the tiny DAG, a rerun with one param changed, and a run whose control stage fails."""
    project = copy_project(tmp_path_factory.mktemp("smk-server"))
    env = {"MLFLOW_TRACKING_URI": server}
    run(["snakemake", "-j2", *TINY], project, env=env)
    run(["snakemake", "-j2", *TINY, 'overrides=["control.vote_frames=1"]'], project, env=env)
    ga = project / "results/suspension/ga/asphalt.json"
    good = ga.read_text()
    ga.write_text("{ not json")  # the control stage reads it: that run fails
    failed = run(["snakemake", "-j2", *TINY, 'overrides=["control.vote_frames=2"]'], project, env=env, check=False)
    ga.write_text(good)
    assert failed.returncode != 0
    return project, env


def _tags(r):
    return {t["key"]: t["value"] for t in r["data"].get("tags", [])}


def _runs(api, exp_id):
    return _get(f"{api}/runs/search", {"experiment_ids": [exp_id], "max_results": 1000})["runs"]


def test_pipeline_runs_over_rest_tell_the_truth(server, pipeline):
    project, _ = pipeline
    api = f"{server}/api/2.0/mlflow"
    exp = _get(f"{api}/experiments/get-by-name?experiment_name=roadsense")["experiment"]
    assert {t["key"]: t["value"] for t in exp["tags"]}[tracking.KIND_TAG] == "custom_model_development"
    runs = _runs(api, exp["experiment_id"])
    parents = sorted((r for r in runs if _tags(r).get(tracking.ROLE_TAG) == "pipeline"), key=lambda r: r["info"]["start_time"])
    assert [p["info"]["status"] for p in parents] == ["FINISHED", "FINISHED", "FAILED"]
    head = run(["git", "rev-parse", "HEAD"], project).stdout.strip()
    for p, vote in zip(parents, ("3", "1", "2")):
        params = {x["key"]: x["value"] for x in p["data"]["params"]}
        assert params["control.vote_frames"] == vote and params["ga.population"] == "12"  # the full composed config
        assert _tags(p)["mlflow.source.git.commit"] == head and p["info"]["end_time"] >= p["info"]["start_time"]
        files = {f["path"] for f in _get(f"{api}/artifacts/list?run_id={p['info']['run_id']}").get("files", [])}
        assert files == {"config.yaml", "requirements.lock"}
    headline = {"table4.current_a.asphalt", "table4.current_a.pebble", "autoencoder.val_psnr_db", "classifier.accuracy",
                "control.recognition.objective", "control.fixed.objective", "control.oracle.objective"}
    first, second, failed = ({m["key"]: m["value"] for m in p["data"].get("metrics", [])} for p in parents)
    assert headline <= set(first) and headline <= set(second) and failed == {}
    assert first["table4.current_a.asphalt"] == second["table4.current_a.asphalt"]  # same GA, not rerun
    children = [r for r in runs if _tags(r).get("mlflow.parentRunId") == parents[0]["info"]["run_id"]]
    assert len(children) == sum(4 if s.per_road else 1 for s in dag.active_stages(config.load(["preset=tiny"])).values()) and all(c["info"]["status"] == "FINISHED" for c in children)
    for c in children:  # real durations, inside the pipeline run's
        assert parents[0]["info"]["start_time"] <= c["info"]["start_time"] < c["info"]["end_time"] <= parents[0]["info"]["end_time"]
    cnn = next(c for c in children if c["info"]["run_name"] == "classifier")
    assert cnn["info"]["end_time"] - cnn["info"]["start_time"] >= 500
    models = {m["name"] for m in _get(f"{api}/registered-models/search")["registered_models"]}
    assert models == {"roadsense-autoencoder", "roadsense-classifier"}


def test_registered_models_load_with_mlflow_pytorch(server, pipeline):
    import mlflow
    import mlflow.pytorch
    import torch

    mlflow.set_tracking_uri(server)
    cnn = mlflow.pytorch.load_model("models:/roadsense-classifier/1")
    ae = mlflow.pytorch.load_model("models:/roadsense-autoencoder/1")
    x = torch.rand(3, 3, 32, 32)
    with torch.no_grad():
        assert ae(x).shape == x.shape and cnn(ae(x)).shape == (3, 4)


def _chromium() -> str:
    """Debian's chromium, installed here if missing (a test needing a package installs it)."""
    if not shutil.which("chromium"):
        subprocess.run(["apt-get", "update", "-qq"], check=True, timeout=600)
        subprocess.run(["apt-get", "install", "-y", "-qq", "chromium"], check=True, timeout=1200,
                       env={**os.environ, "DEBIAN_FRONTEND": "noninteractive"})
    return shutil.which("chromium")


def _page_text(url: str) -> str:
    """What the page shows once its scripts ran: the rendered DOM's text."""
    dom = subprocess.run([_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--dump-dom",
                          "--virtual-time-budget=20000", url], capture_output=True, text=True, timeout=300).stdout
    text = re.sub(r"<(script|style)[^>]*>.*?</\1>", " ", dom, flags=re.S)
    return " ".join(html.unescape(re.sub(r"<[^>]+>", " ", text)).split())


def test_mlflow_ui_opens_on_the_pipeline_runs(server, pipeline):
    project, env = pipeline
    url = run(["roadsense", "tracking", "url", "--base", server], project, env=env).stdout.strip()
    text = _page_text(url)
    print(f"{url}\n{text[:1500]}")
    assert "Send your first trace" not in text
    names = re.findall(r"pipeline smk-[\w-]+", text)
    assert len(set(names)) == 3, text[:3000]  # the three pipeline runs, their stages folded under them
    assert "Runs" in text and "matching runs" in text


def test_stage_with_server_down_keeps_outputs_and_sync_replays_it(server, pipeline):
    project, env = pipeline
    out = project / "results/suspension/damper_loops.csv"
    out.unlink()
    down = {"MLFLOW_TRACKING_URI": f"http://127.0.0.1:{_free_port()}"}
    t0 = time.time()
    proc = run(["roadsense", "damper", "preset=tiny"], project, env=down)
    wall = time.time() - t0
    print(f"roadsense damper with the server down: {wall:.1f} s")
    assert out.is_file() and "MLflow write failed" in proc.stderr and wall < 30
    assert len(list((project / tracking.SPOOL).glob("*.json"))) == 1
    synced = run(["roadsense", "tracking", "sync"], project, env=env)
    assert "1 spooled record(s) written" in synced.stdout
    api = f"{server}/api/2.0/mlflow"
    exp = _get(f"{api}/experiments/get-by-name?experiment_name=roadsense")["experiment"]["experiment_id"]
    damper = [r for r in _runs(api, exp) if r["info"]["run_name"] == "damper"]
    assert len(damper) == 2 and all(r["info"]["status"] == "FINISHED" for r in damper)


def test_snakemake_with_server_down_succeeds_in_seconds_and_replays_later(server, pipeline):
    project, env = pipeline
    down = {"MLFLOW_TRACKING_URI": f"http://127.0.0.1:{_free_port()}"}
    t0 = time.time()
    proc = run(["snakemake", "-j2", *TINY, 'overrides=["ga.seed=3"]'], project, env=down)
    wall = time.time() - t0
    jobs = len(re.findall(r"Finished jobid", proc.stdout + proc.stderr))
    spooled = len(list((project / tracking.SPOOL).glob("*.json")))
    print(f"snakemake, {jobs} jobs, MLflow server down: {wall:.1f} s, {spooled} records spooled")
    assert spooled == jobs - 1  # every job but `all`
    run(["roadsense", "tracking", "sync"], project, env=env)
    api = f"{server}/api/2.0/mlflow"
    exp = _get(f"{api}/experiments/get-by-name?experiment_name=roadsense")["experiment"]["experiment_id"]
    runs = _runs(api, exp)
    parent = [r for r in runs if _tags(r).get(tracking.ROLE_TAG) == "pipeline"
              and {p["key"]: p["value"] for p in r["data"]["params"]}.get("ga.seed") == "3"]
    assert len(parent) == 1 and parent[0]["info"]["status"] == "FINISHED"
    kids = [r for r in runs if _tags(r).get("mlflow.parentRunId") == parent[0]["info"]["run_id"]]
    assert len(kids) == jobs - 1 and "control.recognition.objective" in {m["key"] for m in parent[0]["data"]["metrics"]}


def test_checkpoint_survives_an_interrupt_during_the_mlflow_write(server, pipeline, monkeypatch):
    """Ctrl-C while the classifier's run is being written: model.pt is saved, and so is the checkpoint, so the
    next run resumes instead of training again; once the write is done the checkpoint goes."""
    project, env = pipeline
    from roadsense import paths
    from roadsense.stages import vision as stages

    monkeypatch.chdir(project)
    monkeypatch.setenv("ROADSENSE_ROOT", str(project))
    monkeypatch.setenv("MLFLOW_TRACKING_URI", server)
    cfg = config.load(["preset=tiny", "classifier.seed=11"])  # a config not trained yet

    def interrupted(record):
        raise KeyboardInterrupt

    monkeypatch.setattr(run_record, "_hand_over", interrupted)
    with pytest.raises(KeyboardInterrupt):
        stages.classifier(cfg)
    checkpoints = list((project / paths.CNN_CHECKPOINTS).glob("*.pt"))
    assert len(checkpoints) == 1 and (project / paths.CNN_MODEL).is_file()
    monkeypatch.undo()
    proc = run(["roadsense", "classifier", "preset=tiny", "classifier.seed=11"], project, env=env)
    assert "resuming from" in proc.stdout + proc.stderr
    assert not list((project / paths.CNN_CHECKPOINTS).glob("*.pt"))
