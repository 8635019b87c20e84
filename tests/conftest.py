import pytest

from roadsense.testing import BIN, REPO, copy_project, run  # noqa: F401  (the tests import them from here)


@pytest.fixture(autouse=True)
def _isolated_tracking(tmp_path_factory, monkeypatch):
    """Tests never write to the project's mlflow.db; stages resolve paths from the repo root."""
    store = tmp_path_factory.mktemp("mlflow") / "mlflow.db"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{store}")
    monkeypatch.setenv("ROADSENSE_ROOT", str(REPO))
    monkeypatch.delenv("ROADSENSE_PIPELINE_RUN", raising=False)
    monkeypatch.delenv("ROADSENSE_TRACKING_DEFER", raising=False)
