"""Which snakemake runs go into dvc.lock (the recording itself is tested end to end in tests/e2e/test_dvc_state.py)."""

from roadsense import config, dvc_state


def test_a_run_on_params_yaml_as_is_is_recorded_one_with_other_values_is_not():
    assert dvc_state.skip_reason(config.load()) is None
    assert dvc_state.skip_reason(config.load(["preset=default"])) is None  # the value params.yaml holds
    assert "--config values that params.yaml does not hold" in dvc_state.skip_reason(config.load(["preset=tiny"]))
    assert "--config values" in dvc_state.skip_reason(config.load(["ga.population=50"]))


def test_snakemake_jobs_map_to_dvc_stage_names():
    jobs = [("ga", {"road": "gravel"}), ("all", {}), ("damper", {}), ("ga", {"road": "gravel"})]
    assert dvc_state.dvc_names(jobs) == ["damper", "ga@gravel"]
