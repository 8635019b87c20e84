"""The stage side of tracking: what a stage run records (params, metrics, files, models, headline numbers), kept in
memory and, when the stage ends (FINISHED, FAILED, or KILLED on Ctrl-C), spooled for the writer (tracking.py),
which it starts unless one runs. Nothing here imports MLflow except saving a model. The record names its pipeline
run: $ROADSENSE_PIPELINE_RUN (one per snakemake invocation), else git commit + params hash.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path
from typing import Any, Iterator

from . import git_commit, repo_root
from .io import atomic_path, one_line
from .tracking import PIPELINE_TAG, ROLE_TAG, project_root, spool_dir, tracking_uri, try_lock


def _flatten(d: dict, prefix: str = "") -> dict[str, str]:
    out = {}
    for k, v in d.items():
        out.update(_flatten(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": str(v)})
    return out


def _metric_name(name: str) -> str:
    """The name, if MLflow accepts it: refused in the stage, not when the spool is written (it would hold up the rest)."""
    if not re.fullmatch(r"[A-Za-z0-9_\-. :/]+", name):
        raise ValueError(f"metric name {name!r}: MLflow allows only letters, digits and _ - . space : /")
    return name


def _spool(record: dict) -> Path:
    """The record as JSON in the spool, with copies of its files (the originals may change before replay)."""
    stem = f"{time.time_ns()}-{record['id']}"
    files = spool_dir() / stem
    rec = json.loads(json.dumps(record))
    for section in (rec, rec["parent"]):
        for i, src in enumerate(section["artifacts"]):
            dest = files / f"a{len(list(files.glob('a*')))}" / Path(src).name
            dest.parent.mkdir(parents=True, exist_ok=True)
            (shutil.copytree if Path(src).is_dir() else shutil.copy2)(src, dest)
            section["artifacts"][i] = str(dest)
    for model in rec["models"]:
        shutil.copytree(model["dir"], files / "models" / model["name"])
        model["dir"] = str(files / "models" / model["name"])
    with atomic_path(spool_dir() / f"{stem}.json") as tmp:
        Path(tmp).write_text(json.dumps(rec))
    return spool_dir() / f"{stem}.json"


def _hand_over(record: dict) -> bool:
    """Spool `record` and make sure a writer runs. False (with a warning) when it cannot be spooled."""
    try:
        spooled = _spool(record)
    except OSError as exc:
        print(f"roadsense: warning: the {record['name']} run is LOST: it could not be spooled ({one_line(exc, 300)})",
              file=sys.stderr)
        return False
    try:
        # A running writer writes it, and the stage waits for that (bounded: a slow store leaves it spooled), so the run
        # is in the store when the stage exits, as when the stage starts the writer, which holds its stderr till then.
        # Its lock free while the record is still spooled: the writer stopped (a fault), so start one, which warns here.
        deadline = time.time() + 10
        with open(spool_dir() / "writer.lock", "a") as fh:
            while not try_lock(fh):
                if not spooled.exists() or time.time() > deadline:
                    return True
                time.sleep(0.05)
            if not spooled.exists():   # written by a writer that has just stopped
                return True
        env = {**os.environ, "MLFLOW_TRACKING_URI": tracking_uri(), "ROADSENSE_ROOT": str(project_root())}
        subprocess.Popen([sys.executable, "-c", "from roadsense import tracking; tracking.write_spool()"],
                         cwd=project_root(), env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                         start_new_session=True)  # not stopped mid-write by the stage's Ctrl-C
    except OSError as exc:
        print(f"roadsense: warning: the MLflow writer did not start ({one_line(exc, 300)}); the {record['name']} run "
              f"stays in {spool_dir()} and is written by the next stage or `roadsense tracking sync`", file=sys.stderr)
    return True


class StageRun:
    """What one stage records; handed over when the stage ends."""

    def __init__(self, stage: str, cfg, road: str | None, params: dict[str, Any]):
        self.stage, self.road, self.cfg = stage, road, cfg
        self.params = _flatten(params)
        self.metrics: list[tuple[str, float, int]] = []
        self.artifacts: list[Path] = []
        self.models: list[dict] = []
        self.headline: dict[str, float] = {}
        self.staging = Path(tempfile.mkdtemp(prefix="roadsense-track-"))
        self.started = int(time.time() * 1000)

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

    def record(self, status: str = "FINISHED") -> dict:
        import yaml

        end, commit, cfg = int(time.time() * 1000), git_commit(), self.cfg
        self.log_metrics({"duration_s": (end - self.started) / 1000})
        key = os.environ.get("ROADSENSE_PIPELINE_RUN") or f"{commit[:12]}-{cfg.params_hash()}"
        tags = {"git_commit": commit, "mlflow.source.git.commit": commit.removesuffix("-dirty"), PIPELINE_TAG: key}
        try:   # under Snakemake the invocation's config; else this stage's, which is the whole params.yaml + preset
            pipe = json.loads(Path(os.environ["ROADSENSE_PIPELINE_CONFIG"]).read_text())
        except (KeyError, OSError, ValueError):
            pipe = {"config": cfg.model_dump(mode="json"), "preset": cfg.preset, "params_hash": cfg.params_hash()}
        (self.staging / "config.yaml").write_text(yaml.safe_dump(pipe["config"], sort_keys=False))
        lock = repo_root() / "requirements.lock"
        parent = {"key": key, "params": _flatten(pipe["config"]),
                  "tags": {**tags, "preset": pipe["preset"], "params_hash": pipe["params_hash"], ROLE_TAG: "pipeline"},
                  "start_ms": int(os.environ.get("ROADSENSE_PIPELINE_START_MS", self.started)),
                  "artifacts": [str(self.staging / "config.yaml")] + ([str(lock)] if lock.is_file() else [])}
        done = status == "FINISHED"
        return {"id": uuid.uuid4().hex, "store": tracking_uri(),
                "name": f"{self.stage}@{self.road}" if self.road else self.stage,
                "status": status, "parent": parent, "params": self.params, "metrics": self.metrics,
                "tags": {**tags, "preset": cfg.preset, "params_hash": cfg.params_hash(), "stage": self.stage,
                         "road": self.road or "", ROLE_TAG: "stage"},
                "artifacts": [str(p) for p in self.artifacts] if done else [], "models": self.models if done else [],
                "headline": self.headline if done else {}, "start_ms": self.started, "end_ms": end}

    def hand_over(self, status: str = "FINISHED") -> bool:
        try:
            return _hand_over(self.record(status))
        finally:
            shutil.rmtree(self.staging, ignore_errors=True)


@contextlib.contextmanager
def stage_run(stage: str, cfg, road: str | None = None, params: dict[str, Any] | None = None,
              last: bool = False) -> Iterator[StageRun]:
    """A stage's child run, handed over when the block ends: FINISHED with what it logged and the headline
    numbers of its own outputs (of every results file for the DAG's `last` stage, which reads them all),
    FAILED or KILLED (Ctrl-C, SIGTERM) with its params and duration.
    params: what it logs (default: the config subtree of the keys the registry says the stage reads)."""
    from . import dag
    from .headline import headline_metrics

    known = dag.STAGES.get(stage)
    run = StageRun(stage, cfg, road, cfg.subtree(*dag.stage_keys(known, road)) if params is None and known else
                   params or {})
    try:
        yield run
    except Exception:
        run.hand_over("FAILED")
        raise
    except BaseException:
        run.hand_over("KILLED")
        raise
    outs = None if last or known is None else known.out_paths(list(cfg.roads), road)
    try:
        run.headline = headline_metrics(outputs=outs) if known else {}
    except Exception as exc:  # noqa: BLE001 — a results file we cannot read must not fail a finished stage
        print(f"roadsense: warning: headline metrics not read ({one_line(exc, 300)})", file=sys.stderr)
    run.hand_over()
