"""The environment the tests run in is requirements.lock, version for version (make's install: uv on the lock)."""

from pathlib import Path

import pytest

from roadsense import lockfile

LOCK = Path(__file__).resolve().parents[1] / "requirements.lock"


def test_installed_versions_equal_the_lock():
    assert lockfile.mismatches(LOCK) == []


def test_the_installed_packages_carry_their_bytecode():
    """install.sh compiles site-packages: a start that finds no .pyc compiles its imports from source every time
    where PYTHONDONTWRITEBYTECODE is set (a stage took seconds longer)."""
    import importlib.util

    import mlflow
    import pandas
    import torch

    missing = [m.__name__ for m in (pandas, torch, mlflow) if not Path(importlib.util.cache_from_source(m.__file__)).exists()]
    assert missing == []


def test_a_version_off_the_lock_or_missing_is_named(tmp_path):
    lock = tmp_path / "requirements.lock"
    lock.write_text("numpy==0.0.1\nTorch==2.13.0  # the CPU build's +cpu label matches\nno_such_pkg==1.0\n")
    have = {"numpy": "2.4.6", "torch": "2.13.0+cpu"}
    assert lockfile.mismatches(lock, have) == ["numpy: lock 0.0.1, installed 2.4.6",
                                              "no-such-pkg: lock 1.0, installed missing"]


def test_a_line_that_is_not_a_pin_is_refused(tmp_path):
    lock = tmp_path / "requirements.lock"
    lock.write_text("numpy>=2\n")
    with pytest.raises(ValueError, match=r"requirements.lock:1: expected 'name==version'"):
        lockfile.pins(lock)
