"""The only module that talks to MLflow.

Runs: experiment `roadsense`, one parent run per pipeline run, one child run per stage.
- Snakemake: `onstart` spools the parent from the full composed config (`pipeline_start`; the writer thread
  writes it before any stage's run), `onsuccess` /
  `onerror` end it FINISHED (with the headline metrics read from the results files) or FAILED
  (`pipeline_end`). Its jobs find it by $ROADSENSE_PIPELINE_RUN, which the Snakefile sets.
- DVC (no hooks): the parent is keyed by git commit + params hash; the first stage to write creates it from
  its config (the full one: a DVC stage loads params.yaml whole), the last stage (reproduction) ends it
  FINISHED with the headline metrics, a failing stage FAILED.
A pipeline run left RUNNING by a process that died (kill -9, a lost node) is ended KILLED by the next
pipeline run or `roadsense tracking sync` (its owner process is a tag: host, pid and start time); one of a
`dvc repro <stage>` that exited with no stage running (marks in <spool>/dvc/) is ended FINISHED there.
A stage records in memory and writes its child run once, when it succeeded, with its real start and end.
A stage only spools its record (no MLflow import, no store to open: 2 s of a short stage's 3.6 s) and a
writer writes the spool while the pipeline runs: under Snakemake one thread in its process (`writer_start`
in onstart, every 2 s; `writer_stop` in onsuccess / onerror writes the rest), under DVC one background
process per `dvc` process (started by the first stage that spools, `write_in_background`), which inherits
the stage's stderr (its warnings reach dvc's terminal) and exits once that `dvc` is gone and the spool is
written. `roadsense tracking sync` writes what is left, so after it every finished stage is in the store.

Tracking faults never cost work: every write is bounded (the store's file lock and SQLite's "database is
locked" retries within $ROADSENSE_TRACKING_WINDOW_S, a server that is down found by a 2 s connect probe,
MLflow's HTTP retries capped); a write that still fails is spooled (<project>/.mlflow-spool/, with copies
of its files and models), a warning is printed and the stage succeeds. Spooled records are written, in
order, before the next record (next stage, next pipeline run) or by `roadsense tracking sync`; each carries
an id, so a replay never writes a run twice.

Store: $MLFLOW_TRACKING_URI, else sqlite:///<project>/mlflow.db with artifacts in <project>/mlartifacts,
<project> being the main checkout also for `dvc exp run --temp` / `--queue`, whose workspaces are temp
folders under <project>/.dvc/tmp/exps/ (deleted with their own files).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path
from typing import Any, Iterator
from urllib.parse import urlparse

from . import repo_root
from .io import one_line

EXPERIMENT = "roadsense"
PIPELINE_TAG = "roadsense.pipeline_run"
ROLE_TAG = "roadsense.role"      # "pipeline" (parent) or "stage" (child)
RECORD_TAG = "roadsense.record"  # the id of the record a run was written from
OWNER_TAG = "roadsense.owner"    # host:pid:start-ticks of the process a pipeline run lives in (snakemake, dvc)
# MLflow 3's UI opens an experiment on its Traces tab unless this tag says it is model training
KIND_TAG, KIND = "mlflow.experimentKind", "custom_model_development"
SPOOL = ".mlflow-spool"
DEFER_ENV = "ROADSENSE_TRACKING_DEFER"  # "1": a writer thread (Snakemake's process) writes the stages' records
# MLflow's HTTP client retries a refused connection for minutes by default (7 retries, backoff 2, 120 s timeout)
HTTP_DEFAULTS = {"MLFLOW_HTTP_REQUEST_MAX_RETRIES": "2", "MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR": "1",
                 "MLFLOW_HTTP_REQUEST_TIMEOUT": "20"}


def project_root() -> Path:
    """The main checkout: repo_root(), or the project a DVC experiment's temp workspace lies in."""
    root = repo_root()
    parts = root.parts
    for i in range(len(parts) - 3, 0, -1):
        if parts[i:i + 3] == (".dvc", "tmp", "exps"):
            return Path(*parts[:i])
    return root


def tracking_uri() -> str:
    return os.environ.get("MLFLOW_TRACKING_URI") or f"sqlite:///{project_root() / 'mlflow.db'}"


def spool_dir() -> Path:
    return project_root() / SPOOL


def _window_s() -> float:
    return float(os.environ.get("ROADSENSE_TRACKING_WINDOW_S", "120"))


def _lock_path() -> Path:
    uri = tracking_uri()
    if uri.startswith("sqlite:///"):
        return Path(uri.removeprefix("sqlite:///") + ".lock")
    return project_root() / ".mlflow.lock"


class TrackingUnavailable(RuntimeError):
    pass


@contextlib.contextmanager
def _store_lock(deadline: float) -> Iterator[None]:
    """One writer at a time (parallel stages never race on SQLite or its first-use migration), waiting at
    most until `deadline`."""
    path = _lock_path()
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as fh:
        while True:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.time() > deadline:
                    raise TrackingUnavailable(f"{path} held by another process for {_window_s():g} s") from None
                time.sleep(0.1)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _probe() -> None:
    """A server that is down is known in 2 s, not after MLflow's HTTP retries."""
    uri = urlparse(tracking_uri())
    if uri.scheme in ("http", "https"):
        port = uri.port or (443 if uri.scheme == "https" else 80)
        try:
            socket.create_connection((uri.hostname, port), timeout=2).close()
        except OSError as exc:
            raise TrackingUnavailable(f"MLflow server {uri.hostname}:{port} unreachable ({exc})") from None


def _with_store(fn):
    """fn(client) under the store lock, retried on SQLite lock errors until the retry window ends."""
    deadline = time.time() + _window_s()
    _probe()
    with _store_lock(deadline):
        for i in range(1000):
            try:
                return fn(_client())
            except Exception as exc:  # sqlite lock errors surface as several exception types
                if "locked" not in str(exc).lower() or time.time() > deadline:
                    raise
                time.sleep(min(0.2 * 2**i, max(0.0, deadline - time.time())))


def git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo_root(), capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=repo_root(),
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    commit = out.stdout.strip() if out.returncode == 0 else "unknown"
    return commit + ("-dirty" if dirty and commit != "unknown" else "")


def under_snakemake() -> bool:
    return bool(os.environ.get("ROADSENSE_PIPELINE_RUN"))


def pipeline_run_key(commit: str, params_hash: str) -> str:
    return os.environ.get("ROADSENSE_PIPELINE_RUN") or f"{commit[:12]}-{params_hash}"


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


def _flatten(d: dict, prefix: str = "") -> dict[str, str]:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = str(v)
    return out


def _now_ms() -> int:
    return int(time.time() * 1000)


def _commit_tags(commit: str) -> dict[str, str]:
    return {"git_commit": commit, "mlflow.source.git.commit": commit.removesuffix("-dirty")}


def _parent_info(cfg, full: bool, staging: Path) -> dict:
    """What the parent run is created with: tags, and when `full` the whole composed config as params and
    artifacts (config.yaml, requirements.lock)."""
    import yaml

    commit = git_commit()
    key = pipeline_run_key(commit, cfg.params_hash())
    info = {"key": key, "tags": {PIPELINE_TAG: key, ROLE_TAG: "pipeline"}, "params": {}, "artifacts": []}
    if full:
        info["tags"].update({"preset": cfg.preset, "params_hash": cfg.params_hash(), **_commit_tags(commit)})
        owner = _owner()
        if owner:
            info["tags"][OWNER_TAG] = owner
        info["params"] = _flatten(cfg.model_dump(mode="json"))
        (staging / "config.yaml").write_text(yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False))
        info["artifacts"] = [str(staging / "config.yaml")]
        lock = repo_root() / "requirements.lock"
        if lock.is_file():
            info["artifacts"].append(str(lock))
    return info


# ------------------------------------------------------------------ pipeline runs whose process is gone

def _proc_start(pid: int) -> str | None:
    """The start time (clock ticks since boot) of a live process, None if there is none: with the pid it
    names one process, even after the pid is reused."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat.rsplit(")", 1)[1].split()
    return None if fields[0] == "Z" else fields[19]


def _owner() -> str | None:
    """The process a pipeline run lives in: under Snakemake this one (onstart runs in Snakemake's process),
    under DVC the `dvc` process the stage runs under (found up the parent chain). None off Linux."""
    pid = os.getpid()
    if not under_snakemake():
        pid = os.getppid()
        while pid > 1:
            try:
                argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
                ppid = int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                return None
            if any(os.path.basename(a.decode(errors="replace")) == "dvc" for a in argv[:2]):
                break
            pid = ppid
        else:
            return None
    start = _proc_start(pid)
    return f"{socket.gethostname()}:{pid}:{start}" if start else None


def _owner_key(owner: str) -> str:
    """host:pid:start -> "pid-start", the name of a `dvc` process's marks folder and writer lock."""
    _, pid, start = owner.split(":", 2)
    return f"{pid}-{start}"


def _dvc_marks(owner: str) -> Path:
    """Under `dvc repro`: the folder of marks of the stages that `dvc` process (host:pid:start) is running."""
    return spool_dir() / "dvc" / _owner_key(owner)


def _dvc_owner() -> str | None:
    """Under `dvc repro` (a DVC stage, not a Snakemake job): the `dvc` process (host:pid:start), else None."""
    return _owner() if os.environ.get("DVC_STAGE") and not under_snakemake() else None


@contextlib.contextmanager
def running_mark(stage: str) -> Iterator[None]:
    """A DVC stage's mark from its first line (cli) to its end, removed only when it succeeded: so once its
    `dvc` process is gone, a pipeline run that no final stage ended (`dvc repro <stage>`) is told from one
    stopped mid-stage (killed, interrupted, or failed before its run could say FAILED)."""
    owner = _dvc_owner()
    if owner is None:
        yield
        return
    mark = _dvc_marks(owner) / f"{stage}-{os.getpid()}"
    mark.parent.mkdir(parents=True, exist_ok=True)
    mark.touch()
    yield
    mark.unlink(missing_ok=True)


def _remove_dead_marks() -> None:
    """Mark folders and writer locks of `dvc` processes that are gone (a run ended by its last stage, or
    judged already), except those of a dvc whose records are still spooled: its run may not be in the store
    yet, and its marks judge it once it is."""
    waiting = set()
    for path in _spooled():
        try:
            waiting.add(_owner_key(json.loads(path.read_text())["parent"]["tags"][OWNER_TAG]))
        except (OSError, ValueError, KeyError):  # not under dvc (no owner), or unreadable: nothing to keep
            continue
    for sub in ("dvc", "writers"):
        for entry in (spool_dir() / sub).glob("*-*") if (spool_dir() / sub).is_dir() else ():
            name = entry.name.removesuffix(".lock")
            pid, _, start = name.partition("-")
            if name in waiting or (pid.isdigit() and _proc_start(int(pid)) == start):
                continue
            if entry.is_dir():
                shutil.rmtree(entry, ignore_errors=True)
            else:
                entry.unlink(missing_ok=True)


def _reap(client, exp: str) -> None:
    """Pipeline runs left RUNNING by a process that is gone are ended at their last stage's end: KILLED
    (kill -9, Ctrl-C, a node lost), or FINISHED when it was a `dvc repro` of part of the DAG that exited with
    no stage running (its marks, in this project). Only runs of this host are judged."""
    host = socket.gethostname()
    stale = client.search_runs([exp], filter_string=f"tags.`{ROLE_TAG}` = 'pipeline' and attributes.status = 'RUNNING'",
                               max_results=200)
    for run in stale:
        owner = run.data.tags.get(OWNER_TAG, "")
        h, _, rest = owner.partition(":")
        pid, _, start = rest.partition(":")
        if h != host or not pid.isdigit() or _proc_start(int(pid)) == start:
            continue
        last = client.search_runs([exp], filter_string=f"tags.`mlflow.parentRunId` = '{run.info.run_id}'",
                                  order_by=["attributes.end_time DESC"], max_results=1)
        end = max([run.info.start_time] + [r.info.end_time or 0 for r in last])
        marks = _dvc_marks(owner)
        running = sorted(m.name.rsplit("-", 1)[0] for m in marks.iterdir()) if marks.is_dir() else None
        if running == []:
            status, why = "FINISHED", (f"FINISHED: its dvc process {h}:{pid} exited with no stage running (a `dvc "
                                       "repro` of part of the DAG, which no final stage ends, or one stopped "
                                       "between stages)")
        else:
            status = "KILLED"
            why = f"KILLED: its process {h}:{pid} ended without ending it" + (
                f", while {', '.join(running)} ran" if running else "")
        client.set_tag(run.info.run_id, "roadsense.ended", why)
        client.set_terminated(run.info.run_id, status, end_time=end)
    _remove_dead_marks()


# ------------------------------------------------------------------ headline metrics (the parent's)

def headline_metrics(root: Path | None = None, outputs: list[str] | None = None) -> dict[str, float]:
    """The study's results, from the results files present: Table 4 currents, autoencoder PSNR, CNN accuracy,
    route objectives (what two pipeline runs are compared on). `outputs`: the files of the run's DAG, so a
    partial run (`snakemake control`) does not report files that other params may have made."""
    import csv

    root = root or repo_root()
    out: dict[str, float] = {}
    wanted = None if outputs is None else {os.path.normpath(o) for o in outputs}

    def present(rel):
        return (root / rel).is_file() and (wanted is None or rel in wanted)

    def read(rel):
        return json.loads((root / rel).read_text()) if present(rel) else {}

    table4 = root / "results/suspension/table4.csv"
    if present("results/suspension/table4.csv"):
        with open(table4) as fh:
            out.update({f"table4.current_a.{r['road']}": float(r["current_a"]) for r in csv.DictReader(fh)})
    ae = read("results/vision/autoencoder/metrics.json")
    if "val_psnr_db" in ae:
        out["autoencoder.val_psnr_db"] = ae["val_psnr_db"]
    cnn = read("results/classifier/metrics.json")
    out.update({f"classifier.{k}": cnn[k] for k in ("accuracy", "macro_f1") if k in cnn})
    ctl = read("results/control/metrics.json")
    out.update({f"control.{s}.objective": ctl[s]["objective"] for s in ("passive", "fixed", "recognition", "oracle")
                if isinstance(ctl.get(s), dict) and "objective" in ctl[s]})
    if "recognition_accuracy" in ctl:
        out["control.recognition_accuracy"] = ctl["recognition_accuracy"]
    abl = read("results/ablation/metrics.json")
    out.update({f"ablation.{k}.accuracy": abl[k]["accuracy"] for k in ("decoded", "raw") if k in abl})
    return {k: float(v) for k, v in out.items()}


# ------------------------------------------------------------------ records: written, or spooled and replayed

def _deliver(record: dict) -> bool:
    """Write the spooled records, then `record`; on failure spool `record` and warn. True if written."""
    try:
        _with_store(lambda client: (_replay(client, quiet=True), _write(client, record)))
        return True
    except BaseException as exc:  # noqa: BLE001 — a tracking fault must never fail the stage
        if not isinstance(exc, Exception):  # Ctrl-C / SIGTERM: keep the record, then stop as asked
            _spool(record)
            raise
        reason = one_line(exc, 300)
        try:
            kept = f"is kept in {_spool(record)} and is written by the next stage, the next pipeline run or " \
                   "`roadsense tracking sync`"
        except OSError as spool_exc:
            kept = f"is LOST: it could not be spooled either ({spool_exc})"
        print(f"roadsense: warning: MLflow write failed ({reason}); the {record['name']} run {kept}", file=sys.stderr)
        return False


def _hand_over(record: dict) -> bool:
    """Spool `record` for a writer when there is one (Snakemake's thread; under DVC the background process,
    started here if none runs), else (or with no spool to write to) write it now. True if spooled or written."""
    thread = os.environ.get(DEFER_ENV) == "1"
    owner = None if thread else _dvc_owner()
    if thread or owner:
        try:
            _spool(record)
        except OSError:
            return _deliver(record)
        if owner:
            _start_background_writer(owner)
        return True
    return _deliver(record)


def _spooled() -> list[Path]:
    """The spooled records, oldest first: `<time_ns>-<id>.json` (not a record's temp while it is written)."""
    return sorted(spool_dir().glob("[0-9]*.json")) if spool_dir().is_dir() else []


def _pending() -> bool:
    return bool(_spooled())


def _spool(record: dict) -> Path:
    """The record as JSON in the spool, with copies of its files (the originals may change before replay)."""
    d = spool_dir()
    stem = f"{time.time_ns()}-{record['id']}"
    files = d / stem
    rec = json.loads(json.dumps(record))
    for section in (rec, rec["parent"]):
        for i, src in enumerate(section.get("artifacts", [])):
            dest = files / f"a{len(list(files.glob('a*')))}" / Path(src).name
            dest.parent.mkdir(parents=True, exist_ok=True)
            (shutil.copytree if Path(src).is_dir() else shutil.copy2)(src, dest)
            section["artifacts"][i] = str(dest)
    for model in rec.get("models", []):
        dest = files / "models" / model["name"]
        shutil.copytree(model["dir"], dest)
        model["dir"] = str(dest)
    from .io import atomic_path

    with atomic_path(d / f"{stem}.json") as tmp:
        Path(tmp).write_text(json.dumps(rec))
    return d / f"{stem}.json"


def _replay(client, quiet: bool) -> tuple[int, int]:
    """Write the spooled records oldest first, removing each once written; stop at the first that fails
    (raising it unless `quiet`). Returns (written, left)."""
    pending = _spooled()
    for n, path in enumerate(pending):
        try:
            _write(client, json.loads(path.read_text()))
        except Exception:
            if quiet:
                return n, len(pending) - n
            raise
        path.unlink()
        shutil.rmtree(path.with_suffix(""), ignore_errors=True)
    return len(pending), 0


def sync() -> tuple[int, int]:
    """`roadsense tracking sync`: write every spooled record now, and end pipeline runs whose process is gone.
    Returns (written, left)."""
    return _with_store(lambda client: (_replay(client, quiet=False), _reap(client, _experiment_id(client)))[0])


_METRIC_NAME = re.compile(r"[A-Za-z0-9_\-. :/]+")


def _metric_name(name: str) -> str:
    """The name, if MLflow accepts it: refused here, in the stage, rather than by the store when the spooled run
    is written (where it would hold up the records behind it)."""
    if not _METRIC_NAME.fullmatch(name):
        raise ValueError(f"metric name {name!r}: MLflow allows only letters, digits and _ - . space : /")
    return name


def ui_url(base: str = "http://127.0.0.1:5000") -> str:
    """The experiment's runs page (MLflow 3.18's UI takes its GenAI/model-training switch from the URL or from
    browser storage, GenAI by default, before the experiment's kind tag: workflowType picks runs)."""
    return f"{base}/#/experiments/{_with_store(_experiment_id)}?workflowType=machine_learning"


def _find(client, exp: str, filter_string: str):
    return client.search_runs([exp], filter_string=filter_string, max_results=10)


def _parent(client, exp: str, info: dict, start_ms: int) -> str:
    from mlflow.entities import Param

    found = _find(client, exp, f"tags.`{PIPELINE_TAG}` = '{info['key']}' and tags.`{ROLE_TAG}` = 'pipeline'")
    if found:
        rid = found[0].info.run_id
        for k, v in info["tags"].items():
            client.set_tag(rid, k, v)
    else:
        _reap(client, exp)   # a new pipeline run: end the ones whose process died first
        rid = client.create_run(exp, run_name=f"pipeline {info['key']}", start_time=start_ms,
                                tags=info["tags"]).info.run_id
    params = [Param(k, v) for k, v in info["params"].items()]
    for i in range(0, len(params), 100):  # MLflow caps a batch at 100 params; the same value again is allowed
        client.log_batch(rid, params=params[i:i + 100])
    for path in info["artifacts"]:
        client.log_artifact(rid, path)
    return rid


def _write(client, rec: dict) -> None:
    from mlflow.entities import Metric, Param

    exp = _experiment_id(client)
    parent = _parent(client, exp, rec["parent"], rec["start_ms"])
    if rec["kind"] == "pipeline_end":
        metrics = [Metric(k, v, rec["end_ms"], 0) for k, v in rec["metrics"].items()]
        if metrics:
            client.log_batch(parent, metrics=metrics)
        client.set_terminated(parent, rec["status"], end_time=rec["end_ms"])
        return
    if rec["kind"] != "stage":
        return
    for old in _find(client, exp, f"tags.`{RECORD_TAG}` = '{rec['id']}'"):
        if old.info.status == "FINISHED":
            return  # written before; only its spool file's removal failed
        client.delete_run(old.info.run_id)  # half-written by an attempt that failed: write it whole again
    run = client.create_run(exp, run_name=rec["name"], start_time=rec["start_ms"],
                            tags={**rec["tags"], RECORD_TAG: rec["id"], "mlflow.parentRunId": parent})
    rid = run.info.run_id
    params = [Param(k, v) for k, v in rec["params"].items()]
    metrics = [Metric(k, v, rec["end_ms"], s) for k, v, s in rec["metrics"]]
    for i in range(0, len(params), 100):  # MLflow caps a batch at 100 params / 1000 metrics
        client.log_batch(rid, params=params[i:i + 100])
    for i in range(0, len(metrics), 1000):
        client.log_batch(rid, metrics=metrics[i:i + 1000])
    for path in rec["artifacts"]:
        client.log_artifact(rid, path)
    for model in rec["models"]:
        client.log_artifacts(rid, model["dir"], model["name"])
        _register(client, model["registered_name"], f"{run.info.artifact_uri}/{model['name']}", rid)
    client.set_terminated(rid, "FINISHED", end_time=rec["end_ms"])


def _register(client, name: str, source: str, run_id: str) -> None:
    from mlflow.exceptions import MlflowException

    try:
        client.create_registered_model(name)
    except MlflowException as exc:
        if exc.error_code != "RESOURCE_ALREADY_EXISTS":
            raise
    client.create_model_version(name, source, run_id=run_id)


# ------------------------------------------------------------------ the pipeline (parent) run

def pipeline_start(cfg) -> None:
    """Snakemake onstart: the parent run, from the full composed config, before any job. With the writer
    thread running (`writer_start` first) it is spooled, and the thread writes it ahead of every stage's
    run, so no job waits for MLflow's import and the store's opening."""
    with tempfile.TemporaryDirectory(prefix="roadsense-track-") as staging:
        parent = _parent_info(cfg, True, Path(staging))
        record = {"kind": "pipeline_start", "id": uuid.uuid4().hex, "name": f"pipeline {parent['key']}",
                  "parent": parent, "start_ms": _now_ms()}
        (_hand_over if _writer is not None else _deliver)(record)  # spooled only for this process's writer


def pipeline_end(cfg, status: str, outputs: list[str] | None = None) -> None:
    """End the parent run: FINISHED with the headline metrics (of `outputs` only, when given: the files of
    Snakemake's DAG), or FAILED (Snakemake onsuccess / onerror; under DVC the last stage, or a stage that failed)."""
    with tempfile.TemporaryDirectory(prefix="roadsense-track-") as staging:
        parent = _parent_info(cfg, not under_snakemake(), Path(staging))
        try:
            metrics = headline_metrics(outputs=outputs) if status == "FINISHED" else {}
        except Exception as exc:  # noqa: BLE001 — a results file we cannot read must not fail a finished run
            print(f"roadsense: warning: the pipeline run's headline metrics were not read "
                  f"({one_line(exc, 300)})", file=sys.stderr)
            metrics = {}
        _hand_over({"kind": "pipeline_end", "id": uuid.uuid4().hex, "name": f"pipeline {parent['key']}",
                    "parent": parent, "status": status, "metrics": metrics, "start_ms": _now_ms(),
                    "end_ms": _now_ms()})  # under DVC spooled after the stages' records: written after them


class _Writer:
    """The thread that writes spooled records while the pipeline runs, under the store lock; a fault is
    printed once and retried on the next tick (the records stay spooled, as with any tracking fault)."""

    def __init__(self, every_s: float):
        import threading

        self.every_s, self.warned = every_s, ""
        self.stopping = threading.Event()
        self.thread = threading.Thread(target=self._loop, name="roadsense-mlflow-writer", daemon=True)

    def _loop(self) -> None:
        while not self.stopping.wait(self.every_s):
            self.drain()

    def drain(self) -> bool:
        """Write the spool; False if a write failed (the records stay spooled)."""
        if not _pending():
            return True
        try:
            _with_store(lambda client: _replay(client, quiet=False))
            return True
        except Exception as exc:  # noqa: BLE001 — a tracking fault must never stop the pipeline
            reason = one_line(exc, 300)
            if reason != self.warned:
                print(f"roadsense: warning: MLflow write failed ({reason}); the stage runs stay in {spool_dir()} "
                      "and are written by the next pipeline run or `roadsense tracking sync`", file=sys.stderr)
                self.warned = reason
            return False


_writer: _Writer | None = None


def writer_start(every_s: float = 2.0) -> None:
    """Snakemake onstart: stages spool their runs from now on ($ROADSENSE_TRACKING_DEFER, inherited by jobs),
    and this process writes them."""
    global _writer
    if _writer is None:
        _writer = _Writer(every_s)
        os.environ[DEFER_ENV] = "1"
        _writer.thread.start()


def writer_stop() -> None:
    """Snakemake onsuccess / onerror: stop the thread; `pipeline_end` then writes what is left first."""
    global _writer
    if _writer is not None:
        _writer.stopping.set()
        _writer.thread.join(timeout=max(60.0, _window_s() + 10))
        _writer = None
    os.environ.pop(DEFER_ENV, None)


def _writer_lock(owner: str) -> Path:
    """One writer per `dvc` process (host:pid:start): each lives as long as its dvc and shares its stderr, so
    two dvc runs in one project (`dvc queue start -j2`) each return with their own runs written."""
    path = spool_dir() / "writers" / f"{_owner_key(owner)}.lock"
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def _try_lock(fh) -> bool:
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except BlockingIOError:
        return False


def _start_background_writer(owner: str) -> None:
    """Under DVC: start `write_in_background` unless one runs (it holds the writer lock, and looks at the
    spool again after letting go of it, so a record spooled while it held the lock is never left behind).
    Its own session: dvc's Ctrl-C or kill of the stage's process group does not stop it mid-write. A writer
    that cannot start is a warning: the record stays spooled."""
    try:
        with open(_writer_lock(owner), "a") as fh:
            if not _try_lock(fh):
                return
            fcntl.flock(fh, fcntl.LOCK_UN)
        env = {**os.environ, "MLFLOW_TRACKING_URI": tracking_uri(), "ROADSENSE_ROOT": str(project_root())}
        code = "import sys; from roadsense import tracking; tracking.write_in_background(sys.argv[1])"
        subprocess.Popen([sys.executable, "-c", code, owner], cwd=project_root(), env=env, stdin=subprocess.DEVNULL,
                         stdout=subprocess.DEVNULL, start_new_session=True)
    except OSError as exc:
        print(f"roadsense: warning: the MLflow writer did not start ({one_line(exc, 300)}); the run stays in "
              f"{spool_dir()} and is written by the next stage, the next pipeline run or `roadsense tracking sync`",
              file=sys.stderr)


def write_in_background(owner: str, every_s: float = 0.25) -> None:
    """The DVC writer: writes the spool while the `dvc` process `owner` (host:pid:start) lives, then what is
    left, and exits. A write that fails is warned about once; after dvc is gone it is left spooled (for the
    next pipeline run or `roadsense tracking sync`)."""
    _, pid, start = owner.split(":", 2)
    writer = _Writer(every_s)
    with open(_writer_lock(owner), "a") as fh:
        while _try_lock(fh):
            alive = True
            while alive:
                alive = _proc_start(int(pid)) == start
                ok = writer.drain()
                if alive:
                    time.sleep(every_s)
            fcntl.flock(fh, fcntl.LOCK_UN)
            if not ok or not _pending():
                return


# ------------------------------------------------------------------ stage (child) runs

class StageRun:
    """What one stage records; written to MLflow only when the stage succeeds."""

    def __init__(self, stage: str, cfg, road: str | None, params: dict[str, Any]):
        self.stage, self.road, self.cfg = stage, road, cfg
        self.params = _flatten(params)
        self.metrics: list[tuple[str, float, int]] = []
        self.artifacts: list[Path] = []
        self.models: list[dict] = []
        self.staging = Path(tempfile.mkdtemp(prefix="roadsense-track-"))
        self.tags = {"stage": stage, "road": road or "", "preset": cfg.preset, "params_hash": cfg.params_hash(),
                     ROLE_TAG: "stage", **_commit_tags(git_commit())}
        self.started = _now_ms()

    def log_metrics(self, metrics: dict[str, float], step: int = 0) -> None:
        self.metrics += [(_metric_name(k), float(v), step) for k, v in metrics.items()]

    def log_series(self, name: str, values, steps=None) -> None:
        steps = range(len(values)) if steps is None else steps
        self.metrics += [(_metric_name(name), float(v), int(s)) for s, v in zip(steps, values)]

    def log_artifact(self, *paths: str | os.PathLike) -> None:
        self.artifacts += [Path(p) for p in paths]

    def log_model(self, model, name: str, registered_name: str) -> None:
        """A torch model as an MLflow model (`mlflow.pytorch.load_model("models:/<registered_name>/<v>")`),
        registered under `registered_name` when the run is written. Saved now (it may change later)."""
        import mlflow.pytorch

        lock = repo_root() / "requirements.lock"
        # pickle: MLflow 3's default (pt2, torch.export) needs an example input and fixes its batch size;
        # the pinned environment as requirements: inferring them would import and run the model again
        mlflow.pytorch.save_model(model, str(self.staging / name), serialization_format="pickle",
                                  pip_requirements=str(lock) if lock.is_file() else None)
        self.models.append({"name": name, "dir": str(self.staging / name), "registered_name": registered_name})

    def record(self) -> dict:
        name = f"{self.stage}@{self.road}" if self.road else self.stage
        end = _now_ms()
        self.log_metrics({"duration_s": (end - self.started) / 1000})
        parent = _parent_info(self.cfg, not under_snakemake(), self.staging)
        return {"kind": "stage", "id": uuid.uuid4().hex, "name": name, "parent": parent,
                "tags": {**self.tags, PIPELINE_TAG: parent["key"]}, "params": self.params, "metrics": self.metrics,
                "artifacts": [str(p) for p in self.artifacts], "models": self.models,
                "start_ms": self.started, "end_ms": end}

    def flush(self) -> bool:
        try:
            return _hand_over(self.record())
        finally:
            self.discard()

    def discard(self) -> None:
        shutil.rmtree(self.staging, ignore_errors=True)


@contextlib.contextmanager
def stage_run(stage: str, cfg, road: str | None = None, params: dict[str, Any] | None = None,
              last: bool = False) -> Iterator[StageRun]:
    """A stage's child run, written when the block succeeds. params: what it logs (default: the config subtree of
    the keys the registry says the stage reads). `last`: the DAG's final stage, which ends the pipeline run under
    DVC (Snakemake's onsuccess does it there)."""
    if params is None:
        from . import dag

        params = cfg.subtree(*dag.stage_keys(dag.STAGES[stage], road)) if stage in dag.STAGES else {}
    run = StageRun(stage, cfg, road, params)
    try:
        yield run
    except Exception:
        run.discard()
        if os.environ.get("DVC_STAGE") and not under_snakemake():
            pipeline_end(cfg, "FAILED")
        raise
    except BaseException:
        run.discard()
        raise
    run.flush()
    if last and not under_snakemake():
        pipeline_end(cfg, "FINISHED")
