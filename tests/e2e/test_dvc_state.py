"""Snakemake and DVC share one state (tiny preset, real binaries, one temp copy).

The session's Snakemake run (`make reproduce`, params.yaml with `preset: tiny`) is cloned; the tests then
run in file order, each on the state the one before left: DVC takes Snakemake's outputs as current and the
other way round, only the active preset is a dependency, a param edit reruns only what reads it under either
tool, every stage runs on its threads (1 on tiny; 2 for a parallel one at `stage_threads: 2`), and the
session's own `dvc repro` (another fresh copy) gives the same metrics.
"""

import json
import os
import re

import pytest

from roadsense import config, dag
from tests.conftest import run
from tests.e2e.conftest import LONG, clone, expected_targets, job_counts, ran_stages

pytestmark = pytest.mark.full   # the full tier (make test-all)

TINY = config.load(["preset=tiny"])
STAGES = dag.active_stages(TINY)
N_STAGES = sum(4 if s.per_road else 1 for s in STAGES.values())
N_RECORDED = N_STAGES + 1   # and DVC's config stage (dag.config_stage)
METRICS = [m for s in STAGES.values() for m in s.metrics]
# wall-clock seconds, and the ablation sentence that quotes them, differ from run to run on any tool
WALL_CLOCK = {"train_s", "autoencoder_s", "verdict"}
# what reads roads.gravel.weights (simulate@gravel reruns under DVC only if the GA's current moved)
GRAVEL = {"ga@gravel", "simulate@gravel", "suspension_report", "control", "baselines@gravel", "baselines_report",
          "assumptions", "verdict", "verdict_route", "response_data", "response", "fusion", "reproduction"}
UP_TO_DATE = "Data and pipelines are up to date."
NOTHING = "Nothing to be done"


def comparable(obj):
    if isinstance(obj, dict):
        return {k: comparable(v) for k, v in obj.items() if k not in WALL_CLOCK}
    return obj


def metrics(project) -> dict:
    return {m: comparable(json.loads((project / m).read_text())) for m in METRICS}


THREADS = re.compile(r"^threads: (.*)$", re.M)


def thread_counts(text: str) -> set[int]:
    """The pool sizes a stage reported (cli.py prints threads.report() last)."""
    lines = THREADS.findall(text)
    assert len(lines) == 1, text[-2000:]
    return {int(part.rsplit(" ", 1)[1]) for part in lines[0].split(", ")}


def dry_run(project, env) -> str:
    proc = run(["snakemake", "-n"], project, env=env)
    return proc.stdout + proc.stderr


def set_gravel_weights(project, weights: str) -> None:
    params = project / "params.yaml"
    text = re.sub(r"(gravel: .*?weights: )\[[^\]]*\]", rf"\g<1>{weights}", params.read_text(), count=1, flags=re.S)
    params.write_text(text)


@pytest.fixture(scope="module")
def shared(smk_tiny, tmp_path_factory):
    project, env = clone(smk_tiny[0], tmp_path_factory.mktemp("state") / "project")
    logs = {name: (project / "results/logs" / (name.replace("@", "/") + ".log")).read_text()
            for name in dvc_names()}
    return project, env, metrics(project), logs, smk_tiny[1]


def dvc_names() -> list[str]:
    roads = ["asphalt", "cement", "gravel", "pebble"]
    return [f"{n}@{r}" if s.per_road else n for n, s in STAGES.items() for r in (roads if s.per_road else [None])]


def declared(name: str) -> int:
    return STAGES[name.split("@")[0]].thread_count(TINY)


def test_snakemake_pins_every_stage_to_its_declared_threads(shared):
    _, _, _, logs, _ = shared
    assert len(logs) == N_STAGES
    wrong = {name: thread_counts(log) for name, log in logs.items() if thread_counts(log) != {declared(name)}}
    assert not wrong  # e.g. the GA's numba kernel took both cores while its rule declares 1


def test_after_snakemake_dvc_is_up_to_date_and_push_pull_restores_every_output(shared, tmp_path):
    project, env, _, _, smk_err = shared
    assert f"{N_RECORDED} stages recorded in dvc.lock" in smk_err
    assert UP_TO_DATE in run(["dvc", "status"], project, env=env).stdout
    assert ran_stages(run(["dvc", "repro", "--dry"], project, env=env).stdout) == set()
    remote = tmp_path / "remote"
    run(["dvc", "remote", "modify", "--local", "local", "url", str(remote)], project)
    pushed = run(["dvc", "push"], project, env=env).stdout
    assert re.search(r"\d+ files? pushed", pushed), pushed
    run(["git", "add", "dvc.lock"], project)
    run(["git", "-c", "user.email=t@t", "-c", "user.name=t", "commit", "-qm", "results"], project)
    clone = tmp_path / "clone"
    run(["git", "clone", "-q", str(project), str(clone)], tmp_path)
    run(["dvc", "remote", "modify", "--local", "local", "url", str(remote)], clone)
    run(["dvc", "pull"], clone, env=env)
    files = [p.relative_to(project) for t in expected_targets(project)
             for p in ([project / t] if (project / t).is_file() else sorted((project / t).rglob("*")))
             if p.is_file()]
    assert len(files) > N_STAGES
    differ = [str(f) for f in files if not (clone / f).is_file() or (clone / f).read_bytes() != (project / f).read_bytes()]
    assert not differ
    assert UP_TO_DATE in run(["dvc", "status"], clone, env=env).stdout
    # checkout times are not run times: --touch makes Snakemake take the pulled files as they are (README)
    run(["snakemake", "--touch", "-j1"], clone, env=env)
    assert NOTHING in dry_run(clone, env)


def test_a_preset_is_read_through_the_values_it_sets(shared):
    """Another preset is never read; the active one through the values it sets: a comment added to it reruns
    nothing under Snakemake and only DVC's config stage, whose composed config comes out the same. (A changed
    value reruns the stages that read it: tests/e2e/test_dvc_experiments.py.)"""
    project, env, _, _, _ = shared
    for name in ("paper", "default", "tiny"):
        preset = project / "conf/preset" / f"{name}.yaml"
        text, st = preset.read_text(), preset.stat()
        preset.write_text(text + "# edited\n")
        try:
            status = run(["dvc", "status"], project, env=env).stdout
            assert NOTHING in dry_run(project, env), name
            if name == "tiny":
                assert re.findall(r"^(\S+):$", status, re.M) == ["config"], status
            else:
                assert UP_TO_DATE in status, name
        finally:
            preset.write_text(text)
            os.utime(preset, ns=(st.st_atime_ns, st.st_mtime_ns))


def test_snakemake_then_a_param_edit_then_dvc_repro_runs_only_what_reads_it(shared):
    project, env, _, _, _ = shared
    set_gravel_weights(project, "[0.4, 0.6]")
    ran = ran_stages(run(["dvc", "repro"], project, env=env, timeout=LONG).stdout)
    assert GRAVEL - {"simulate@gravel"} <= ran <= GRAVEL
    # what DVC just made is current for Snakemake too
    assert NOTHING in dry_run(project, env)


def test_dvc_repro_then_a_param_edit_then_snakemake_runs_only_what_reads_it(shared):
    project, env, _, _, _ = shared
    set_gravel_weights(project, "[0.5, 0.5]")
    dry = dry_run(project, env)
    assert job_counts(dry) == {"ga": 1, "simulate": 1, "suspension_report": 1, "control": 1, "baselines": 1,
                               "baselines_report": 1, "assumptions": 1, "verdict": 1, "verdict_route": 1,
                               "response_data": 1, "response": 1, "fusion": 1, "reproduction": 1, "all": 1}
    assert "wildcards: road=gravel" in dry and "road=asphalt" not in dry
    smk = run(["snakemake", "-j2"], project, env=env, timeout=LONG)
    assert f"{N_RECORDED} stages recorded in dvc.lock" in smk.stderr
    assert UP_TO_DATE in run(["dvc", "status"], project, env=env).stdout


def test_dvc_repro_gives_snakemakes_metrics_on_the_declared_threads_and_snakemake_takes_its_outputs(shared, dvc_tiny,
                                                                                                     tmp_path):
    _, _, smk_metrics, _, _ = shared
    src, out = dvc_tiny   # `dvc repro` from another fresh copy, same params
    assert len(ran_stages(out)) == N_STAGES
    assert metrics(src) == smk_metrics
    per_stage = dict(re.findall(r"Running stage '([^']+)':\n(.*?)(?=\nRunning stage '|\Z)", out, re.S))
    assert "results/config.yaml: the composed config (preset tiny)" in per_stage.pop("config")   # DVC's own first stage
    wrong = {name: thread_counts(text) for name, text in per_stage.items() if thread_counts(text) != {declared(name)}}
    assert len(per_stage) == N_STAGES and not wrong
    project, env = clone(src, tmp_path / "project")   # Snakemake, never run there, takes DVC's outputs as they are
    assert NOTHING in dry_run(project, env)


def test_a_parallel_stage_runs_on_stage_threads_under_both_tools(shared):
    """The tiny preset runs every stage on 1 thread; at `stage_threads: 2` a parallel stage gets 2 under
    Snakemake (the threads it grants) and under `dvc repro`, whose command leaves the count to the config.
    Last in the module: it changes the shared project."""
    project, env, _, _, _ = shared
    assert STAGES["decode"].parallel and TINY.stage_threads == 1
    run(["snakemake", "-j2", "decode", "--forcerun", "decode", "--config", "preset=tiny",
         'overrides=["stage_threads=2"]'], project, env=env, timeout=LONG)
    assert thread_counts((project / "results/logs/decode.log").read_text()) == {2}
    preset = project / "conf/preset/tiny.yaml"
    preset.write_text(preset.read_text().replace("stage_threads: 1", "stage_threads: 2", 1))
    # DVC's config stage recomposes results/config.yaml (decode's params file) from the edited preset first
    out = run(["dvc", "repro", "--single-item", "config", "decode"], project, env={**env, "ROADSENSE_THREADS": "1"},
              timeout=LONG).stdout   # an exported count must not override the config's
    assert ran_stages(out) == {"decode"} and thread_counts(out) == {2}
