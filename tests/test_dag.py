"""Snakefile and dvc.yaml describe one DAG: both come from the registry, and the real tools agree."""

import re

import pytest

from roadsense import dag, paths, smk_rules
from tests.conftest import REPO, run


def test_dvc_yaml_and_the_rules_file_are_current():
    from roadsense import smk_rules

    assert dag.write_dvc_yaml(check=True) == 0, "run `roadsense dvc-yaml`"
    assert smk_rules.write(check=True) == 0, "run `roadsense smk-rules`"


def test_the_rules_file_has_one_named_rule_per_stage_with_its_files_written_out():
    from roadsense import paths, smk_rules

    text = smk_rules.render()
    assert re.findall(r"^\s*rule (\w+):", text, re.M) == list(dag.STAGES)
    ga = text[text.index("rule ga:"):text.index("rule simulate:")]
    assert '"results/roads/{road}.csv",' in ga and '"results/suspension/ga/{road}.json",' in ga
    assert '"results/logs/ga/{road}.log",' in ga and '"results/benchmarks/ga/{road}.tsv",' in ga
    assert "roadsense ga --road {wildcards.road} {params.overrides} > {log} 2>&1" in ga and "threads: 1" in ga
    assert 'expand("results/roads/{road}.csv", road=R.roads)' in text[text.index("rule suspension_report:"):]
    assert "threads: R.threads(\"classifier\")" in text and 'if "predict" in R.active:' in text
    assert f'directory("{paths.ORIGINALS}")' in text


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
        # the thread count: Snakemake always names the one it grants, DVC only for 1-thread stages (checked below)
        cmd = re.sub(r"^ROADSENSE_THREADS=\d+ | preset=\S+| > \S+ 2>&1$", "", cmd)
        # the params file is Snakemake's stand-in for DVC's params (dag.refresh_params)
        inputs = {p for p in field("input") if not p.startswith("results/params/")}
        jobs[name] = (cmd, inputs, set(field("output")))
    return jobs


def dvc_stages():
    from dvc.dependency.param import ParamsDependency
    from dvc.repo import Repo

    stages = {}
    with Repo(str(REPO)) as repo:
        for st in repo.index.stages:
            deps = set()
            for d in st.deps:   # DVC takes a package folder whole; Snakemake its .py files
                if isinstance(d, ParamsDependency):
                    continue
                path = str(d.def_path)
                folder = REPO / path
                deps |= ({str(p.relative_to(REPO)) for p in folder.rglob("*.py")} if folder.is_dir() and
                         path.startswith("src/") else {path})
            outs = {str(o.def_path) for o in st.outs}
            stages[st.name] = (re.sub(r"^ROADSENSE_THREADS=1? ", "", st.cmd), deps, outs)
    return stages


def test_snakemake_and_dvc_have_the_same_stages_commands_deps_and_outs():
    smk, dvc = snakemake_jobs(), dvc_stages()
    # DVC's config stage composes its params file (Snakemake's stages each write theirs): it reads the conf files
    # and params.yaml, which no other stage names, and every other stage reads its values
    cmd, deps, outs = dvc.pop("config")
    assert cmd == f"roadsense config --out {paths.CONFIG}" and outs == {paths.CONFIG}
    assert {"conf/roadsense.yaml", "src/roadsense/config.py"} <= deps and any(d.startswith("conf/preset/") for d in deps)
    assert sorted(smk) == sorted(dvc)
    for name in smk:
        assert smk[name] == dvc[name], name
        assert not {d for d in smk[name][1] if d.startswith("conf/")}, name


def test_predict_stage_only_when_predict_images_is_set(tmp_path):
    from roadsense import config, paths
    from roadsense.testing import write_photo_folder

    off = dag.dvc_yaml(config.load(["preset=tiny"]))["stages"]
    assert "predict" not in off and paths.PREDICT_METRICS not in off["reproduction"]["deps"]
    photos = write_photo_folder(tmp_path / "new", per_class=1)
    on = dag.dvc_yaml(config.load(["preset=tiny", f"predict.images={photos}"]))["stages"]
    assert str(photos) in on["predict"]["deps"] and paths.PREDICT_METRICS in on["predict"]["metrics"]
    assert paths.ORIGINALS in on["predict"]["deps"]                  # --adapt stats fits on the training originals
    assert paths.PREDICT_METRICS in on["reproduction"]["deps"]
    assert [k for k in on["reproduction"]["params"][0][paths.CONFIG] if k.split(".")[0] == "predict"]
    labelled = write_photo_folder(tmp_path / "labelled", per_class=2, seed=7)
    over = ["preset=tiny", f"predict.images={photos}", f"predict.labelled={labelled}"]
    assert str(labelled) in dag.dvc_yaml(config.load(over))["stages"]["predict"]["deps"]
    assert dag.photo_folders(config.load(over)) == [str(photos), str(labelled)]   # each gets a manifest (Snakefile)


def test_a_measured_road_csv_is_a_dep_of_that_road_only(tmp_path):
    from roadsense import config

    csv = tmp_path / "g.csv"
    csv.write_text("distance_m,elevation_m\n0,0\n100,0\n")
    road = dag.dvc_yaml(config.load(["roads.gravel.source=csv", f"roads.gravel.csv={csv}"]))["stages"]["road"]
    assert road["foreach"]["gravel"] == {"profile": str(csv)}
    # a synthesised road's item names its generator, already one of its deps
    assert road["foreach"]["asphalt"]["profile"] == "src/roadsense/roads" in road["do"]["deps"]
    assert "${item.profile}" in road["do"]["deps"] and road["do"]["cmd"] == "ROADSENSE_THREADS=1 roadsense road --road ${key}"
    view = dag.SnakemakeView(config.load(["roads.gravel.source=csv", f"roads.gravel.csv={csv}"]), [])
    inputs = view.extras("road")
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


USE = "use --config preset=NAME and/or --config 'overrides=[\"ga.population=50\"]'"


@pytest.mark.parametrize("args, expect", [
    (["--config", "ga=5"], f"roadsense: --config ga: not a --config key (it would be ignored); {USE}"),
    (["--config", "preset=tiny", "foo=1"], "roadsense: --config foo: not a --config key"),
    (["--configfile", "CONFIGFILE"], "roadsense: --configfile CONFIGFILE: not supported (params come from params.yaml"),
    (["--config", "overrides=ga.population=5"], "roadsense: --config overrides='ga.population=5': expected a list"),
    (["--config", "preset=huge"], "roadsense: params.yaml: preset = 'huge': no conf/preset/huge.yaml"),
])
def test_snakemake_refuses_what_it_would_ignore_in_one_line(tmp_path, args, expect):
    configfile = tmp_path / "x.yaml"
    configfile.write_text("ga:\n  population: 3\n")
    args = [str(configfile) if a == "CONFIGFILE" else a for a in args]
    proc = run(["snakemake", "-n", *args], REPO, check=False)
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(expect.replace("CONFIGFILE", str(configfile))), proc.stderr


def test_config_schema_is_current_and_matches_the_model():
    import jsonschema
    import yaml

    from roadsense import config

    assert config.write_schema(check=True) == 0, "run `roadsense config-schema`"
    schema = yaml.safe_load((REPO / config.SCHEMA_PATH).read_text())
    validator = jsonschema.Draft202012Validator(schema)   # the validator snakemake.utils.validate uses
    params = yaml.safe_load(config.params_path().read_text())
    validator.validate({**params, "overrides": ["ga.population=50"]})
    for preset in ("tiny", "paper"):
        validator.validate(config.load([f"preset={preset}"]).model_dump(mode="json"))
    bad = [{**params, "ga": {**params["ga"], "population": "many"}}, {**params, "gaa": {}},
           {**params, "ga": {**params["ga"], "popsize": 3}}, {**params, "overrides": "ga.population=5"}]
    for data in bad:
        assert not validator.is_valid(data), data


def test_every_report_figure_and_table_has_a_caption():
    from roadsense import paths, smk_rules

    flagged = re.findall(r'report\("([^"]+)", caption="([^"]+)", category="([^"]+)", labels=\{"(?:figure|table)": "[^"]+"\}\)',
                         smk_rules.render())
    assert {p for p, _, _ in flagged} == {*paths.FIGURES, paths.FIG_PREDICT_CONFUSION, *dag.REPORT_TABLES}
    for path, caption, category in flagged:
        text = (REPO / "workflow/rules" / caption).resolve().read_text()   # captions are relative to the rules file
        assert "Params:" in text and "snakemake.params.overrides" in text, path


def test_parallel_stages_run_on_stage_threads_and_depend_on_it():
    """A parallel stage runs on the config's `stage_threads` (a preset may set it: tiny 1),
    reruns when it changes (it changes the rounding), and its DVC command leaves the count to the config."""
    from roadsense import config

    default, tiny = config.load([]), config.load(["preset=tiny"])
    stages = dag.active_stages(default)
    parallel = {n for n, s in stages.items() if s.parallel}
    assert {"autoencoder", "classifier", "evaluate", "ablation"} <= parallel and not {"ga", "assumptions"} & parallel
    assert {stages[n].thread_count(default) for n in parallel} == {2} and {stages[n].thread_count(tiny) for n in parallel} == {1}
    assert stages["ga"].thread_count(config.load(["stage_threads=8"])) == 1
    dvc = dag.dvc_yaml(default)["stages"]
    for name, s in stages.items():
        body = dvc[name]["do"] if s.per_road else dvc[name]
        assert ("stage_threads" in body["params"][0][paths.CONFIG]) == (name in parallel), name
        # a parallel stage's count comes from the config: empty, so an exported ROADSENSE_THREADS cannot override it
        assert body["cmd"].startswith("ROADSENSE_THREADS= " if name in parallel else "ROADSENSE_THREADS=1 "), name


def test_dvc_param_keys_are_prefix_free_and_cover_what_each_stage_reads():
    """DVC merges every stage's keys of results/config.yaml into one dict, appending a list named at two levels
    (`roads` and `roads.gravel.weights`): no key may be a prefix of another, and each stage still reads all it did."""
    from roadsense import config

    cfg = config.load(["preset=tiny"])
    keys = dag.dvc_param_keys(cfg)
    concrete = {k.replace("{road}", r) for ks in keys.values() for k in ks for r in cfg.roads}
    assert not [(a, b) for a in concrete for b in concrete if b.startswith(a + ".")]
    for name, stage in dag.active_stages(cfg).items():
        for key in stage.params:
            assert [k for k in keys[name] if k == key or k.startswith(key + ".")], (name, key)
    assert "roads" in dag.STAGES["assumptions"].params and "roads" not in keys["assumptions"]   # split: ga reads one road's


def test_priorities_put_the_longest_chain_first():
    """Each stage's priority is its longest chain of job walls to the end: the vision chain outranks the side
    branches that are ready as early (so -j2 starts the critical path first), the 2-thread verdict outranks the
    1-thread jobs ready beside it (two of them together), and every stage outranks the stages that read its
    outputs."""
    levels = dag.priorities()
    assert levels["augment"] > levels["autoencoder"] > levels["decode"] > levels["classifier"] > levels["ablation"]
    assert min(levels[s] for s in ("augment", "autoencoder")) > max(levels[s] for s in ("assumptions", "verdict",
                                                                                          "response", "camera"))
    for a in dag.STAGES.values():
        for b in dag.STAGES.values():
            if set(b.deps) & {*a.outs, *a.metrics}:
                assert levels[a.name] >= levels[b.name] + dag.WALL_S.get(a.name, dag.WALL_S_DEFAULT), (a.name, b.name)
    assert 2 * levels["verdict"] > levels["camera"] + levels["response_data"]
    assert set(dag.WALL_S) <= set(dag.STAGES)
    rules = smk_rules.render()
    assert f'    priority: {levels["augment"]} * R.threads("augment")' in rules.split("rule augment:")[1].split("rule ")[0]
    assert f"    priority: {levels['road']}\n" in rules.split("rule road:")[1].split("rule ")[0]   # 1 thread: its level
