"""Which snakemake runs go into dvc.lock (the recording itself is tested end to end in tests/e2e/test_dvc_state.py)."""

from roadsense import config, dvc_state


def test_a_run_on_params_yaml_as_is_is_recorded_one_with_other_values_is_not():
    assert dvc_state.skip_reason(config.load()) is None
    assert dvc_state.skip_reason(config.load(["preset=default"])) is None  # the value params.yaml holds
    assert "--config values that params.yaml does not hold" in dvc_state.skip_reason(config.load(["preset=tiny"]))
    assert "--config values" in dvc_state.skip_reason(config.load(["ga.population=50"]))
    # -j1 runs the parallel stages on 1 thread, while params.yaml says stage_threads = 2
    assert "parallel stages ran on 1 thread(s), not on stage_threads = 2" in dvc_state.skip_reason(config.load(), 1)
    assert dvc_state.skip_reason(config.load(), 2) is None


def test_a_failing_record_is_a_warning_not_a_failure(monkeypatch, capsys):
    """onsuccess runs after every job succeeded: a DVC fault (no dvc binary, a broken config) must not fail it."""
    def broken(*_):
        raise FileNotFoundError("dvc: not found")

    monkeypatch.setattr(dvc_state, "_record", broken)
    assert dvc_state.record(config.load(), [("damper", {})], 2) is False
    assert "warning: dvc.lock not updated (dvc: not found)" in capsys.readouterr().err


def test_snakemake_jobs_map_to_dvc_stage_names():
    jobs = [("ga", {"road": "gravel"}), ("all", {}), ("damper", {}), ("ga", {"road": "gravel"})]
    assert dvc_state.dvc_names(jobs) == ["damper", "ga@gravel"]


def test_the_threads_granted_are_the_fewest_any_parallel_job_got():
    from types import SimpleNamespace as NS

    jobs = [NS(rule=NS(name="ga"), threads=1), NS(rule=NS(name="classifier"), threads=2),
            NS(rule=NS(name="ablation"), threads=1), NS(rule=NS(name="all"), threads=1)]
    assert dvc_state.granted_threads(jobs) == 1           # `snakemake -j1`, or an ablation capped at 1
    assert dvc_state.granted_threads(jobs[:2]) == 2
    assert dvc_state.granted_threads(jobs[:1]) is None    # no parallel stage in the run


def test_commit_records_only_the_named_stages_in_one_write(tmp_path, monkeypatch):
    """dvc_state.commit (what onsuccess runs) against a real two-stage DVC project: the named stage's outputs
    go into dvc.lock and the cache, the other stays unrecorded, an unknown name is refused with its name."""
    import subprocess

    import pytest
    import yaml

    def dvc(*args):
        return subprocess.run(["dvc", *args], cwd=tmp_path, capture_output=True, text=True, check=True).stdout

    subprocess.run(["git", "init", "-q"], cwd=tmp_path, check=True)
    dvc("init", "-q")
    (tmp_path / "params.yaml").write_text("n: 3\n")
    (tmp_path / "dvc.yaml").write_text(yaml.safe_dump({"stages": {
        "a": {"cmd": "echo a > a.txt", "params": ["n"], "outs": ["a.txt"]},
        "b": {"cmd": "cp a.txt b.txt", "deps": ["a.txt"], "outs": ["b.txt"]}}}))
    (tmp_path / "a.txt").write_text("a\n")
    (tmp_path / "b.txt").write_text("a\n")
    monkeypatch.setattr(dvc_state, "repo_root", lambda: tmp_path)
    monkeypatch.chdir(tmp_path)  # as record() runs it
    dvc_state.commit(["a"])
    lock = yaml.safe_load((tmp_path / "dvc.lock").read_text())["stages"]
    assert list(lock) == ["a"] and lock["a"]["params"] == {"params.yaml": {"n": 3}}
    assert lock["a"]["outs"][0]["md5"] == "60b725f10c9c85c70d97880dfe8191b3"  # md5 of "a\n"
    status = dvc("status")
    assert "a:" not in status.split("b:")[0] and "b:" in status  # a up to date, b never recorded
    with pytest.raises(SystemExit, match="no stage"):
        dvc_state.commit(["c"])
