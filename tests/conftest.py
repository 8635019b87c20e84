import shutil
from pathlib import Path

import pytest

from roadsense import testing
from roadsense.testing import BIN, REPO, run  # noqa: F401  (the tests import them from here)

# The tests' own params file: params.yaml as the tests expect it. Every test reads it (as the root's params.yaml,
# and in each project copy), so editing the project's params.yaml changes no test's outcome.
PARAMS = Path(__file__).with_name("params.yaml")
# The order pytest-xdist hands modules out in (`--dist loadscope --no-loadscope-reorder`, make test): the two tiny-DAG
# modules first, one per worker (the DVC one, its stages one after another, is the longest); then a short module, as
# xdist gives a worker one more module while it holds 2 tests or fewer, which the DVC module does under make test;
# then the longest of the rest, longest first (the full tier's own DAGs, then unit-test modules), which the Snakemake
# worker takes when its DAG is done; the rest as collected. In xdist's default order (modules with more tests first)
# the DAGs started last.
FIRST = ("tests/e2e/test_dvc_pipeline.py", "tests/e2e/test_pipeline.py", "tests/control/test_route.py",
         "tests/e2e/test_dvc_experiments.py", "tests/e2e/test_own_data.py", "tests/e2e/test_mlflow_server.py",
         "tests/e2e/test_dvc_state.py", "tests/test_tracking.py", "tests/vision/test_images_stage.py",
         "tests/test_stage_errors.py", "tests/test_interrupts.py", "tests/test_dag.py")


def pytest_collection_modifyitems(config, items):
    rank = {module: i for i, module in enumerate(FIRST)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::")[0], len(FIRST)))   # stable: the rest as collected


def copy_project(dest: Path) -> Path:
    """A clean copy with the tests' params.yaml, starting with the checkout's compiled numba kernels."""
    project = testing.copy_project(dest, params=PARAMS)
    testing.copy_kernel_cache(REPO, project)
    return project


@pytest.fixture(scope="session")
def test_root(tmp_path_factory) -> Path:
    """The project as the unit tests see it: the checkout's files (linked, .git aside) with the tests' params.yaml."""
    root = tmp_path_factory.mktemp("root")
    for entry in REPO.iterdir():
        if entry.name not in ("params.yaml", ".git"):
            (root / entry.name).symlink_to(entry)
    (root / "params.yaml").write_text(PARAMS.read_text())
    return root


@pytest.fixture(scope="session")
def _empty_store(tmp_path_factory) -> Path:
    """An MLflow store with its schema made, once: a new store migrates its schema on first use, which would
    add seconds to every test that runs a stage (tests/test_tracking.py makes its new stores itself)."""
    from mlflow.tracking import MlflowClient

    path = tmp_path_factory.mktemp("mlflow-empty") / "mlflow.db"
    MlflowClient(tracking_uri=f"sqlite:///{path}").search_experiments()
    return path


@pytest.fixture(autouse=True)
def _isolated_tracking(tmp_path_factory, monkeypatch, test_root, _empty_store):
    """Tests never write to the project's mlflow.db (each has a store of its own); stages resolve paths from the
    test root."""
    store = tmp_path_factory.mktemp("mlflow") / "mlflow.db"
    shutil.copy2(_empty_store, store)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{store}")
    monkeypatch.setenv("ROADSENSE_ROOT", str(test_root))
    monkeypatch.delenv("ROADSENSE_PIPELINE_RUN", raising=False)
    monkeypatch.delenv("ROADSENSE_PIPELINE_START_MS", raising=False)
    monkeypatch.delenv("ROADSENSE_PIPELINE_CONFIG", raising=False)
