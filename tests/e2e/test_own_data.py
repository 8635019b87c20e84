"""A user's own photos and measured road profiles, through the real snakemake and dvc binaries on the tiny
preset: the DAG reruns exactly what a changed photo or CSV feeds, and nothing when nothing changed; the
README's "Your own photos and road profiles" section, step by step; `roadsense predict`."""

import json
import re
import shutil

import numpy as np
import pandas as pd
import pytest
import yaml

from roadsense.testing import crg_road_heights, write_crg_road, write_photo_folder
from tests.conftest import copy_project, run
from tests.e2e.conftest import job_counts, ran_stages

pytestmark = pytest.mark.full   # the full tier (make test-all)

PHOTOS = "data/photos/mine"
CRG = "data/roads/cement.crg"     # an ASAM OpenCRG road (roads.cement.source: crg)


def _smk(project, env, *args, overrides=()):
    return run(["snakemake", "-j2", *args, "--config", "preset=tiny", f"overrides={json.dumps(list(overrides))}"],
               project, env=env)


def _write_profile(path, seed=0, length_m=40.0):
    x = np.arange(0, length_m + 1, 0.05)
    z = 0.01 * np.sin(x) + 0.002 * np.random.default_rng(seed).standard_normal(len(x))
    path.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame({"distance_m": x, "elevation_m": z}).to_csv(path, index=False)


@pytest.fixture(scope="module")
def smk_photos(tmp_path_factory):
    project = copy_project(tmp_path_factory.mktemp("smk-photos"))
    write_photo_folder(project / PHOTOS, per_class=4)
    _write_profile(project / "data/roads/gravel.csv")
    write_crg_road(project / CRG)
    env = {"MLFLOW_TRACKING_URI": f"sqlite:///{project / 'mlflow.db'}"}
    overrides = [f"data.source={PHOTOS}", "roads.gravel.source=csv", "roads.gravel.csv=data/roads/gravel.csv",
                 "roads.cement.source=crg", f"roads.cement.crg={CRG}", "roads.cement.crg_lateral_m=0.5"]
    _smk(project, env, "augment", "suspension_report", overrides=overrides)
    return project, env, overrides


def _dry(project, env, overrides, target="augment"):
    out = run(["snakemake", "-n", target, "--config", "preset=tiny", f"overrides={json.dumps(overrides)}"],
              project, env=env)
    return job_counts(out.stdout)


def test_snakemake_photo_added_replaced_deleted_reruns_images_and_dependents(smk_photos):
    project, env, ov = smk_photos
    folder = project / PHOTOS
    assert _dry(project, env, ov) == {}                                     # nothing changed
    (folder / "gravel" / "0.png").touch()                                   # mtime only: still nothing
    assert _dry(project, env, ov) == {}
    shutil.copy(folder / "gravel" / "0.png", folder / "gravel" / "new.png")  # added
    assert _dry(project, env, ov) == {"images": 1, "augment": 1}
    _smk(project, env, "augment", overrides=ov)
    assert _dry(project, env, ov) == {}
    shutil.copy(folder / "asphalt" / "0.png", folder / "gravel" / "new.png")  # replaced, same name
    assert _dry(project, env, ov) == {"images": 1, "augment": 1}
    _smk(project, env, "augment", overrides=ov)
    (folder / "gravel" / "new.png").unlink()                                 # deleted
    assert _dry(project, env, ov) == {"images": 1, "augment": 1}
    _smk(project, env, "augment", overrides=ov)
    assert _dry(project, env, ov) == {}


def test_snakemake_road_csv_edit_reruns_that_road_only(smk_photos):
    project, env, ov = smk_photos
    assert _dry(project, env, ov, "suspension_report") == {}
    _write_profile(project / "data/roads/gravel.csv", seed=1)
    counts = _dry(project, env, ov, "suspension_report")
    assert counts == {"road": 1, "ga": 1, "simulate": 1, "suspension_report": 1}
    out = run(["snakemake", "-n", "suspension_report", "--config", "preset=tiny", f"overrides={json.dumps(ov)}"],
              project, env=env).stdout
    assert "road=gravel" in out and "road=asphalt" not in out


def test_snakemake_opencrg_edit_reruns_that_road_only(smk_photos):
    project, env, ov = smk_photos
    prof = np.loadtxt(project / "results/roads/cement.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(prof[:, 1], crg_road_heights(prof[:, 0], 0.5), atol=2e-5)
    _smk(project, env, "suspension_report", overrides=ov)      # what an earlier test left stale (its CSV edit)
    assert _dry(project, env, ov, "suspension_report") == {}
    write_crg_road(project / CRG, amplitude_m=0.02)
    assert _dry(project, env, ov, "suspension_report") == {"road": 1, "ga": 1, "simulate": 1, "suspension_report": 1}
    out = run(["snakemake", "-n", "suspension_report", "--config", "preset=tiny", f"overrides={json.dumps(ov)}"],
              project, env=env).stdout
    assert "road=cement" in out and "road=gravel" not in out


def _readme_steps():
    """The shell blocks of the README section, as the commands it tells the user to type."""
    from roadsense.testing import REPO

    text = (REPO / "README.md").read_text()
    section = text.split("## Your own photos and road profiles", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```bash\n(.*?)```", section, re.S)
    return [line.split("  #")[0].strip() for b in blocks for line in b.splitlines()
            if line.strip() and not line.lstrip().startswith("#")]


def test_readme_section_lists_the_steps_this_test_follows():
    steps = _readme_steps()
    for needle in ("dvc add data/photos/mine", "roadsense dvc-yaml", "dvc repro",
                   "roadsense predict --images data/photos/new --out results/predict-new", "dvc push"):
        assert any(needle in s for s in steps), needle


@pytest.fixture(scope="module")
def dvc_own(tmp_path_factory):
    """README "Your own photos and road profiles", followed on the tiny preset."""
    project = copy_project(tmp_path_factory.mktemp("dvc-own"))
    env = {"MLFLOW_TRACKING_URI": f"sqlite:///{project / 'mlflow.db'}"}
    write_photo_folder(project / PHOTOS, per_class=4)                          # step 1: the layout
    _write_profile(project / "data/roads/gravel.csv")
    write_crg_road(project / CRG)
    params = yaml.safe_load((project / "params.yaml").read_text())             # steps 2-3: point params at them
    params["preset"] = "tiny"
    params["data"]["source"] = PHOTOS
    params["roads"]["gravel"].update(source="csv", csv="data/roads/gravel.csv")
    params["roads"]["cement"].update(source="crg", crg=CRG, crg_lateral_m=0.5)
    (project / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    run(["dvc", "add", PHOTOS, "data/roads/gravel.csv", CRG], project, env=env)  # step 4: version them
    run(["roadsense", "dvc-yaml"], project, env=env)                             # step 5
    run(["git", "add", "-A"], project)
    run(["git", "-c", "user.email=t@t", "-c", "user.name=t", "commit", "-qm", "my photos"], project)
    out = run(["dvc", "repro"], project, env=env).stdout                           # step 6
    return project, env, out


def test_dvc_follows_the_readme_whole_dag_on_my_photos(dvc_own):
    project, env, out = dvc_own
    meta = json.loads((project / "data/originals/meta.json").read_text())
    assert meta["classes"] == ["asphalt", "cement", "gravel", "pebble"]
    assert (project / "reports/reproduction.md").is_file()
    deps = yaml.safe_load((project / "dvc.yaml").read_text())["stages"]["images"]["deps"]
    assert PHOTOS in deps
    assert "up to date" in run(["dvc", "status"], project, env=env).stdout


def test_predict_stage_in_the_dag_reports_external_accuracy(dvc_own):
    """Right after the whole DAG (nothing stale yet, so only predict and reproduction run); it leaves the
    project up to date again for the tests after it."""
    project, env, _ = dvc_own
    write_photo_folder(project / "data/photos/holdout", per_class=2, seed=900)
    params = project / "params.yaml"
    text = params.read_text()
    params.write_text(text.replace("  images: null", "  images: data/photos/holdout", 1))
    run(["roadsense", "dvc-yaml"], project, env=env)
    ran = ran_stages(run(["dvc", "repro"], project, env=env).stdout)
    assert {"predict", "reproduction"} <= ran and not ran & {"images", "classifier", "ga@gravel"}
    m = json.loads((project / "results/predict/metrics.json").read_text())
    assert m["n_images"] == 8 and "accuracy" in m
    assert (project / "reports/figures/predict_confusion.png").stat().st_size > 5000
    report = (project / "reports/reproduction.md").read_text()
    assert "Photos it never saw" in report and f"{m['accuracy']:.4f}" in report
    # labelled photos of the same camera: a head reads the photos out, and its folder is one of the stage's deps
    write_photo_folder(project / "data/photos/labelled", per_class=3, seed=950)
    params.write_text(text.replace("  images: null", "  images: data/photos/holdout", 1)
                      .replace("  labelled: null", "  labelled: data/photos/labelled", 1))
    run(["roadsense", "dvc-yaml"], project, env=env)
    ran = ran_stages(run(["dvc", "repro"], project, env=env).stdout)
    assert "predict" in ran and not ran & {"images", "classifier", "ga@gravel"}
    m = json.loads((project / "results/predict/metrics.json").read_text())
    assert m["head"]["labelled"] == "data/photos/labelled" and "before_head" in m
    assert (project / "results/predict/head.json").is_file()
    report = (project / "reports/reproduction.md").read_text()
    assert f"read out by a head fitted on `predict.labelled` = `data/photos/labelled` (block {m['head']['block']}" in report
    assert f"at the head's temperature ({m['head']['temperature']:.2f}, fitted on its out-of-fold" in report
    write_photo_folder(project / "data/photos/labelled", per_class=3, seed=960)          # the labelled photos changed
    assert "predict" in ran_stages(run(["dvc", "repro"], project, env=env).stdout)
    # label-free: the read-out fitted on the training originals (a dep of the stage), standardised by the photos
    params.write_text(text.replace("  images: null", "  images: data/photos/holdout", 1)
                      .replace("  adapt: none", "  adapt: stats", 1).replace("  adapt_min_images: 64", "  adapt_min_images: 8", 1)
                      .replace("  adapt_max_share: 0.8", "  adapt_max_share: 1.0", 1))
    run(["roadsense", "dvc-yaml"], project, env=env)
    ran = ran_stages(run(["dvc", "repro"], project, env=env).stdout)
    assert "predict" in ran and not ran & {"images", "classifier", "ga@gravel"}
    m = json.loads((project / "results/predict/metrics.json").read_text())
    assert m["adapt"] == "stats" and "before_adapt" in m and "head" not in m
    assert (project / "results/predict/readout_adapted.json").is_file() and not (project / "results/predict/head.json").exists()
    assert "after adaptation (`predict.adapt` = stats" in (project / "reports/reproduction.md").read_text()
    params.write_text(text)
    run(["roadsense", "dvc-yaml"], project, env=env)
    assert ran_stages(run(["dvc", "repro"], project, env=env).stdout) <= {"reproduction"}   # without the predict stage
    assert "up to date" in run(["dvc", "status"], project, env=env).stdout


def test_dvc_photo_change_reruns_images_and_dependents_only(dvc_own):
    project, env, _ = dvc_own
    folder = project / PHOTOS
    (folder / "gravel" / "0.png").touch()
    assert "up to date" in run(["dvc", "status"], project, env=env).stdout
    shutil.copy(folder / "asphalt" / "0.png", folder / "gravel" / "0.png")       # replaced
    status = run(["dvc", "status"], project, env=env).stdout
    assert re.search(r"^images:", status, re.M) and not re.search(r"^road@", status, re.M)
    assert ran_stages(run(["dvc", "repro", "augment"], project, env=env).stdout) == {"images", "augment"}
    (folder / "gravel" / "3.jpg").unlink()                                         # deleted
    assert ran_stages(run(["dvc", "repro", "augment"], project, env=env).stdout) == {"images", "augment"}
    shutil.copy(folder / "gravel" / "2.png", folder / "gravel" / "extra.png")     # added
    assert ran_stages(run(["dvc", "repro", "augment"], project, env=env).stdout) == {"images", "augment"}
    assert ran_stages(run(["dvc", "repro", "augment"], project, env=env).stdout) == set()


def test_dvc_road_csv_edit_reruns_that_road_only(dvc_own):
    project, env, _ = dvc_own
    _write_profile(project / "data/roads/gravel.csv", seed=3)
    ran = ran_stages(run(["dvc", "repro", "suspension_report"], project, env=env).stdout)
    assert ran == {"road@gravel", "ga@gravel", "simulate@gravel", "suspension_report"}


def test_dvc_opencrg_edit_reruns_that_road_only(dvc_own):
    project, env, _ = dvc_own
    write_crg_road(project / CRG, amplitude_m=0.015)
    ran = ran_stages(run(["dvc", "repro", "suspension_report"], project, env=env).stdout)
    assert ran == {"road@cement", "ga@cement", "simulate@cement", "suspension_report"}
    prof = np.loadtxt(project / "results/roads/cement.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(prof[:, 1], crg_road_heights(prof[:, 0], 0.5, amplitude_m=0.015), atol=2e-5)


def test_stale_dvc_yaml_is_refused_under_dvc(dvc_own):
    project, env, _ = dvc_own
    params = project / "params.yaml"
    text = params.read_text()
    try:
        params.write_text(text.replace(f"source: {PHOTOS}", "source: synthetic", 1))
        proc = run(["dvc", "repro", "images"], project, env=env, check=False)
        assert proc.returncode != 0 and "run `roadsense dvc-yaml`" in proc.stdout + proc.stderr
    finally:
        params.write_text(text)


def test_predict_on_a_class_folder_and_a_flat_folder(dvc_own):
    project, env, _ = dvc_own
    new = write_photo_folder(project / "data/photos/new", per_class=3, seed=500)
    (new / "cobblestone" / "empty.png").write_bytes(b"")
    proc = run(["roadsense", "predict", "--images", "data/photos/new", "--out", "results/predict-new"], project,
               env=env, check=False)
    assert proc.returncode == 2 and "empty.png: empty file" in proc.stderr
    proc = run(["roadsense", "predict", "--images", "data/photos/new", "--out", "results/predict-new",
                "data.skip_bad_files=true"], project, env=env)
    out = project / "results/predict-new"
    frame = pd.read_csv(out / "predictions.csv")
    assert len(frame) == 12 and set(frame["true"]) == {"asphalt", "cement", "gravel", "pebble"}
    assert list(frame.columns[:3]) == ["file", "true", "predicted"]
    assert {"p_asphalt", "p_cement", "p_gravel", "p_pebble", "current_a"} <= set(frame.columns)
    np.testing.assert_allclose(frame.filter(like="p_").sum(axis=1), 1.0, atol=1e-4)
    table4 = pd.read_csv(project / "results/suspension/table4.csv").set_index("road")["current_a"]
    np.testing.assert_allclose(frame["current_a"], table4.loc[frame["predicted"]].to_numpy(), atol=1e-9)
    m = json.loads((out / "metrics.json").read_text())
    assert m["n_images"] == 12 and m["n_skipped"] == 1 and "empty.png" in m["skipped"][0]
    assert np.sum(m["confusion"]["matrix"]) == 12
    assert m["accuracy"] == pytest.approx((frame["true"] == frame["predicted"]).mean())
    assert 0 <= m["macro_f1"] <= 1 and (out / "confusion.png").stat().st_size > 5000
    assert "accuracy" in proc.stdout
    flat = project / "data/photos/flat"
    flat.mkdir()
    for p in list((new / "gravel").iterdir())[:2]:
        shutil.copy(p, flat / p.name)
    run(["roadsense", "predict", "--images", str(flat), "--out", "results/predict-flat"], project, env=env)
    m = json.loads((project / "results/predict-flat/metrics.json").read_text())
    assert m["n_images"] == 2 and "accuracy" not in m
    assert set(pd.read_csv(project / "results/predict-flat/predictions.csv", keep_default_na=False)["true"]) == {""}


def test_dvc_push_pull_carries_the_photos_and_exp_run_temp_finds_them(dvc_own, tmp_path):
    project, env, _ = dvc_own
    remote = tmp_path / "remote"
    run(["dvc", "remote", "modify", "--local", "local", "url", str(remote)], project)
    run(["dvc", "add", PHOTOS], project, env=env)                                # the changed folder, versioned
    run(["dvc", "push", f"{PHOTOS}.dvc"], project, env=env)
    run(["git", "add", "-A"], project)
    run(["git", "-c", "user.email=t@t", "-c", "user.name=t", "commit", "-qm", "photos v2"], project)
    clone = tmp_path / "clone"
    run(["git", "clone", "-q", str(project), str(clone)], tmp_path)
    run(["dvc", "remote", "modify", "--local", "local", "url", str(remote)], clone)
    run(["dvc", "pull", f"{PHOTOS}.dvc"], clone, env=env)
    assert sorted(p.relative_to(clone / PHOTOS) for p in (clone / PHOTOS).rglob("*.*")) == \
        sorted(p.relative_to(project / PHOTOS) for p in (project / PHOTOS).rglob("*.*"))
    # --temp runs in a fresh copy of the commit with DVC-tracked data checked out: the stage must find the photos there
    # (a new data.seed makes `images` read the photos again; ROADSENSE_ROOT unset: stages resolve from where they run)
    out = run(["dvc", "exp", "run", "--temp", "-S", "data.seed=99", "augment"], project,
              env={**env, "ROADSENSE_ROOT": ""}).stdout
    assert {"images", "augment"} <= ran_stages(out)
