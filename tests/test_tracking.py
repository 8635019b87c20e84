"""MLflow runs that tell the truth, and tracking faults that never fail a stage (real SQLite stores)."""

import fcntl
import json
import os
import shutil
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient

from roadsense import run_record, tracking
from roadsense.headline import headline_metrics

# a stage through the real API, in its own process: writes an output, then its run (with an artifact)
WORKER = """
import sys, time
from pathlib import Path
from roadsense import config, run_record
cfg = config.load(["preset=tiny"])
with run_record.stage_run("probe", cfg, road=sys.argv[1], params={"i": sys.argv[1]}) as run:
    time.sleep(0.3)
    out = Path(sys.argv[2]) / f"out{sys.argv[1]}.txt"
    out.write_text("result")
    run.log_metrics({"value": float(sys.argv[1])})
    run.log_series("curve", [1.0, 2.0, 3.0])
    run.log_artifact(out)
"""
def _worker(i, tmp_path, env, **kw):
    return subprocess.Popen([sys.executable, "-c", WORKER, str(i), str(tmp_path)], env=env, stderr=subprocess.PIPE,
                            text=True, **kw)


def _env(tmp_path, uri=None, **extra):
    return {**os.environ, "MLFLOW_TRACKING_URI": uri or f"sqlite:///{tmp_path / 'mlflow.db'}",
            "ROADSENSE_ROOT": str(tmp_path), "ROADSENSE_PIPELINE_RUN": "pipeline-under-test", **extra}


def _runs(uri):
    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name(tracking.EXPERIMENT)
    return client, exp, client.search_runs([exp.experiment_id], max_results=100)


@pytest.fixture
def project(tmp_path):
    """A root with the project's conf/ and requirements.lock and the tests' params.yaml (configs load from the root)."""
    from tests.conftest import PARAMS, REPO

    for name in ("conf", "requirements.lock"):
        subprocess.run(["cp", "-r", str(REPO / name), str(tmp_path / name)], check=True)
    shutil.copy2(PARAMS, tmp_path / "params.yaml")
    return tmp_path


def _parents_and_stages(runs):
    return ([r for r in runs if r.data.tags.get(tracking.ROLE_TAG) == "pipeline"],
            [r for r in runs if r.data.tags.get(tracking.ROLE_TAG) == "stage"])


def test_parallel_stages_on_a_fresh_store_make_one_truthful_parent(project):
    """Four stages start before the store exists (the schema race, and a parent that none has made yet): one
    parent, made from the full config by the first child written, ended by its children, never left RUNNING; it
    starts when the pipeline did ($ROADSENSE_PIPELINE_START_MS, which the Snakefile sets)."""
    env = _env(project, ROADSENSE_PIPELINE_START_MS=str(int(time.time() * 1000)))
    procs = [_worker(i, project, env) for i in range(4)]
    errors = [p.communicate(timeout=300)[1] for p in procs]
    assert all(p.returncode == 0 for p in procs) and not any("warning" in e for e in errors), errors
    client, exp, runs = _runs(env["MLFLOW_TRACKING_URI"])
    assert exp.tags[tracking.KIND_TAG] == "custom_model_development"
    (parent,), children = _parents_and_stages(runs)
    assert len(runs) == 5 and parent.data.tags[tracking.PIPELINE_TAG] == "pipeline-under-test"
    assert parent.info.status == "FINISHED" and parent.info.end_time == max(r.info.end_time for r in children)
    assert parent.data.params["ga.population"] == "12" and parent.data.params["preset"] == "tiny"  # the whole config
    assert "mlflow.source.git.commit" in parent.data.tags
    assert {a.path for a in client.list_artifacts(parent.info.run_id)} == {"config.yaml", "requirements.lock"}
    assert sorted(r.data.tags["road"] for r in children) == [str(i) for i in range(4)]
    for r in children:
        assert r.data.tags["mlflow.parentRunId"] == parent.info.run_id and r.info.status == "FINISHED"
        assert r.info.end_time - r.info.start_time >= 300  # the stage's real duration, not its write's
        assert parent.info.start_time <= r.info.start_time
        assert r.data.metrics["value"] == float(r.data.tags["road"]) and r.data.params["i"] == r.data.tags["road"]
        assert {"git_commit", "mlflow.source.git.commit", "params_hash", "stage", "preset"} <= set(r.data.tags)
        hist = client.get_metric_history(r.info.run_id, "curve")
        assert [m.value for m in sorted(hist, key=lambda m: m.step)] == [1.0, 2.0, 3.0]
        assert [a.path for a in client.list_artifacts(r.info.run_id)] == [f"out{r.data.tags['road']}.txt"]


def test_a_stage_spools_without_importing_mlflow_and_the_writer_it_starts_writes_it_before_the_output_closes(project):
    """A stage never imports MLflow (3.7 s of a short stage): it spools its record and starts the writer, which
    holds the stage's stderr until the spool is written, so a caller reading the output to its end (dvc's,
    Snakemake's log) finds the run in the store; stages in a row share one writer while it runs."""
    env = _env(project)
    check = WORKER + "\nassert 'mlflow' not in sys.modules, 'a stage imported mlflow'\n"
    t0 = time.time()
    for i in (7, 8):
        proc = subprocess.run([sys.executable, "-c", check, str(i), str(project)], env=env, capture_output=True,
                              text=True, timeout=300)
        assert proc.returncode == 0 and "warning" not in proc.stderr, proc.stderr
        assert not _spooled(project)   # written by the time the stage's stderr closed
    print(f"two stages in a row, each with its run written: {time.time() - t0:.1f} s")
    client, exp, runs = _runs(env["MLFLOW_TRACKING_URI"])
    (parent,), stages = _parents_and_stages(runs)
    assert sorted(r.data.tags["road"] for r in stages) == ["7", "8"] and parent.info.status == "FINISHED"
    for run in stages:
        assert run.data.tags["mlflow.parentRunId"] == parent.info.run_id and run.info.status == "FINISHED"
        assert run.info.end_time - run.info.start_time >= 300
    assert [a.path for a in client.list_artifacts(stages[0].info.run_id)] == [f"out{stages[0].data.tags['road']}.txt"]


def test_a_lingering_writer_leaves_a_run_for_another_store_to_that_stores_writer(project):
    """A stage tracked to store A leaves its writer lingering; the next stage, run with MLFLOW_TRACKING_URI at
    store B, has its run in B (the writer of A leaves when B's record is spooled, and the stage starts B's), not
    in A (where a lingering writer once put it: a stage run with the server down then spooled nothing)."""
    env_a = _env(project)
    env_b = _env(project, uri=f"sqlite:///{project / 'other.db'}")
    for env, road in ((env_a, "1"), (env_b, "2")):
        proc = subprocess.run([sys.executable, "-c", WORKER, road, str(project)], env=env, capture_output=True,
                              text=True, timeout=300)
        assert proc.returncode == 0 and "warning" not in proc.stderr, proc.stderr
    assert not _spooled(project)
    for env, road in ((env_a, "1"), (env_b, "2")):
        _, _, runs = _runs(env["MLFLOW_TRACKING_URI"])
        assert sorted(r.data.tags["road"] for r in _parents_and_stages(runs)[1]) == [road]


def test_a_writer_that_cannot_start_is_a_warning_and_the_run_stays_spooled(project):
    env = _env(project, PATH="/nonexistent")
    (project / tracking.SPOOL).mkdir()
    (project / tracking.SPOOL / "writer.lock").mkdir()   # where the writer's lock goes: not a file
    proc = subprocess.run([sys.executable, "-c", WORKER, "0", str(project)], env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0 and (project / "out0.txt").read_text() == "result", proc.stderr
    assert "the MLflow writer did not start" in proc.stderr and "roadsense tracking sync" in proc.stderr
    assert len(_spooled(project)) == 1
    assert _sync(_env(project)).returncode == 0 and not _spooled(project)


def test_a_failed_or_interrupted_stage_fails_its_pipeline_run_until_it_succeeds(project, monkeypatch):
    """The parent's status is its children's: FAILED while any stage's latest run failed or was killed (Ctrl-C),
    FINISHED once each succeeded."""
    for k, v in _env(project).items():
        monkeypatch.setenv(k, v)
    from roadsense import config

    cfg = config.load(["preset=tiny"])
    with pytest.raises(RuntimeError):
        with run_record.stage_run("boom", cfg, params={"x": 1}) as run:
            run.log_metrics({"x": 1})
            raise RuntimeError("stage failed")
    tracking.sync()   # the writer the stage started may still be writing: sync waits for it, then writes the rest
    client, exp, runs = _runs(os.environ["MLFLOW_TRACKING_URI"])
    (parent,), (failed,) = _parents_and_stages(runs)
    assert failed.info.status == "FAILED" and failed.data.params == {"x": "1"} and parent.info.status == "FAILED"
    with pytest.raises(KeyboardInterrupt):
        with run_record.stage_run("other", cfg, params={}):
            raise KeyboardInterrupt
    for name in ("boom", "other"):
        with run_record.stage_run(name, cfg, params={}):
            pass
        tracking.sync()
        parent = client.get_run(parent.info.run_id)
        assert parent.info.status == ("FAILED" if name == "boom" else "FINISHED")   # `other` was KILLED till now
    _, stages = _parents_and_stages(client.search_runs([exp.experiment_id]))
    assert sorted((r.info.run_name, r.info.status) for r in stages) == [
        ("boom", "FAILED"), ("boom", "FINISHED"), ("other", "FINISHED"), ("other", "KILLED")]
    assert parent.info.end_time == max(r.info.end_time for r in stages) and not _spooled(project)


def test_models_are_logged_registered_and_load_back(tmp_path, monkeypatch):
    import mlflow.pytorch
    import torch

    from roadsense import config
    from roadsense.vision.autoencoder import TiedAutoencoder

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    model = TiedAutoencoder(3 * 32 * 32, 32).eval()
    for attempt in (1, 2):  # a second training registers version 2
        t0 = time.time()
        with run_record.stage_run("autoencoder", config.load(["preset=tiny"])) as run:
            run.log_model(model, "autoencoder", "roadsense-autoencoder")
        tracking.sync()
        print(f"log_model + write, attempt {attempt}: {time.time() - t0:.2f} s")
    mlflow.set_tracking_uri(uri)
    t0 = time.time()
    loaded = mlflow.pytorch.load_model("models:/roadsense-autoencoder/2")
    print(f"mlflow.pytorch.load_model: {time.time() - t0:.2f} s")
    x = torch.rand(2, 3, 32, 32)
    with torch.no_grad():
        assert torch.equal(loaded(x), model(x))
    versions = MlflowClient(uri).search_model_versions("name = 'roadsense-autoencoder'")
    assert sorted(int(v.version) for v in versions) == [1, 2]


# ------------------------------------------------------------------ faults: the stage succeeds, the run is spooled

def test_a_record_still_being_spooled_is_not_read_as_one(project, monkeypatch):
    """atomic_path's temp (`.<name>.tmp-*.json`) lies in the spool while a record is written: the writers and
    `sync` skip it (read half-written, it failed every replay; written and removed, its rename failed)."""
    for k, v in _env(project).items():
        monkeypatch.setenv(k, v)
    spool = project / tracking.SPOOL
    spool.mkdir()
    (spool / ".1797000000000000000-abc.json.tmp-x1y2.json").write_text('{"kind": "sta')
    assert tracking.sync() == 0
    assert (spool / ".1797000000000000000-abc.json.tmp-x1y2.json").exists()


def _spooled(root):
    return sorted((root / tracking.SPOOL).glob("[0-9]*.json"))  # as tracking._spooled: not a record's temp


def _assert_stage_kept_its_work(proc, err, root, i=0):
    assert proc.returncode == 0, err
    assert "roadsense: warning: MLflow write failed" in err and "roadsense tracking sync" in err, err
    assert (root / f"out{i}.txt").read_text() == "result"


def _sync(env):
    return subprocess.run([sys.executable, "-m", "roadsense.cli", "tracking", "sync"], env=env, capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize("holder", ["sqlite", "file lock"])
def test_store_locked_past_the_retry_window_spools_then_sync_writes(project, holder):
    env = _env(project, ROADSENSE_TRACKING_WINDOW_S="1")
    db = project / "mlflow.db"
    subprocess.run([sys.executable, "-m", "roadsense.cli", "init-tracking"], env=env, check=True)
    if holder == "sqlite":  # another program (mlflow ui, a backup) holds the database
        con = sqlite3.connect(db, isolation_level=None)
        con.execute("BEGIN EXCLUSIVE")
        release = con.close
    else:  # another writer stuck holding the store's lock
        fh = open(f"{db}.lock", "a")
        fcntl.flock(fh, fcntl.LOCK_EX)
        release = fh.close
    t0 = time.time()
    proc = _worker(0, project, env)
    err = proc.communicate(timeout=120)[1]
    wall = time.time() - t0
    release()
    _assert_stage_kept_its_work(proc, err, project)
    assert wall < 30, wall
    assert len(_spooled(project)) == 1
    out = _sync(env)
    assert out.returncode == 0 and "1 spooled record(s) written" in out.stdout, out.stderr
    assert not _spooled(project) and [p.name for p in (project / tracking.SPOOL).iterdir()] == ["writer.lock"]
    _, _, runs = _runs(env["MLFLOW_TRACKING_URI"])
    stage = [r for r in runs if r.data.tags.get(tracking.ROLE_TAG) == "stage"]
    assert len(stage) == 1 and stage[0].info.status == "FINISHED" and stage[0].info.end_time - stage[0].info.start_time >= 300


def _free_port():
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_server_down_is_seen_in_seconds_and_the_next_stage_replays_the_run(project):
    down = _env(project, uri=f"http://127.0.0.1:{_free_port()}")
    t0 = time.time()
    proc = _worker(0, project, down)
    err = proc.communicate(timeout=300)[1]
    wall = time.time() - t0
    print(f"stage with the MLflow server down: {wall:.1f} s")
    _assert_stage_kept_its_work(proc, err, project)
    assert "unreachable" in err and wall < 20, (wall, err)
    assert len(_spooled(project)) == 1
    up = _env(project)  # the store is back (here: the project's SQLite store): the next stage writes both
    proc = _worker(1, project, up)
    err = proc.communicate(timeout=300)[1]
    assert proc.returncode == 0 and "warning" not in err, err
    assert not _spooled(project)
    client, _, runs = _runs(up["MLFLOW_TRACKING_URI"])
    stage = sorted((r for r in runs if r.data.tags.get(tracking.ROLE_TAG) == "stage"), key=lambda r: r.data.tags["road"])
    assert [r.data.tags["road"] for r in stage] == ["0", "1"] and all(r.info.status == "FINISHED" for r in stage)
    assert len({r.data.tags["mlflow.parentRunId"] for r in stage}) == 1
    assert stage[0].info.end_time < stage[1].info.start_time  # the spooled run kept its own times
    assert [a.path for a in client.list_artifacts(stage[0].info.run_id)] == ["out0.txt"]


def test_a_failing_write_spools_and_the_replay_writes_the_run_once(project):
    env = _env(project)
    subprocess.run([sys.executable, "-m", "roadsense.cli", "init-tracking"], env=env, check=True)
    (project / "mlartifacts").write_text("not a folder")  # every artifact upload fails (a full or broken artifact store)
    proc = _worker(0, project, env)
    err = proc.communicate(timeout=120)[1]
    _assert_stage_kept_its_work(proc, err, project)
    assert len(_spooled(project)) == 1
    (project / "out0.txt").write_text("changed since")  # the spool kept its own copy
    out = _sync(env)
    assert out.returncode == 1 and "error" in out.stderr  # still broken: one line, nothing lost
    assert len(_spooled(project)) == 1
    (project / "mlartifacts").unlink()
    assert _sync(env).returncode == 0 and not _spooled(project)
    client, _, runs = _runs(env["MLFLOW_TRACKING_URI"])
    stage = [r for r in runs if r.data.tags.get(tracking.ROLE_TAG) == "stage"]  # the half-written tries are gone
    assert len(stage) == 1 and stage[0].info.status == "FINISHED"
    local = client.download_artifacts(stage[0].info.run_id, "out0.txt", str(project / "dl"))
    assert open(local).read() == "result"


def test_a_dvc_experiment_temp_workspace_writes_to_the_main_projects_store(tmp_path, monkeypatch):
    main = tmp_path / "proj"
    for ws in (main / ".dvc/tmp/exps/standalone/tmpab12", main / ".dvc/tmp/exps/tmpcd34"):  # --temp, --queue
        ws.mkdir(parents=True)
        monkeypatch.setenv("ROADSENSE_ROOT", str(ws))
        monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
        assert tracking.project_root() == main and tracking.tracking_uri() == f"sqlite:///{main / 'mlflow.db'}"
        assert tracking.spool_dir() == main / tracking.SPOOL
    monkeypatch.setenv("ROADSENSE_ROOT", str(main))
    assert tracking.project_root() == main


def test_a_stage_gives_its_pipeline_run_the_headline_numbers_of_its_own_outputs(project, monkeypatch):
    """`snakemake control` adds the control stage's numbers to its pipeline run, not an ablation or a Table 4 that
    other params may have left in results/; the DAG's last stage (which reads every result) adds them all."""
    from roadsense import config

    for k, v in _env(project).items():
        monkeypatch.setenv(k, v)
    (project / "results/suspension").mkdir(parents=True)
    (project / "results/suspension/table4.csv").write_text("road,current_a\nasphalt,0.0\npebble,0.25\n")
    (project / "results/control").mkdir()
    (project / "results/control/metrics.json").write_text(json.dumps(
        {"passive": {"objective": 1.0}, "recognition": {"objective": 0.97}, "recognition_accuracy": 0.9}))
    (project / "results/ablation").mkdir()
    (project / "results/ablation/metrics.json").write_text(json.dumps({"raw": {"accuracy": 0.5}}))
    every = headline_metrics(project)
    assert every == {"table4.current_a.asphalt": 0.0, "table4.current_a.pebble": 0.25, "control.passive.objective": 1.0,
                     "control.recognition.objective": 0.97, "control.recognition_accuracy": 0.9,
                     "ablation.raw.accuracy": 0.5}
    monkeypatch.chdir(project)
    cfg = config.load(["preset=tiny"])
    with run_record.stage_run("control", cfg):
        pass
    tracking.sync()
    client, exp, runs = _runs(os.environ["MLFLOW_TRACKING_URI"])
    (parent,), _ = _parents_and_stages(runs)
    assert parent.data.metrics == {k: v for k, v in every.items() if k.startswith("control.")}
    with run_record.stage_run("reproduction", cfg, last=True):
        pass
    tracking.sync()
    assert client.get_run(parent.info.run_id).data.metrics == every


def test_a_metric_name_mlflow_refuses_fails_in_the_stage_not_in_the_writer():
    from roadsense import config

    run = run_record.StageRun("verdict_route", config.load(["preset=tiny"]), None, {})
    run.log_metrics({"route.constant.real_photos_60_accuracy": 1.0, "a-b c:d/e": 2.0})
    with pytest.raises(ValueError, match=r"metric name 'route.constant.CNN \(validation images\)'"):
        run.log_metrics({"route.constant.CNN (validation images)": 1.0})
    with pytest.raises(ValueError, match="metric name 'x%'"):
        run.log_series("x%", [1.0])


def test_under_snakemake_the_pipeline_run_has_the_invocations_config_not_a_jobs(project, monkeypatch):
    """A Snakemake job loads only the overrides that touch its own keys: its parent run is made from the config
    the invocation composed (onstart writes it), and snakemake's end (flush) writes every run and removes it."""
    from roadsense import config

    for k, v in _env(project).items():
        monkeypatch.setenv(k, v)
    invocation = config.load(["preset=tiny", "control.vote_frames=1"])
    tracking.pipeline_config(invocation)
    with run_record.stage_run("damper", config.load(["preset=tiny"])):
        pass
    tracking.flush()
    assert not Path(os.environ["ROADSENSE_PIPELINE_CONFIG"]).exists() and not _spooled(project)
    client, exp, runs = _runs(os.environ["MLFLOW_TRACKING_URI"])
    (parent,), (stage,) = _parents_and_stages(runs)
    assert parent.data.params["control.vote_frames"] == "1" and parent.data.tags["params_hash"] == invocation.params_hash()
    assert stage.data.tags["params_hash"] == config.load(["preset=tiny"]).params_hash() != invocation.params_hash()
