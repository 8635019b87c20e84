"""Parallel stages must never fail on SQLite locks or the first-use schema race."""

import os
import subprocess
import sys

from mlflow.tracking import MlflowClient

from roadsense import tracking

WORKER = """
import sys
from roadsense import config, tracking
cfg = config.load(["preset=tiny"])
with tracking.stage_run("probe", cfg, road=sys.argv[1], params={"i": sys.argv[1]}) as run:
    run.log_metrics({"value": float(sys.argv[1])})
    run.log_series("curve", [1.0, 2.0, 3.0])
"""


def test_parallel_stage_runs_on_a_fresh_store_all_land(tmp_path):
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    env = {**os.environ, "MLFLOW_TRACKING_URI": uri, "ROADSENSE_PIPELINE_RUN": "pipeline-under-test"}
    procs = [subprocess.Popen([sys.executable, "-c", WORKER, str(i)], env=env, stderr=subprocess.PIPE, text=True)
             for i in range(6)]  # all start before the store exists
    errors = [p.communicate(timeout=300)[1] for p in procs]
    assert all(p.returncode == 0 for p in procs), errors
    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name(tracking.EXPERIMENT)
    runs = client.search_runs([exp.experiment_id], max_results=100)
    parents = [r for r in runs if "mlflow.parentRunId" not in r.data.tags]
    children = [r for r in runs if "mlflow.parentRunId" in r.data.tags]
    assert len(parents) == 1 and parents[0].data.tags[tracking.PIPELINE_TAG] == "pipeline-under-test"
    assert sorted(r.data.tags["road"] for r in children) == [str(i) for i in range(6)]
    for r in children:
        assert r.data.tags["mlflow.parentRunId"] == parents[0].info.run_id
        assert r.data.metrics["value"] == float(r.data.tags["road"])
        assert r.data.params["i"] == r.data.tags["road"]
        assert {"git_commit", "params_hash", "stage", "preset"} <= set(r.data.tags)
        hist = client.get_metric_history(r.info.run_id, "curve")
        assert [m.value for m in sorted(hist, key=lambda m: m.step)] == [1.0, 2.0, 3.0]
    assert parents[0].data.params["ga.population"] == "12"  # the whole config on the parent


def test_failed_stage_logs_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    from roadsense import config

    cfg = config.load(["preset=tiny"])
    try:
        with tracking.stage_run("boom", cfg) as run:
            run.log_metrics({"x": 1})
            raise RuntimeError("stage failed")
    except RuntimeError:
        pass
    assert not (tmp_path / "mlflow.db").exists()
