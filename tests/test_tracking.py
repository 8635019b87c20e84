"""MLflow runs that tell the truth, and tracking faults that never fail a stage (real SQLite stores)."""

import fcntl
import json
import os
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient

from roadsense import tracking

# a stage through the real API, in its own process: writes an output, then its run (with an artifact)
WORKER = """
import sys, time
from pathlib import Path
from roadsense import config, tracking
cfg = config.load(["preset=tiny"])
with tracking.stage_run("probe", cfg, road=sys.argv[1], params={"i": sys.argv[1]}) as run:
    time.sleep(0.3)
    out = Path(sys.argv[2]) / f"out{sys.argv[1]}.txt"
    out.write_text("result")
    run.log_metrics({"value": float(sys.argv[1])})
    run.log_series("curve", [1.0, 2.0, 3.0])
    run.log_artifact(out)
"""
START = "from roadsense import config, tracking; tracking.pipeline_start(config.load(['preset=tiny']))"
# the same stage as `roadsense <stage>` runs it under DVC: inside its running mark (cli.py)
DVC_WORKER = ("import sys\nfrom roadsense import tracking\nwith tracking.running_mark(f'probe@{sys.argv[1]}'):\n"
              + "".join(f"    {line}\n" for line in WORKER.strip().splitlines()))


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
    """A root with the project's conf/ and params.yaml (configs load from the root) and its requirements.lock."""
    from roadsense.testing import REPO

    for name in ("conf", "params.yaml", "requirements.lock"):
        subprocess.run(["cp", "-r", str(REPO / name), str(tmp_path / name)], check=True)
    return tmp_path


def test_parallel_stages_and_onstart_on_a_fresh_store_one_truthful_parent(project, monkeypatch):
    env = _env(project)
    uri = env["MLFLOW_TRACKING_URI"]
    # onstart and four stages all start before the store exists: the schema race, and a parent that a
    # stage may find before or after onstart made it
    procs = [subprocess.Popen([sys.executable, "-c", START], env=env, stderr=subprocess.PIPE, text=True)]
    procs += [_worker(i, project, env) for i in range(4)]
    errors = [p.communicate(timeout=300)[1] for p in procs]
    assert all(p.returncode == 0 for p in procs), errors
    assert not any("warning" in e for e in errors), errors
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    from roadsense import config

    (project / "results/classifier").mkdir(parents=True)
    (project / "results/classifier/metrics.json").write_text(json.dumps({"accuracy": 0.75, "macro_f1": 0.7}))
    tracking.pipeline_end(config.load(["preset=tiny"]), "FINISHED")  # onsuccess
    client, exp, runs = _runs(uri)
    assert exp.tags[tracking.KIND_TAG] == "custom_model_development"
    parents = [r for r in runs if r.data.tags.get(tracking.ROLE_TAG) == "pipeline"]
    children = [r for r in runs if r.data.tags.get(tracking.ROLE_TAG) == "stage"]
    assert len(parents) == 1 and len(runs) == 5
    parent = parents[0]
    assert parent.info.status == "FINISHED" and parent.data.tags[tracking.PIPELINE_TAG] == "pipeline-under-test"
    assert parent.data.params["ga.population"] == "12" and parent.data.params["preset"] == "tiny"  # the whole config
    assert parent.data.metrics == {"classifier.accuracy": 0.75, "classifier.macro_f1": 0.7}
    assert "mlflow.source.git.commit" in parent.data.tags
    assert {a.path for a in client.list_artifacts(parent.info.run_id)} == {"config.yaml", "requirements.lock"}
    assert sorted(r.data.tags["road"] for r in children) == [str(i) for i in range(4)]
    for r in children:
        assert r.data.tags["mlflow.parentRunId"] == parent.info.run_id and r.info.status == "FINISHED"
        assert r.info.end_time - r.info.start_time >= 300  # the stage's real duration, not its write's
        assert parent.info.start_time <= r.info.start_time + 1000 and r.info.end_time <= parent.info.end_time
        assert r.data.metrics["value"] == float(r.data.tags["road"]) and r.data.params["i"] == r.data.tags["road"]
        assert {"git_commit", "mlflow.source.git.commit", "params_hash", "stage", "preset"} <= set(r.data.tags)
        hist = client.get_metric_history(r.info.run_id, "curve")
        assert [m.value for m in sorted(hist, key=lambda m: m.step)] == [1.0, 2.0, 3.0]
        assert [a.path for a in client.list_artifacts(r.info.run_id)] == [f"out{r.data.tags['road']}.txt"]


def test_under_snakemake_stages_spool_without_importing_mlflow_and_the_writer_thread_writes_them(project, monkeypatch):
    """Snakemake's onstart starts the writer: a stage then spools its record (no MLflow import: ~3 s of a short
    stage) and the thread writes it while the pipeline still runs, with the stage's own start and end."""
    env = _env(project, **{tracking.DEFER_ENV: "1"})
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    subprocess.run([sys.executable, "-c", START], env=env, check=True, timeout=300)
    check = WORKER + "\nassert 'mlflow' not in sys.modules, 'a deferred stage imported mlflow'\n"
    proc = subprocess.run([sys.executable, "-c", check, "7", str(project)], env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0 and "warning" not in proc.stderr, proc.stderr
    assert len(_spooled(project)) == 1
    monkeypatch.delenv(tracking.DEFER_ENV)
    tracking.writer_start(every_s=0.2)
    try:
        deadline = time.time() + 120
        while _spooled(project) and time.time() < deadline:
            time.sleep(0.2)
        client, exp, runs = _runs(env["MLFLOW_TRACKING_URI"])
        stage = [r for r in runs if r.data.tags.get(tracking.ROLE_TAG) == "stage"]
        parent = [r for r in runs if r.data.tags.get(tracking.ROLE_TAG) == "pipeline"]
        assert len(stage) == 1 and len(parent) == 1 and parent[0].info.status == "RUNNING"  # written mid-pipeline
        assert os.environ[tracking.DEFER_ENV] == "1"  # what the jobs Snakemake starts from now inherit
    finally:
        tracking.writer_stop()
    assert tracking.DEFER_ENV not in os.environ
    run = stage[0]
    assert run.data.tags["mlflow.parentRunId"] == parent[0].info.run_id and run.info.status == "FINISHED"
    assert run.info.end_time - run.info.start_time >= 300 and run.data.metrics["value"] == 7.0
    assert [a.path for a in client.list_artifacts(run.info.run_id)] == ["out7.txt"]
    assert not _spooled(project)


def test_with_the_writer_running_onstart_spools_the_pipeline_run_and_the_thread_writes_it_first(project, monkeypatch,
                                                                                                 capfd):
    """Snakemake's onstart starts the writer, then spools the parent (no job waits for MLflow's import and the
    store); the thread writes it before the stages' runs, whole: config params, artifacts, owner."""
    for k, v in _env(project).items():
        monkeypatch.setenv(k, v)
    monkeypatch.delenv(tracking.DEFER_ENV, raising=False)
    monkeypatch.setenv("ROADSENSE_TRACKING_WINDOW_S", "300")   # a write that waited on the lock would warn after it
    from roadsense import config

    lock = tracking._lock_path()
    lock.parent.mkdir(parents=True, exist_ok=True)
    with open(lock, "a") as held:
        fcntl.flock(held, fcntl.LOCK_EX)   # the store is busy: the thread cannot write yet
        tracking.writer_start(every_s=0.2)
        try:
            tracking.pipeline_start(config.load(["preset=tiny"]))
            assert [json.loads(p.read_text())["kind"] for p in _spooled(project)] == ["pipeline_start"]
            stage = subprocess.run([sys.executable, "-c", WORKER, "3", str(project)], env=dict(os.environ),
                                   capture_output=True, text=True, timeout=300)   # inherits the deferral
            assert stage.returncode == 0, stage.stderr
            assert len(_spooled(project)) == 2
            fcntl.flock(held, fcntl.LOCK_UN)
            deadline = time.time() + 120
            while _spooled(project) and time.time() < deadline:
                time.sleep(0.2)
        finally:
            tracking.writer_stop()
    client, exp, runs = _runs(os.environ["MLFLOW_TRACKING_URI"])
    parent = next(r for r in runs if r.data.tags.get(tracking.ROLE_TAG) == "pipeline")
    child = next(r for r in runs if r.data.tags.get(tracking.ROLE_TAG) == "stage")
    assert len(runs) == 2 and not _spooled(project) and "warning" not in capfd.readouterr().err
    assert parent.info.status == "RUNNING" and parent.data.params["ga.population"] == "12"
    assert tracking.OWNER_TAG in parent.data.tags and parent.info.start_time < child.info.start_time
    assert {a.path for a in client.list_artifacts(parent.info.run_id)} == {"config.yaml", "requirements.lock"}
    assert child.data.tags["mlflow.parentRunId"] == parent.info.run_id


def test_a_pipeline_run_whose_process_died_is_ended_killed_by_the_next_one_and_a_live_one_is_left(project, monkeypatch):
    """kill -9 of snakemake or dvc leaves its pipeline run RUNNING for ever; the next pipeline run (or
    `roadsense tracking sync`) ends it KILLED at its last stage's end, and leaves runs whose process lives."""
    env = _env(project)
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    dead = subprocess.Popen([sys.executable, "-c", START + "; print('written', flush=True); import time; time.sleep(600)"],
                            env={**env, "ROADSENSE_PIPELINE_RUN": "killed-9"}, stdout=subprocess.PIPE, text=True)
    assert dead.stdout.readline().strip() == "written"   # its parent is in the store; now kill -9 (no onerror)
    dead.kill()
    dead.wait(60)
    _worker(0, project, {**env, "ROADSENSE_PIPELINE_RUN": "killed-9"}).communicate(timeout=300)  # one stage it ran
    monkeypatch.setenv("ROADSENSE_PIPELINE_RUN", "alive")
    from roadsense import config

    tracking.pipeline_start(config.load(["preset=tiny"]))   # this process: alive
    subprocess.run([sys.executable, "-c", START], env={**env, "ROADSENSE_PIPELINE_RUN": "next"}, check=True, timeout=300)
    client, exp, runs = _runs(env["MLFLOW_TRACKING_URI"])
    by_key = {r.data.tags[tracking.PIPELINE_TAG]: r for r in runs if r.data.tags.get(tracking.ROLE_TAG) == "pipeline"}
    stage = next(r for r in runs if r.data.tags.get(tracking.ROLE_TAG) == "stage")
    killed = by_key["killed-9"]
    assert killed.info.status == "KILLED" and killed.info.end_time == stage.info.end_time
    assert "ended without ending it" in killed.data.tags["roadsense.ended"]
    assert by_key["alive"].info.status == "RUNNING"   # its process (this one) still runs
    assert by_key["next"].info.status == "RUNNING"    # ended only by onsuccess/onerror or a later run


def test_failed_stage_logs_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    from roadsense import config

    cfg = config.load(["preset=tiny"])
    with pytest.raises(RuntimeError):
        with tracking.stage_run("boom", cfg) as run:
            run.log_metrics({"x": 1})
            raise RuntimeError("stage failed")
    assert not (tmp_path / "mlflow.db").exists()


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
        with tracking.stage_run("autoencoder", config.load(["preset=tiny"])) as run:
            run.log_model(model, "autoencoder", "roadsense-autoencoder")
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

def _fake_dvc(project, body: str) -> Path:
    """A `dvc` process as tracking sees one (a parent process named dvc), running `body` as its stage."""
    script = project / "bin" / "dvc"
    script.parent.mkdir(exist_ok=True)
    script.write_text(f"#!/bin/bash\n{body}\n")
    script.chmod(0o755)
    return script


def test_a_partial_dvc_repro_is_ended_finished_and_one_killed_mid_stage_killed(project, monkeypatch):
    """`dvc repro <stage>` runs no final stage, so nothing ends its pipeline run: once its dvc process has
    exited with no stage running, the next pipeline run (or sync) ends it FINISHED; a dvc killed while a stage
    ran (its mark left) is ended KILLED, naming the stage."""
    env = {**_env(project), "DVC_STAGE": "probe"}
    env.pop("ROADSENSE_PIPELINE_RUN")   # under DVC: the run is keyed by commit + params hash
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    monkeypatch.delenv("ROADSENSE_PIPELINE_RUN", raising=False)
    partial = _fake_dvc(project, f'"{sys.executable}" -c "$WORKER" 1 "{project}"')
    proc = subprocess.run([str(partial)], env={**env, "WORKER": DVC_WORKER}, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    client, exp, runs = _runs(env["MLFLOW_TRACKING_URI"])
    (parent,) = [r for r in runs if r.data.tags.get(tracking.ROLE_TAG) == "pipeline"]
    assert parent.info.status == "RUNNING"   # no final stage ran: nothing ended it
    tracking.sync()
    parent = client.get_run(parent.info.run_id)
    assert parent.info.status == "FINISHED" and "no stage running" in parent.data.tags["roadsense.ended"]

    # another pipeline run (another params hash): one stage done, then dvc killed while the next one runs
    other_cfg = DVC_WORKER.replace('["preset=tiny"]', '["preset=tiny", "ga.seed=5"]')
    hanging = other_cfg.replace("time.sleep(0.3)", "print('started', flush=True); time.sleep(600)")
    killed = _fake_dvc(project, f'"{sys.executable}" -c "$WORKER" 2 "{project}" && '
                                f'"{sys.executable}" -c "$HANGING" 3 "{project}"')
    cfg_env = {**env, "WORKER": other_cfg, "HANGING": hanging}
    dvc = subprocess.Popen([str(killed)], env=cfg_env, stdout=subprocess.PIPE, text=True, start_new_session=True)
    assert dvc.stdout.readline().strip() == "started"
    os.killpg(dvc.pid, 9)
    dvc.wait(60)
    tracking.sync()
    runs = client.search_runs([exp.experiment_id], max_results=100)
    ended = {r.data.tags["params_hash"]: r for r in runs if r.data.tags.get(tracking.ROLE_TAG) == "pipeline"}
    assert len(ended) == 2
    other = next(r for r in ended.values() if r.info.run_id != parent.info.run_id)
    assert other.info.status == "KILLED" and "while probe@3 ran" in other.data.tags["roadsense.ended"]
    assert not any((project / tracking.SPOOL / "dvc").iterdir())   # both dvc processes are gone: no marks kept


def test_under_dvc_stages_spool_and_one_background_writer_writes_them_before_dvc_returns(project, monkeypatch):
    """Under `dvc repro` a stage spools its record (no MLflow import, no store to open) and the first one
    starts a writer process: one for the whole `dvc` run, which writes the records (then the pipeline's end,
    after them) and exits once `dvc` has. It shares dvc's stderr, so a caller reading dvc's output to its end
    (as a terminal or CI does) finds every run written when it returns."""
    env = {**_env(project), "DVC_STAGE": "probe"}
    env.pop("ROADSENSE_PIPELINE_RUN")
    check = "\nassert 'mlflow' not in sys.modules, 'a stage under dvc imported mlflow'\n"
    last = DVC_WORKER.replace('params={"i": sys.argv[1]})', 'params={"i": sys.argv[1]}, last=True)')
    dvc = _fake_dvc(project, "".join(f'"{sys.executable}" -c "$WORKER" {i} "{project}" && ' for i in range(3))
                    + f'"{sys.executable}" -c "$LAST" 3 "{project}"')
    proc = subprocess.Popen([str(dvc)], env={**env, "WORKER": DVC_WORKER + check, "LAST": last + check},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0 and "warning" not in err, err
    assert not _spooled(project)   # all written by the time dvc's stderr closed
    client, exp, runs = _runs(env["MLFLOW_TRACKING_URI"])
    (parent,) = [r for r in runs if r.data.tags.get(tracking.ROLE_TAG) == "pipeline"]
    stages = [r for r in runs if r.data.tags.get(tracking.ROLE_TAG) == "stage"]
    assert parent.info.status == "FINISHED"   # the last stage's end, written after the stages
    assert sorted(r.data.tags["road"] for r in stages) == ["0", "1", "2", "3"]
    assert all(r.info.end_time <= parent.info.end_time and r.info.status == "FINISHED" for r in stages)
    assert parent.data.params["ga.population"] == "12"   # the whole config, from the first record
    writers = subprocess.run(["pgrep", "-f", f"write_in_background.*:{proc.pid}:"], capture_output=True,
                             text=True).stdout.split()
    assert not writers, writers   # it exited with dvc


def test_under_dvc_a_writer_that_cannot_start_is_a_warning_and_the_run_stays_spooled(project):
    env = {**_env(project), "DVC_STAGE": "probe"}
    env.pop("ROADSENSE_PIPELINE_RUN")
    (project / tracking.SPOOL).mkdir()
    (project / tracking.SPOOL / "writers").write_text("not a folder")  # where the writer's lock goes
    dvc = _fake_dvc(project, f'"{sys.executable}" -c "$WORKER" 0 "{project}"')
    proc = subprocess.run([str(dvc)], env={**env, "WORKER": DVC_WORKER}, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and (project / "out0.txt").read_text() == "result", proc.stderr
    assert "the MLflow writer did not start" in proc.stderr and "roadsense tracking sync" in proc.stderr
    assert len(_spooled(project)) == 1
    assert _sync({**env, "DVC_STAGE": ""}).returncode == 0 and not _spooled(project)


def test_a_record_still_being_spooled_is_not_read_as_one(project, monkeypatch):
    """atomic_path's temp (`.<name>.tmp-*.json`) lies in the spool while a record is written: the writers and
    `sync` skip it (read half-written, it failed every replay; written and removed, its rename failed)."""
    for k, v in _env(project).items():
        monkeypatch.setenv(k, v)
    spool = project / tracking.SPOOL
    spool.mkdir()
    (spool / ".1797000000000000000-abc.json.tmp-x1y2.json").write_text('{"kind": "sta')
    assert tracking.sync() == (0, 0)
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
    assert not _spooled(project) and not list((project / tracking.SPOOL).iterdir())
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


def test_headline_metrics_of_a_partial_run_are_only_those_of_its_dag(tmp_path):
    """`snakemake control` ends its pipeline run with the control stage's numbers, not with an ablation or a
    Table 4 that other params may have left in results/."""
    (tmp_path / "results/suspension").mkdir(parents=True)
    (tmp_path / "results/suspension/table4.csv").write_text("road,current_a\nasphalt,0.0\npebble,0.25\n")
    (tmp_path / "results/control").mkdir()
    (tmp_path / "results/control/metrics.json").write_text(json.dumps(
        {"passive": {"objective": 1.0}, "recognition": {"objective": 0.97}, "recognition_accuracy": 0.9}))
    (tmp_path / "results/ablation").mkdir()
    (tmp_path / "results/ablation/metrics.json").write_text(json.dumps({"raw": {"accuracy": 0.5}}))
    every = tracking.headline_metrics(tmp_path)
    assert every == {"table4.current_a.asphalt": 0.0, "table4.current_a.pebble": 0.25, "control.passive.objective": 1.0,
                     "control.recognition.objective": 0.97, "control.recognition_accuracy": 0.9,
                     "ablation.raw.accuracy": 0.5}
    dag = ["results/control/metrics.json", "./results/control/route.csv"]
    assert tracking.headline_metrics(tmp_path, dag) == {k: v for k, v in every.items() if k.startswith("control.")}


def test_a_metric_name_mlflow_refuses_fails_in_the_stage_not_in_the_writer():
    from roadsense import config

    run = tracking.StageRun("verdict_route", config.load(["preset=tiny"]), None, {})
    run.log_metrics({"route.constant.real_photos_60_accuracy": 1.0, "a-b c:d/e": 2.0})
    with pytest.raises(ValueError, match=r"metric name 'route.constant.CNN \(validation images\)'"):
        run.log_metrics({"route.constant.CNN (validation images)": 1.0})
    with pytest.raises(ValueError, match="metric name 'x%'"):
        run.log_series("x%", [1.0])
