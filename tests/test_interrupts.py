"""A stage stopped mid-write: SIGTERM unwinds like Ctrl-C, kill -9 leaves nothing that looks complete, and
the temps a killed run left are removed when the stage starts again. (Under snakemake: tests/e2e.)"""

import os
import re
import signal
import subprocess
import time

import pytest

from roadsense import paths
from roadsense.io import atomic_path, remove_stale_temps
from roadsense.testing import project_env
from tests.conftest import copy_project, run

# big enough that writing the training shards takes seconds at 32 px, so the stage is stopped mid-write
SLOW_AUGMENT = ["roadsense", "augment", "preset=tiny", "augment.train_per_class=20000", "augment.shard_size=256"]


@pytest.mark.parametrize("name", ["a.csv", "a[1].csv"])
def test_remove_stale_temps_takes_only_the_targets_own(tmp_path, name):
    target = tmp_path / name
    own = [tmp_path / f".{name}.tmp-x1.csv", tmp_path / f".{name}.tmp-x2.old"]
    others = [tmp_path / f".{name}.gz.tmp-x3.gz", tmp_path / ".b.csv.tmp-x4.csv", tmp_path / f"{name}.tmp-x5",
              tmp_path / ".a1.csv.tmp-x6.csv", target]
    for p in own + others:
        p.write_text("x")
    (tmp_path / f".{name}.tmp-dir").mkdir()
    (tmp_path / f".{name}.tmp-dir" / "shard.npy").write_text("x")
    assert set(remove_stale_temps(target)) == {*own, tmp_path / f".{name}.tmp-dir"}
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in others)


def test_atomic_folder_replace_and_failure(tmp_path):
    out = tmp_path / "shards"
    with atomic_path(out) as tmp:
        tmp.mkdir()
        (tmp / "index.json").write_text("1")
    with pytest.raises(RuntimeError):
        with atomic_path(out) as tmp:
            tmp.mkdir()
            (tmp / "index.json").write_text("2")
            raise RuntimeError("stage failed")
    assert (out / "index.json").read_text() == "1" and os.listdir(tmp_path) == ["shards"]
    with atomic_path(out) as tmp:
        tmp.mkdir()
        (tmp / "index.json").write_text("3")
    assert (out / "index.json").read_text() == "3" and os.listdir(tmp_path) == ["shards"]


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    project = copy_project(tmp_path_factory.mktemp("proj"))
    run(["roadsense", "images", "preset=tiny"], project)
    return project


def _temps(project):
    return sorted((project / paths.AUG_TRAIN).parent.glob(".train.tmp-*"))


def _stop_mid_write(project, sig):
    """Start the slow augment, send `sig` once its training-shard temp folder exists; (rc, stderr)."""
    proc = subprocess.Popen(SLOW_AUGMENT, cwd=project, env=project_env(project), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    t0 = time.time()
    while not _temps(project):
        assert proc.poll() is None, proc.stderr.read()
        assert time.time() - t0 < 120, "augment never started writing"
        time.sleep(0.05)
    time.sleep(0.5)
    assert proc.poll() is None, "augment finished before it could be stopped: make SLOW_AUGMENT slower"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err


def _nothing_complete(project):
    return not any((project / p).exists() for p in (paths.AUG_TRAIN, paths.AUG_VAL, paths.FIG7_SAMPLES))


def test_sigterm_mid_write_removes_the_temps_like_ctrl_c(project):
    rc, err = _stop_mid_write(project, signal.SIGTERM)
    assert rc == 128 + signal.SIGTERM
    # ends a line (tqdm's progress bar, which writes no newline, may sit before it)
    assert re.search(r"roadsense augment: stopped by SIGTERM \(unfinished outputs removed\)$", err, re.M), err
    assert _nothing_complete(project) and not _temps(project)


def test_kill_9_mid_write_leaves_nothing_complete_and_the_next_start_removes_its_temps(project):
    rc, _ = _stop_mid_write(project, signal.SIGKILL)
    assert rc == -signal.SIGKILL
    stale = _temps(project)
    assert stale and _nothing_complete(project)   # the half-written shards only under a temp name
    out = run(["roadsense", "augment", "preset=tiny"], project).stdout
    assert f"removed {stale[0].relative_to(project)}: left by a killed run" in out
    assert not _temps(project) and (project / paths.AUG_TRAIN / "index.json").is_file()
