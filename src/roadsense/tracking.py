"""The only module that writes to MLflow: experiment `roadsense`, one parent run per pipeline run, one child per stage.

A stage's record (run_record.py) waits in <project>/.mlflow-spool/ with copies of its files; the writer process
(`write_spool`, started by the stage that spooled, unless one runs: importing MLflow is 3.7 s, which would lengthen
every stage of a `dvc repro` chain) writes the spool oldest first under the store's file lock and exits once it
stays empty; `roadsense tracking sync` does it by hand. A fault never costs work: writes are bounded (locks, a 2 s
server probe, MLflow's HTTP retries capped) and a failed record stays spooled. The parent is a group nobody ends:
the first child written creates it from the full config, each child written sets its status (FAILED while a
stage's latest run failed) and end time and adds the stage's headline numbers. Store: $MLFLOW_TRACKING_URI, else
sqlite:///<project>/mlflow.db (<project>: the main checkout, also for `dvc exp run --temp` workspaces).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import socket
import sys
import time
from pathlib import Path
from urllib.parse import urlparse

from . import repo_root
from .io import atomic_path, one_line

EXPERIMENT = "roadsense"
PIPELINE_TAG = "roadsense.pipeline_run"
ROLE_TAG = "roadsense.role"      # "pipeline" (parent) or "stage" (child)
RECORD_TAG = "roadsense.record"  # the id of the record a run was written from
LATEST_TAG = "roadsense.latest"  # on a parent, per stage: "<end_ms> <status>" of its latest run
# MLflow 3's UI opens an experiment on its Traces tab unless this tag says it is model training
KIND_TAG, KIND = "mlflow.experimentKind", "custom_model_development"
SPOOL = ".mlflow-spool"
# MLflow's HTTP client retries a refused connection for minutes by default (7 retries, backoff 2, 120 s timeout)
HTTP_DEFAULTS = {"MLFLOW_HTTP_REQUEST_MAX_RETRIES": "2", "MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR": "1",
                 "MLFLOW_HTTP_REQUEST_TIMEOUT": "20"}


def project_root() -> Path:
    """The main checkout: repo_root(), or the project a DVC experiment's temp workspace lies in."""
    parts = repo_root().parts
    for i in range(len(parts) - 3, 0, -1):
        if parts[i:i + 3] == (".dvc", "tmp", "exps"):
            return Path(*parts[:i])
    return repo_root()


def tracking_uri() -> str:
    return os.environ.get("MLFLOW_TRACKING_URI") or f"sqlite:///{project_root() / 'mlflow.db'}"


def spool_dir() -> Path:
    return project_root() / SPOOL


def _lock_path() -> Path:
    uri = tracking_uri()
    return Path(uri.removeprefix("sqlite:///") + ".lock") if uri.startswith("sqlite:///") else project_root() / ".mlflow.lock"


class TrackingUnavailable(RuntimeError):
    pass


def _with_store(fn):
    """fn(client) with the store's file lock held (parallel stages never race on SQLite, its first-use migration
    or a parent's creation), retried on SQLite lock errors; all within the retry window."""
    window = float(os.environ.get("ROADSENSE_TRACKING_WINDOW_S", "120"))
    deadline, uri = time.time() + window, urlparse(tracking_uri())
    if uri.scheme in ("http", "https"):  # a server that is down is known in 2 s, not after MLflow's retries
        port = uri.port or (443 if uri.scheme == "https" else 80)
        try:
            socket.create_connection((uri.hostname, port), timeout=2).close()
        except OSError as exc:
            raise TrackingUnavailable(f"MLflow server {uri.hostname}:{port} unreachable ({exc})") from None
    _lock_path().parent.mkdir(parents=True, exist_ok=True)
    with open(_lock_path(), "a") as fh:
        while not try_lock(fh):
            if time.time() > deadline:
                raise TrackingUnavailable(f"{_lock_path()} held by another process for {window:g} s")
            time.sleep(0.1)
        for i in range(1000):
            try:
                return fn(_client())
            except Exception as exc:  # sqlite lock errors surface as several exception types
                if "locked" not in str(exc).lower() or time.time() > deadline:
                    raise
                time.sleep(min(0.2 * 2**i, max(0.0, deadline - time.time())))


def try_lock(fh) -> bool:
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)  # released when the file closes
        return True
    except BlockingIOError:
        return False


def _client():
    import logging

    for key, value in HTTP_DEFAULTS.items():
        os.environ.setdefault(key, value)
    from mlflow.tracking import MlflowClient

    logging.getLogger("mlflow").setLevel(logging.WARNING)  # keep schema-migration chatter out of stage logs
    return MlflowClient(tracking_uri=tracking_uri())


def _experiment_id(client) -> str:
    from mlflow.exceptions import MlflowException

    exp = client.get_experiment_by_name(EXPERIMENT)
    if exp is None:
        location = None
        if tracking_uri().startswith("sqlite:///"):
            location = (Path(tracking_uri().removeprefix("sqlite:///")).parent / "mlartifacts").as_uri()
        try:
            return client.create_experiment(EXPERIMENT, artifact_location=location, tags={KIND_TAG: KIND})
        except MlflowException as exc:  # created meanwhile by a writer on another machine (server store)
            if exc.error_code != "RESOURCE_ALREADY_EXISTS":
                raise
            exp = client.get_experiment_by_name(EXPERIMENT)
    if exp.tags.get(KIND_TAG) != KIND:
        client.set_experiment_tag(exp.experiment_id, KIND_TAG, KIND)
    return exp.experiment_id


def init_store() -> None:
    """Create the store, its schema and the experiment (`roadsense init-tracking`)."""
    _with_store(_experiment_id)


def ui_url(base: str = "http://127.0.0.1:5000") -> str:
    """The experiment's runs page (MLflow 3.18's UI takes its GenAI/model-training switch from the URL or from
    browser storage, GenAI by default, before the experiment's kind tag: workflowType picks runs)."""
    return f"{base}/#/experiments/{_with_store(_experiment_id)}?workflowType=machine_learning"


# ------------------------------------------------------------------ the spool, replayed

def _spooled() -> list[Path]:
    """The spooled records, oldest first: `<time_ns>-<id>.json` (not a record's temp while it is written)."""
    return sorted(spool_dir().glob("[0-9]*.json")) if spool_dir().is_dir() else []


def _claims(store: str, since_ns: int, stores: dict[str, str | None]) -> tuple[list[Path], bool]:
    """What a writer of `store` started at since_ns writes: its store's records and any spooled before it started
    (their own writer stopped: they are replayed here, as `sync` does); and whether a record for another store was
    spooled since (its stage is starting a writer for that store: this one leaves it the lock). stores: each record's
    store, read once per record (a record is renamed into the spool whole and never changes; the writer polls)."""
    mine, other = [], False
    for path in _spooled():
        if path.name not in stores:
            try:
                stores[path.name] = json.loads(path.read_text()).get("store")
            except (OSError, ValueError):   # removed meanwhile
                continue
        theirs = stores[path.name]
        if theirs in (store, None) or int(path.name.split("-")[0]) < since_ns:
            mine.append(path)
        else:
            other = True
    return mine, other


def _replay(client, pending: list[Path] | None = None) -> int:
    """Write the spooled records (default: all) oldest first, removing each once written; the first that fails
    raises."""
    pending = _spooled() if pending is None else pending
    for path in pending:
        _write(client, json.loads(path.read_text()))
        path.unlink()
        shutil.rmtree(path.with_suffix(""), ignore_errors=True)
    return len(pending)


def sync() -> int:
    """`roadsense tracking sync`: write every spooled record now (after the one a running writer writes); how many."""
    return _with_store(_replay)


def pipeline_config(cfg) -> None:
    """Snakemake onstart: the invocation's composed config, which its parent run is made from (a job loads only
    the overrides that touch its own keys); its jobs inherit $ROADSENSE_PIPELINE_CONFIG."""
    path = spool_dir() / "pipelines" / f"{os.environ['ROADSENSE_PIPELINE_RUN']}.json"
    with atomic_path(path) as tmp:
        Path(tmp).write_text(json.dumps({"config": cfg.model_dump(mode="json"), "preset": cfg.preset,
                                         "params_hash": cfg.params_hash()}))
    os.environ["ROADSENSE_PIPELINE_CONFIG"] = str(path)


def flush() -> None:
    """Snakemake onsuccess / onerror: every run of the pipeline written when snakemake returns (the jobs' writers
    write to the jobs' logs, not to snakemake's output); a fault is a warning, the records stay spooled."""
    with contextlib.suppress(KeyError, OSError):  # the jobs' records carry what they read of it
        Path(os.environ["ROADSENSE_PIPELINE_CONFIG"]).unlink()
    _write_spooled()


def _write_spooled(pending: list[Path] | None = None) -> bool:
    """Write the spool (default: every record); a fault is a warning, never an error: False, the records stay
    spooled."""
    if not (_spooled() if pending is None else pending):
        return True
    try:
        _with_store(lambda client: _replay(client, pending))
        return True
    except Exception as exc:  # noqa: BLE001 — a tracking fault must never fail a stage or the pipeline
        print(f"roadsense: warning: MLflow write failed ({one_line(exc, 300)}); the runs stay in {spool_dir()} "
              "and are written by the next stage or `roadsense tracking sync`", file=sys.stderr)
        return False


def _batches(client, rid: str, params=(), metrics=()) -> None:
    for i in range(0, len(params), 100):  # MLflow caps a batch at 100 params / 1000 metrics
        client.log_batch(rid, params=params[i:i + 100])
    for i in range(0, len(metrics), 1000):
        client.log_batch(rid, metrics=metrics[i:i + 1000])


def _parent(client, exp: str, info: dict) -> str:
    """The pipeline run `info` names: found, or created with the full config (params, files)."""
    from mlflow.entities import Param

    found = client.search_runs([exp], filter_string=f"tags.`{PIPELINE_TAG}` = '{info['key']}' and "
                               f"tags.`{ROLE_TAG}` = 'pipeline'", max_results=1)
    if found:
        return found[0].info.run_id
    rid = client.create_run(exp, run_name=f"pipeline {info['key']}", start_time=info["start_ms"],
                            tags=info["tags"]).info.run_id
    _batches(client, rid, params=[Param(k, v) for k, v in info["params"].items()])
    for path in info["artifacts"]:
        client.log_artifact(rid, path)
    return rid


def _write(client, rec: dict) -> None:
    """A stage's record as a child run, then its parent's status, end time and headline numbers."""
    from mlflow.entities import Metric, Param

    exp = _experiment_id(client)
    parent = _parent(client, exp, rec["parent"])
    for old in client.search_runs([exp], filter_string=f"tags.`{RECORD_TAG}` = '{rec['id']}'", max_results=10):
        if old.info.status != "RUNNING":
            return  # written before; only its spool file's removal failed
        client.delete_run(old.info.run_id)  # half-written by an attempt that failed: write it whole again
    run = client.create_run(exp, run_name=rec["name"], start_time=rec["start_ms"],
                            tags={**rec["tags"], RECORD_TAG: rec["id"], "mlflow.parentRunId": parent})
    rid = run.info.run_id
    _batches(client, rid, params=[Param(k, v) for k, v in rec["params"].items()],
             metrics=[Metric(k, v, rec["end_ms"], s) for k, v, s in rec["metrics"]])
    for path in rec["artifacts"]:
        client.log_artifact(rid, path)
    for model in rec["models"]:
        client.log_artifacts(rid, model["dir"], model["name"])
        _register(client, model["registered_name"], f"{run.info.artifact_uri}/{model['name']}", rid)
    client.set_terminated(rid, rec["status"], end_time=rec["end_ms"])
    _batches(client, parent, metrics=[Metric(k, v, rec["end_ms"], 0) for k, v in rec["headline"].items()])
    _conclude(client, parent, rec)


def _conclude(client, parent: str, rec: dict) -> None:
    """The parent's status (FAILED while a stage's latest run failed) and end time (its last child's). Each stage's
    latest end and status is a tag on the parent, so this reads one run: a search over the children loaded every
    child's params and grew with each repro under the same commit and params (with the record lookup, 7.8 s of a
    14 s `tracking sync` of 32 records into a store of three tiny-DAG runs)."""
    tags = client.get_run(parent).data.tags
    key = f"{LATEST_TAG}.{rec['name'].replace('@', '/')}"   # MLflow tag keys take no '@'
    if int(tags.get(key, "0 -").split()[0]) <= rec["end_ms"]:
        tags[key] = f"{rec['end_ms']} {rec['status']}"
        client.set_tag(parent, key, tags[key])
    latest = [v.split() for k, v in tags.items() if k.startswith(LATEST_TAG + ".")]
    status = "FAILED" if {"FAILED", "KILLED"} & {s for _, s in latest} else "FINISHED"
    client.set_terminated(parent, status, end_time=max(int(end) for end, _ in latest))


def _register(client, name: str, source: str, run_id: str) -> None:
    from mlflow.exceptions import MlflowException

    try:
        client.create_registered_model(name)
    except MlflowException as exc:
        if exc.error_code != "RESOURCE_ALREADY_EXISTS":
            raise
    client.create_model_version(name, source, run_id=run_id)


# ------------------------------------------------------------------ the writer process

def write_spool(grace_s: float = 10.0) -> None:
    """The writer: one at a time (a file lock), started by a stage that spooled; writes the spool until it has
    stayed empty for `grace_s`, and exits. It holds the stderr of the stage that started it until the spool is first
    empty, so a caller that reads a pipeline's output to its end (a pipe, CI) returns with every run written; a
    stage that finds it running waits for its own record instead (run_record._hand_over). So it can stay for
    the next stages of a `dvc repro` chain without holding up a reader, and MLflow is imported once for them (3.4 s
    of CPU a start). It leaves as soon as a stage that tracks to another store (another MLFLOW_TRACKING_URI) spools
    a record, so that stage starts a writer of its own instead of its run landing in this one's store (_claims).
    A fault is a warning: the records stay spooled."""
    held = True   # the starting stage's stderr: a reader of the pipeline's output waits for every holder to close it
    store, since, stores = tracking_uri(), time.time_ns(), {}
    while True:
        with open(spool_dir() / "writer.lock", "a") as fh:
            if not try_lock(fh):
                return
            idle = time.time()
            while time.time() - idle < grace_s:
                mine, other = _claims(store, since, stores)
                if other:
                    return
                if mine:
                    if not _write_spooled(mine):
                        return
                    idle = time.time()
                elif held:
                    with open(os.devnull, "w") as devnull:
                        os.dup2(devnull.fileno(), 2)
                    held = False
                time.sleep(0.05)
        if not _claims(store, since, stores)[0]:  # a record spooled while this held the lock is never left behind
            return
