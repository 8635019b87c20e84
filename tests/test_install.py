"""The environment the tests run in is requirements.lock, version for version (make's install: uv on the lock)."""

from pathlib import Path

import pytest

from roadsense import lockfile

LOCK = Path(__file__).resolve().parents[1] / "requirements.lock"


def test_installed_versions_equal_the_lock():
    assert lockfile.mismatches(LOCK) == []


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
