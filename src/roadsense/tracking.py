"""The only module that talks to MLflow.

Each stage opens `stage_run(...)`, records params/metrics/artifacts in memory, and on success
flushes them as one child run under the pipeline run's parent. Flushing holds an exclusive file
lock, so parallel stages (snakemake -j2) never race on SQLite ("database is locked") or on the
first-use schema migration; a lock error that still slips through (e.g. `mlflow ui` reading) is
retried.

Store: $MLFLOW_TRACKING_URI, else sqlite:///<root>/mlflow.db with artifacts in <root>/mlartifacts.
Parent run: one per pipeline run, keyed by $ROADSENSE_PIPELINE_RUN (the Snakefile sets a fresh one
per invocation), else by git commit + params hash (dvc repro).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import subprocess
import time
from pathlib import Path
from typing import Any, Iterator

from . import repo_root

EXPERIMENT = "roadsense"
PIPELINE_TAG = "roadsense.pipeline_run"
ROLE_TAG = "roadsense.role"  # "pipeline" (parent) or "stage" (child)


def tracking_uri() -> str:
    return os.environ.get("MLFLOW_TRACKING_URI") or f"sqlite:///{repo_root() / 'mlflow.db'}"


def _lock_path() -> Path:
    uri = tracking_uri()
    if uri.startswith("sqlite:///"):
        return Path(uri.removeprefix("sqlite:///") + ".lock")
    return repo_root() / ".mlflow.lock"


@contextlib.contextmanager
def _store_lock() -> Iterator[None]:
    path = _lock_path()
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo_root(), capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=repo_root(),
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    commit = out.stdout.strip() if out.returncode == 0 else "unknown"
    return commit + ("-dirty" if dirty and commit != "unknown" else "")


def pipeline_run_key(commit: str, params_hash: str) -> str:
    return os.environ.get("ROADSENSE_PIPELINE_RUN") or f"{commit[:12]}-{params_hash}"


def _client():
    import logging

    from mlflow.tracking import MlflowClient

    logging.getLogger("mlflow").setLevel(logging.WARNING)  # keep schema-migration chatter out of stage logs
    return MlflowClient(tracking_uri=tracking_uri())


def _experiment_id(client) -> str:
    exp = client.get_experiment_by_name(EXPERIMENT)
    if exp is not None:
        return exp.experiment_id
    location = None
    if tracking_uri().startswith("sqlite:///"):
        location = (Path(tracking_uri().removeprefix("sqlite:///")).parent / "mlartifacts").as_uri()
    return client.create_experiment(EXPERIMENT, artifact_location=location)


def init_store() -> None:
    """Create the store, its schema and the experiment once (the Snakefile calls this on start)."""
    _with_retry(lambda: _experiment_id(_client()))


def _with_retry(fn, attempts: int = 8):
    with _store_lock():
        for i in range(attempts):
            try:
                return fn()
            except Exception as exc:  # sqlite lock errors surface as several exception types
                if "locked" not in str(exc).lower() or i == attempts - 1:
                    raise
                time.sleep(0.2 * 2**i)


def _flatten(d: dict, prefix: str = "") -> dict[str, str]:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = str(v)
    return out


class StageRun:
    """What one stage records; written to MLflow only when the stage succeeds."""

    def __init__(self, stage: str, cfg, road: str | None, params: dict[str, Any]):
        self.stage, self.road, self.cfg = stage, road, cfg
        self.params = _flatten(params)
        self.metrics: list[tuple[str, float, int]] = []
        self.artifacts: list[Path] = []
        self.tags = {"stage": stage, "road": road or "", "preset": cfg.preset, "params_hash": cfg.params_hash(),
                     "git_commit": git_commit()}
        self.started = time.time()

    def log_metrics(self, metrics: dict[str, float], step: int = 0) -> None:
        self.metrics += [(k, float(v), step) for k, v in metrics.items()]

    def log_series(self, name: str, values, steps=None) -> None:
        steps = range(len(values)) if steps is None else steps
        self.metrics += [(name, float(v), int(s)) for s, v in zip(steps, values)]

    def log_artifact(self, *paths: str | os.PathLike) -> None:
        self.artifacts += [Path(p) for p in paths]

    def flush(self) -> str:
        self.log_metrics({"duration_s": time.time() - self.started})
        return _with_retry(self._write)

    def _write(self) -> str:
        from mlflow.entities import Metric, Param

        client = _client()
        exp = _experiment_id(client)
        key = pipeline_run_key(self.tags["git_commit"], self.tags["params_hash"])
        found = client.search_runs([exp], filter_string=f"tags.`{PIPELINE_TAG}` = '{key}' and tags.`{ROLE_TAG}` = 'pipeline'",
                                   max_results=1)
        if found:
            parent = found[0].info.run_id
        else:
            parent = client.create_run(exp, run_name=f"pipeline {key}", tags={PIPELINE_TAG: key, ROLE_TAG: "pipeline", "preset": self.cfg.preset,
                                                                            "params_hash": self.tags["params_hash"],
                                                                            "git_commit": self.tags["git_commit"]}).info.run_id
            all_params = [Param(k, v) for k, v in _flatten(self.cfg.model_dump(mode="json")).items()]
            for i in range(0, len(all_params), 100):
                client.log_batch(parent, params=all_params[i:i + 100])
        name = f"{self.stage}@{self.road}" if self.road else self.stage
        run = client.create_run(exp, run_name=name, tags={**self.tags, PIPELINE_TAG: key, ROLE_TAG: "stage",
                                                             "mlflow.parentRunId": parent})
        rid = run.info.run_id
        now = int(time.time() * 1000)
        params = [Param(k, v) for k, v in self.params.items()]
        metrics = [Metric(k, v, now, s) for k, v, s in self.metrics]
        for i in range(0, len(params), 100):  # MLflow caps a batch at 100 params / 1000 metrics
            client.log_batch(rid, params=params[i:i + 100])
        for i in range(0, len(metrics), 1000):
            client.log_batch(rid, metrics=metrics[i:i + 1000])
        for path in self.artifacts:
            client.log_artifact(rid, str(path))
        client.set_terminated(rid)
        return rid


@contextlib.contextmanager
def stage_run(stage: str, cfg, road: str | None = None, params: dict[str, Any] | None = None) -> Iterator[StageRun]:
    run = StageRun(stage, cfg, road, params or {})
    yield run
    run.flush()
