"""Snakefile and dvc.yaml describe one DAG: both come from the registry, and the real tools agree."""

import re

from roadsense import dag
from tests.conftest import REPO, run


def test_dvc_yaml_is_current():
    assert dag.write_dvc_yaml(check=True) == 0, "run `roadsense dvc-yaml`"


def test_snakemake_lint_is_clean():
    proc = run(["snakemake", "--lint"], REPO)
    assert "Congratulations, your workflow is in a good condition!" in proc.stdout + proc.stderr


def snakemake_jobs():
    out = run(["snakemake", "-n", "-p", "--cores", "2", "--forceall", "--config", "preset=tiny"], REPO).stdout  # 2 cores: the declared threads
    jobs = {}
    for block in re.split(r"\n(?=rule \w+:)", out):
        m = re.match(r"rule (\w+):", block)
        if not m or m.group(1) == "all":
            continue
        field = lambda k: [s.strip() for s in re.search(rf"^\s+{k}: (.*)$", block, re.M).group(1).split(",")]
        road = re.search(r"wildcards: road=(\w+)", block)
        name = f"{m.group(1)}@{road.group(1)}" if road else m.group(1)
        cmd = re.search(r"Shell command: (.*)$", block, re.M).group(1)
        cmd = re.sub(r" preset=\S+| > \S+ 2>&1$", "", cmd)
        # the params file is Snakemake's stand-in for DVC's params (dag.refresh_params); the active preset
        # is tiny here and default (params.yaml) for DVC
        inputs = {p.replace("conf/preset/tiny.yaml", "conf/preset/default.yaml") for p in field("input")
                  if not p.startswith("results/params/")}
        jobs[name] = (cmd, inputs, set(field("output")))
    return jobs


def dvc_stages():
    from dvc.dependency.param import ParamsDependency
    from dvc.repo import Repo

    stages = {}
    with Repo(str(REPO)) as repo:
        for st in repo.index.stages:
            deps = {str(d.def_path) for d in st.deps if not isinstance(d, ParamsDependency)}
            outs = {str(o.def_path) for o in st.outs}
            stages[st.name] = (st.cmd, deps, outs)
    return stages


def test_snakemake_and_dvc_have_the_same_stages_commands_deps_and_outs():
    smk, dvc = snakemake_jobs(), dvc_stages()
    assert sorted(smk) == sorted(dvc)
    for name in smk:
        assert smk[name] == dvc[name], name


def test_predict_stage_only_when_predict_images_is_set(tmp_path):
    from roadsense import config, paths
    from roadsense.testing import write_photo_folder

    off = dag.dvc_yaml(config.load(["preset=tiny"]))["stages"]
    assert "predict" not in off and paths.PREDICT_METRICS not in off["reproduction"]["deps"]
    photos = write_photo_folder(tmp_path / "new", per_class=1)
    on = dag.dvc_yaml(config.load(["preset=tiny", f"predict.images={photos}"]))["stages"]
    assert str(photos) in on["predict"]["deps"] and paths.PREDICT_METRICS in on["predict"]["metrics"]
    assert paths.PREDICT_METRICS in on["reproduction"]["deps"] and "predict" in on["reproduction"]["params"]


def test_a_measured_road_csv_is_a_dep_of_that_road_only(tmp_path):
    from roadsense import config

    csv = tmp_path / "g.csv"
    csv.write_text("distance_m,elevation_m\n0,0\n100,0\n")
    road = dag.dvc_yaml(config.load(["roads.gravel.source=csv", f"roads.gravel.csv={csv}"]))["stages"]["road"]
    assert road["foreach"]["gravel"] == {"profile": str(csv)}
    # a synthesised road's item names its generator, already one of its deps
    assert road["foreach"]["asphalt"]["profile"] == "src/roadsense/roads/iso8608.py" in road["do"]["deps"]
    assert "${item.profile}" in road["do"]["deps"] and road["do"]["cmd"] == "ROADSENSE_THREADS=1 roadsense road --road ${key}"
    view = dag.SnakemakeView(config.load(["roads.gravel.source=csv", f"roads.gravel.csv={csv}"]), [])
    inputs = view.inputs("road")
    assert str(csv) in inputs(type("W", (), {"road": "gravel"})) and str(csv) not in inputs(type("W", (), {"road": "cement"}))


def test_an_override_the_shell_must_quote_still_reaches_its_stages():
    """A bracketed override is shell-quoted; it must still be matched to the stages whose keys it touches
    (it once was not: the rules reran, but their commands ran without it)."""
    from roadsense import config

    ov = ["preset=tiny", "data.source=[synthetic]", "roads.gravel.weights=[0.4,0.6]"]
    view = dag.SnakemakeView(config.load(ov), ov)
    assert view.stage_overrides("images") == "preset=tiny 'data.source=[synthetic]'"
    ga = view.stage_overrides("ga")
    assert ga(type("W", (), {"road": "gravel"})) == "preset=tiny 'roads.gravel.weights=[0.4,0.6]'"
    assert ga(type("W", (), {"road": "cement"})) == "preset=tiny"
