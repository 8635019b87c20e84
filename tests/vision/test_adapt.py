"""Label-free adaptation (AdaBN, TENT): what each changes in the CNN, that it is deterministic, and
`roadsense predict --adapt` end to end: the adapted model beside the predictions, the trained one untouched,
before/after in metrics.json, and the guards' one-line refusals."""

import hashlib
import shutil
import json
import os

import pytest
import torch
from torch import nn

from roadsense import config
from roadsense.testing import write_photo_folder
from roadsense.vision import adapt
from roadsense.vision.train import build_classifier
from tests.conftest import copy_project, run


def _model(seed=0):
    """The tiny preset's CNN, its linear layers drawn wide (as built, its output is uniform: nothing to adapt)."""
    torch.manual_seed(seed)
    model = build_classifier(config.load(["preset=tiny"]).classifier, 4, 32).eval()
    for m in model.modules():
        if isinstance(m, nn.Linear):
            nn.init.normal_(m.weight, std=0.5)
            nn.init.normal_(m.bias, std=0.5)
    return model


def _batches(seed=1, n=3, shift=0.3):
    g = torch.Generator().manual_seed(seed)
    data = [torch.rand(16, 3, 32, 32, generator=g) + shift for _ in range(n)]
    return lambda: iter(data)


def _no_autocast():
    return torch.autocast("cpu", enabled=False)


def _entropy(model, batches):
    with torch.no_grad():
        p = torch.cat([torch.softmax(model(x), 1) for x in batches()])
    return float(-(p * p.clamp_min(1e-12).log()).sum(1).mean())


def test_adabn_takes_the_first_layers_statistics_from_the_photos_and_nothing_else():
    model, batches = _model(), _batches()
    before = {k: v.clone() for k, v in model.state_dict().items()}
    first_conv = next(m for m in model.modules() if isinstance(m, nn.Conv2d))
    first_bn = next(m for m in model.modules() if isinstance(m, nn.BatchNorm2d))
    with torch.no_grad():
        feats = torch.cat([first_conv(x) for x in batches()])
    adapt.adabn(model, batches, _no_autocast)
    # the mean over equal batches of each batch's channel means is the photos' channel mean
    torch.testing.assert_close(first_bn.running_mean, feats.mean((0, 2, 3)), rtol=1e-5, atol=1e-6)
    assert not model.training and first_bn.momentum == 0.1          # restored: the model saves and trains as before
    after = model.state_dict()
    changed = {k for k in before if not torch.equal(before[k], after[k])}
    assert changed and all(k.endswith(("running_mean", "running_var", "num_batches_tracked")) for k in changed)
    again = _model()
    adapt.adabn(again, batches, _no_autocast)
    assert all(torch.equal(v, again.state_dict()[k]) for k, v in after.items())   # deterministic


def test_adabn_weighs_each_batch_by_its_photos():
    """A short last batch (4 photos after two of 16) counts as its 4 photos: the running mean is the photos' own
    channel mean, not the mean of the three batches' means."""
    g = torch.Generator().manual_seed(2)
    data = [torch.rand(16, 3, 32, 32, generator=g), torch.rand(16, 3, 32, 32, generator=g),
            torch.rand(4, 3, 32, 32, generator=g) + 1.0]
    model = _model()
    first_conv = next(m for m in model.modules() if isinstance(m, nn.Conv2d))
    first_bn = next(m for m in model.modules() if isinstance(m, nn.BatchNorm2d))
    with torch.no_grad():
        feats = torch.cat([first_conv(x) for x in data])
    adapt.adabn(model, lambda: iter(data), _no_autocast)
    torch.testing.assert_close(first_bn.running_mean, feats.mean((0, 2, 3)), rtol=1e-5, atol=1e-6)


def test_tent_moves_only_the_batchnorm_affine_parameters_and_lowers_the_entropy():
    batches = _batches()
    bn_only = adapt.adabn(_model(), batches, _no_autocast)
    model = _model()
    before = {k: v.clone() for k, v in model.state_dict().items()}
    adapt.tent(model, batches, _no_autocast, epochs=5, lr=0.01, log=lambda m: None)
    changed = {k for k, v in model.state_dict().items() if not torch.equal(before[k], v)}
    bn_names = {n for n, m in model.named_modules() if isinstance(m, nn.modules.batchnorm._BatchNorm)}
    assert changed and {k.rsplit(".", 1)[0] for k in changed} <= bn_names
    assert any(k.endswith(".weight") for k in changed)
    assert all(p.requires_grad for p in model.parameters()) and not model.training
    assert _entropy(model, batches) < _entropy(bn_only, batches)


def test_a_model_without_batchnorm_is_refused():
    with pytest.raises(ValueError, match="no BatchNorm"):
        adapt.adabn(nn.Sequential(nn.Conv2d(3, 4, 3)), _batches(), _no_autocast)


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    """A project copy with an untrained raw-input CNN saved as the trained one, and a folder of labelled photos."""
    from roadsense.vision.models import save_classifier

    proj = copy_project(tmp_path_factory.mktemp("adapt"))
    here = os.getcwd()
    os.chdir(proj)
    try:
        save_classifier(_model(), ["asphalt", "cement", "gravel", "pebble"], 32, "raw", False)
    finally:
        os.chdir(here)
    write_photo_folder(proj / "photos", per_class=6)
    return proj


OVER = ["preset=tiny", "classifier.input=raw", "classifier.device=cpu", "predict.adapt_min_images=8"]


def test_predict_adapt_bn_writes_the_adapted_model_beside_the_predictions(project):
    trained = (project / "results/classifier/model.pt").read_bytes()
    run(["roadsense", "predict", "--images", "photos", "--out", "results/adapted", "--adapt", "bn", *OVER,
         "predict.adapt_max_share=1.0"], project)
    out = project / "results/adapted"
    m = json.loads((out / "metrics.json").read_text())
    assert m["adapt"] == "bn" and m["n_labelled"] == 24 and 0 <= m["before_adapt"]["accuracy"] <= 1
    assert sum(m["before_adapt"]["predicted_counts"].values()) == sum(m["predicted_counts"].values()) == 24
    assert (out / "confusion.png").stat().st_size > 5000 and (out / "confusion_unadapted.png").stat().st_size > 5000
    assert (project / "results/classifier/model.pt").read_bytes() == trained      # never over the trained model
    saved = torch.load(out / "model_adapted.pt", weights_only=True)
    orig = torch.load(project / "results/classifier/model.pt", weights_only=True)
    diff = {k for k in orig["state"] if not torch.equal(orig["state"][k], saved["state"][k])}
    assert diff and all(k.endswith(("running_mean", "running_var", "num_batches_tracked")) for k in diff)
    digest = hashlib.sha256((out / "model_adapted.pt").read_bytes()).hexdigest()
    run(["roadsense", "predict", "--images", "photos", "--out", "results/adapted", "--adapt", "bn", *OVER,
         "predict.adapt_max_share=1.0"], project)
    assert hashlib.sha256((out / "model_adapted.pt").read_bytes()).hexdigest() == digest   # the same, run to run


def test_predict_adapt_stats_fits_the_readout_on_the_originals_and_standardises_it_by_the_photos(project):
    """--adapt stats: one head per block fitted on the training originals, each standardised by the photos' own
    statistics, saved beside the predictions; it reads the photos better than chance (the untrained CNN's texture
    statistics tell the generator's roads apart), the same run to run, the trained model untouched; without the
    originals a one-line refusal; a later run without it removes the file."""
    import pandas as pd

    from roadsense.vision.head import Head

    args = ["roadsense", "predict", "--images", "photos", "--out", "results/stats", "--adapt", "stats", *OVER,
            "predict.adapt_max_share=1.0"]
    proc = run(args, project, check=False)
    assert proc.returncode == 2 and "--adapt stats reads the training originals (data/originals); run the images " \
        "stage first" in proc.stderr.strip().splitlines()[-1], proc.stderr
    run(["roadsense", "images", "preset=tiny"], project)
    trained = (project / "results/classifier/model.pt").read_bytes()
    run(args[:6] + ["--adapt", "bn", *OVER, "predict.adapt_max_share=1.0"], project)   # an earlier run's adapted model
    assert (project / "results/stats/model_adapted.pt").is_file()
    run(args, project)
    out = project / "results/stats"
    m = json.loads((out / "metrics.json").read_text())
    heads = [Head(**h) for h in json.loads((out / "readout_adapted.json").read_text())["heads"]]
    assert m["adapt"] == "stats" and m["n_labelled"] == 24 and m["accuracy"] > 0.5 and "ece_calibrated" not in m
    assert [h.block for h in heads] == list(range(1, len(heads) + 1)) and len(heads) >= 2
    assert all(h.views == ["identity", "hflip", "vflip", "rot90", "rot270"] and len(h.cv) == 3 for h in heads)
    assert (out / "confusion_unadapted.png").stat().st_size > 5000 and not (out / "model_adapted.pt").exists()
    assert (project / "results/classifier/model.pt").read_bytes() == trained
    digest = hashlib.sha256((out / "readout_adapted.json").read_bytes()).hexdigest()
    cached = "predict: the originals' statistics from results/cache/originals-stats-"
    assert len(list((project / "results/cache").glob("originals-stats-*.npz"))) == 1
    again = run(args, project)                              # the originals' statistics read back: the same heads
    assert cached in again.stdout + again.stderr
    assert hashlib.sha256((out / "readout_adapted.json").read_bytes()).hexdigest() == digest
    meta = project / "data/originals/meta.json"             # other originals' bytes: computed again, not read back
    meta.write_text(json.dumps(json.loads(meta.read_text())))
    fresh = run(args, project)
    assert cached not in fresh.stdout + fresh.stderr and len(list((project / "results/cache").glob("*.npz"))) == 2
    assert hashlib.sha256((out / "readout_adapted.json").read_bytes()).hexdigest() == digest
    before = pd.read_csv(out / "predictions.csv")          # the read-out applied again: the same probabilities
    run(["roadsense", "predict", "--images", "photos", "--out", "results/stats-again", "--readout",
         "results/stats/readout_adapted.json", *OVER], project)
    pd.testing.assert_frame_equal(pd.read_csv(project / "results/stats-again/predictions.csv"), before)
    run(args[:6] + OVER, project)
    assert not (out / "readout_adapted.json").exists() and not (out / "confusion_unadapted.png").exists()


@pytest.mark.parametrize("over, expect", [
    (["predict.adapt_min_images=100"], "needs at least predict.adapt_min_images = 100 photos for their "
                                       "statistics, got 24"),
    (["predict.adapt_max_share=0.2"], "(more than predict.adapt_max_share = 0.2); adaptation needs a mix of roads"),
])
def test_predict_adapt_refuses_too_few_photos_and_a_folder_read_as_one_road(project, over, expect):
    proc = run(["roadsense", "predict", "--images", "photos", "--out", "results/refused", "--adapt", "tent", *OVER,
                *over], project, check=False)
    assert expect in _one_error(proc)                                   # (progress bars aside)
    assert not (project / "results/refused/model_adapted.pt").exists()


def test_predict_reports_the_ece_raw_and_at_the_cameras_temperature(project):
    """How far the camera stage's calibration (one temperature, fitted on synthetic validation photos) carries."""
    import numpy as np
    import pandas as pd

    from roadsense import calibration as C

    out = project / "results/calibrated"
    run(["roadsense", "predict", "--images", "photos", "--out", "results/calibrated", *OVER], project)
    assert "ece_calibrated" not in json.loads((out / "metrics.json").read_text())    # no camera stage run yet
    (project / "results/camera").mkdir(parents=True, exist_ok=True)
    (project / "results/camera/metrics.json").write_text(json.dumps({"temperature": 2.0}))
    try:
        run(["roadsense", "predict", "--images", "photos", "--out", "results/calibrated", *OVER], project)
    finally:
        (project / "results/camera/metrics.json").unlink()
    m = json.loads((out / "metrics.json").read_text())
    frame = pd.read_csv(out / "predictions.csv")
    classes = m["classes"]
    probs = frame[[f"p_{c}" for c in classes]].to_numpy()
    y = np.array([classes.index(t) for t in frame["true"]])
    assert m["temperature"] == 2.0
    assert m["ece"] == pytest.approx(C.reliability(probs, y)[0], abs=1e-5)      # (the CSV rounds to 6 places)
    assert m["ece_calibrated"] == pytest.approx(C.reliability(C.softmax(np.log(probs + 1e-30), 2.0), y)[0], abs=1e-4)


def test_predict_reads_the_road_crop_of_each_scene(project):
    """`roadsense predict` with data.crop=road predicts a folder of forward-view scenes as it predicts a folder of
    those scenes' road crops (lossless PNGs) with the default centre square: the crop is the one training uses."""
    import cv2
    import pandas as pd

    from roadsense.vision import scene
    from roadsense.vision.crop import Crop

    for c, road in enumerate(("asphalt", "gravel")):
        for folder in ("scenes", "crops"):
            (project / folder / road).mkdir(parents=True)
        for k in range(3):
            img = scene.generate_scene(road, 32, 50 + k)
            cv2.imwrite(str(project / "scenes" / road / f"{k}.png"), img[..., ::-1])
            cv2.imwrite(str(project / "crops" / road / f"{k}.png"), Crop("road")(img, 32)[..., ::-1])
    for folder, crop in (("scenes", "road"), ("crops", "center")):
        run(["roadsense", "predict", "--images", folder, "--out", f"results/{folder}", *OVER, f"data.crop={crop}"],
            project)
    a, b = (pd.read_csv(project / f"results/{f}/predictions.csv") for f in ("scenes", "crops"))
    assert len(a) == 6 and a.drop(columns="file").equals(b.drop(columns="file"))
    run(["roadsense", "predict", "--images", "scenes", "--out", "results/scenes_centre", *OVER], project)
    centre = pd.read_csv(project / "results/scenes_centre/predictions.csv")
    assert not centre.drop(columns="file").equals(a.drop(columns="file"))        # the centre square is another input


def test_predict_reads_a_folder_of_another_kind_and_scores_only_the_known_roads(project):
    """A surface the recogniser never saw (a class folder of no road it knows) is predicted and counted per road
    it is read as, and kept out of the accuracy; the known roads' photos are scored as without it."""
    import shutil

    import pandas as pd

    mixed = project / "photos_mixed"
    shutil.copytree(project / "photos", mixed)
    shutil.copytree(project / "photos" / "gravel", mixed / "snow")
    run(["roadsense", "predict", "--images", "photos", "--out", "results/known", *OVER], project)
    proc = run(["roadsense", "predict", "--images", "photos_mixed", "--out", "results/mixed", *OVER], project)
    known = json.loads((project / "results/known/metrics.json").read_text())
    m = json.loads((project / "results/mixed/metrics.json").read_text())
    assert m["n_images"] == 30 and m["n_labelled"] == known["n_labelled"] == 24
    assert m["accuracy"] == known["accuracy"] and m["confusion"] == known["confusion"]
    assert list(m["other_folders"]) == ["snow"] and sum(m["other_folders"]["snow"].values()) == 6
    frame = pd.read_csv(project / "results/mixed/predictions.csv", keep_default_na=False)
    snow = frame[frame["file"].str.startswith("snow/")]
    assert len(snow) == 6 and set(snow["true"]) == {""}
    assert snow["predicted"].value_counts().to_dict() == {k: v for k, v in m["other_folders"]["snow"].items() if v}
    assert "snow of no road the recogniser knows" in proc.stdout + proc.stderr and "not scored" in proc.stdout


def test_predict_labelled_fits_a_head_on_other_photos_and_reads_out_the_images_with_it(project):
    """--labelled: the read-out fitted on a second folder (other generator seeds) is saved beside the predictions,
    reads the photos better than chance (the untrained CNN's texture statistics still tell the roads apart), the
    CNN's own reading is kept beside it, and the trained model is untouched."""
    import pandas as pd

    from roadsense.testing import write_photo_folder
    from roadsense.vision.head import Head

    write_photo_folder(project / "labelled", per_class=6, seed=300)
    trained = (project / "results/classifier/model.pt").read_bytes()
    proc = run(["roadsense", "predict", "--images", "photos", "--labelled", "labelled", "--out", "results/head", *OVER],
               project)
    out = project / "results/head"
    m = json.loads((out / "metrics.json").read_text())
    h = Head.load(out / "head.json")
    assert m["head"]["block"] == h.block and m["head"]["cv_accuracy"] == max(r["accuracy"] for r in h.cv)
    assert m["head"]["temperature"] == h.temperature >= 1 and 0 <= m["ece"] <= 1 and 0 <= m["head"]["ece_uncalibrated"] <= 1
    assert m["n_labelled"] == 24 and m["accuracy"] > 0.5 and "ece_calibrated" not in m
    assert 0 <= m["before_head"]["accuracy"] <= 1 and (out / "confusion_cnn.png").stat().st_size > 5000
    frame = pd.read_csv(out / "predictions.csv")
    assert (frame["true"] == frame["predicted"]).mean() == pytest.approx(m["accuracy"])
    assert (project / "results/classifier/model.pt").read_bytes() == trained
    assert "head on block" in proc.stdout
    run(["roadsense", "predict", "--images", "photos", "--out", "results/head", *OVER, "predict.labelled=labelled"],
        project)
    assert Head.load(out / "head.json") == h                       # the same, run to run (and from the param)
    # the fitted head applied again, from the folder it is in: the same probabilities, and the file kept
    before = pd.read_csv(out / "predictions.csv")
    proc = run(["roadsense", "predict", "--images", "photos", "--out", "results/head", "--readout",
                "results/head/head.json", *OVER], project)
    again = pd.read_csv(out / "predictions.csv")
    pd.testing.assert_frame_equal(again, before)
    m = json.loads((out / "metrics.json").read_text())
    assert m["readout"] == {"file": "results/head/head.json", "heads": 1, "blocks": [h.block]}
    assert Head.load(out / "head.json") == h and "read out by results/head/head.json" in proc.stdout
    run(["roadsense", "predict", "--images", "photos", "--out", "results/head", *OVER], project)
    assert not (out / "head.json").exists() and not (out / "confusion_cnn.png").exists()   # not this run's


@pytest.mark.parametrize("args, expect", [
    (["--labelled", "photos"], ("is also predicted (", "and 23 more photo(s) like it; the read-out must not be "
                                "fitted on the photos it is scored on")),
    (["--labelled", "overlap"], ("--labelled overlap: asphalt/z.jpg is also predicted (",   # renamed, other class
                                 "photos/gravel/3.jpg); the read-out")),
    (["--labelled", "twice"], "twice: concrete/x.png and asphalt/0.png are the same photo; keep one"),
    (["--labelled", "labelled", "--adapt", "bn"], "--adapt bn and --labelled are alternatives"),
    (["--labelled", "loose"], "--labelled loose: x.png is not in a class folder of a road the recogniser knows"),
    (["--labelled", "nothing"], "--labelled nothing: not a folder of photos"),
    (["predict.labelled=labelled", "predict.adapt=bn"], "predict: adapt is bn and labelled is set: they are "
                                                        "alternatives"),
    (["--readout", "labelled/asphalt/0.png"], "--readout labelled/asphalt/0.png: not a head.json or "
                                              "readout_adapted.json of roadsense predict"),
    (["--readout", "head2.json"], "--readout head2.json: fitted on another model (roads ['asphalt', 'cement'], "
                                   "block 1 of 1 statistics)"),
    (["--readout", "head4.json"], "--readout head4.json: fitted through a recogniser of data.auto_contrast = True, "
                                   "results/classifier/model.pt has False"),
    (["--readout", "head3.json"], "--readout head3.json: not a head.json or readout_adapted.json of roadsense predict "
                                   "(ValueError: views ['spin']: expected one or more of identity, hflip"),
    (["--readout", "head2.json", "--labelled", "labelled"], "--readout applies a read-out already fitted; it goes "
                                                             "without --adapt and --labelled"),
])
def test_predict_labelled_refuses_the_scored_photos_twins_loose_photos_and_adaptation(project, args, expect):
    import shutil

    from roadsense.testing import write_photo_folder

    write_photo_folder(project / "labelled", per_class=6, seed=300)
    if not (project / "loose").exists():
        for name, extra, dest in (("loose", "labelled/asphalt/0.png", "x.png"),
                                  ("overlap", "photos/gravel/3.jpg", "asphalt/z.jpg"),
                                  ("twice", "labelled/asphalt/0.png", "concrete/x.png")):
            shutil.copytree(project / "labelled", project / name)
            shutil.copy(project / extra, project / name / dest)
        (project / "head2.json").write_text(json.dumps(   # a head of two roads: another model's
            {"classes": ["asphalt", "cement"], "block": 1, "c": 1.0, "mean": [0.0], "scale": [1.0],
             "coef": [[0.0], [0.0]], "intercept": [0.0, 0.0], "cv": [], "views": ["identity"]}))
        (project / "head3.json").write_text(json.dumps(   # views that are no view: a file edited by hand
            {"classes": ["asphalt", "cement"], "block": 1, "c": 1.0, "mean": [0.0], "scale": [1.0],
             "coef": [[0.0], [0.0]], "intercept": [0.0, 0.0], "cv": [], "views": ["spin"]}))
        (project / "head4.json").write_text(json.dumps(   # fitted through a recogniser of the other mapping
            {"classes": ["asphalt", "cement"], "block": 1, "c": 1.0, "mean": [0.0], "scale": [1.0],
             "coef": [[0.0], [0.0]], "intercept": [0.0, 0.0], "cv": [], "views": ["identity"], "auto_contrast": True}))
    proc = run(["roadsense", "predict", "--images", "photos", "--out", "results/refused_head", *args, *OVER], project,
               check=False)
    error = _one_error(proc)
    assert all(e in error for e in (expect if isinstance(expect, tuple) else (expect,))), error
    assert not (project / "results/refused_head/head.json").exists()


def _one_error(proc) -> str:
    errors = [line for line in proc.stderr.splitlines() if "%|" not in line and line.strip()]
    assert proc.returncode == 2 and len(errors) == 1, proc.stderr
    return errors[0]


def test_predict_refuses_an_out_it_cannot_use_and_a_folder_with_no_readable_photo(project):
    (project / "results/a_file").write_text("")
    for out, expect in (("results/a_file", "--out results/a_file: is a file; a folder is expected"),
                        ("photos/predicted", "--out photos/predicted lies inside --images photos")):
        proc = run(["roadsense", "predict", "--images", "photos", "--out", out, *OVER], project, check=False)
        assert expect in _one_error(proc)
    assert not (project / "photos/predicted").exists()
    (project / "only_bad/asphalt").mkdir(parents=True)
    (project / "only_bad/asphalt/empty.png").write_bytes(b"")
    proc = run(["roadsense", "predict", "--images", "only_bad", "--out", "results/only_bad", *OVER,
                "data.skip_bad_files=true"], project, check=False)
    assert "--images only_bad: no photo could be read (1 bad file(s) skipped" in _one_error(proc)
    assert not (project / "results/only_bad").exists()                 # the folder it made, removed again


def test_a_refused_predict_run_leaves_the_earlier_runs_outputs_as_they_were(project):
    out = project / "results/earlier"
    out.mkdir(parents=True)
    for name in ("head.json", "confusion_cnn.png", "readout_adapted.json", "predictions.csv"):
        (out / name).write_text("an earlier run's")
    bad = project / "bad_photos"
    shutil.copytree(project / "photos", bad)
    (bad / "gravel/cut.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    proc = run(["roadsense", "predict", "--images", "bad_photos", "--out", "results/earlier", *OVER], project,
               check=False)
    assert "cut.png" in _one_error(proc)
    assert sorted(p.name for p in out.iterdir()) == ["confusion_cnn.png", "head.json", "predictions.csv",
                                                      "readout_adapted.json"]
    assert all(p.read_text() == "an earlier run's" for p in out.iterdir())


def test_predict_matches_class_folders_regardless_of_case_and_says_what_it_does_not_read(project):
    """Photo folders come named by people and cameras (Asphalt/, GRAVEL/); a file of another type and a folder below
    a class folder are named in the log, not dropped in silence."""
    caps = project / "caps"
    for name in ("asphalt", "concrete", "gravel", "cobblestone"):
        shutil.copytree(project / "photos" / name, caps / name.capitalize() if name != "gravel" else caps / "GRAVEL")
    (caps / "Asphalt/scan.tif").write_bytes(b"II*\x00")
    shutil.copytree(project / "photos/gravel", caps / "GRAVEL/2024")
    run(["roadsense", "predict", "--images", "photos", "--out", "results/lower", *OVER], project)
    proc = run(["roadsense", "predict", "--images", "caps", "--out", "results/caps", *OVER], project)
    lower, m = (json.loads((project / f"results/{d}/metrics.json").read_text()) for d in ("lower", "caps"))
    assert m["n_labelled"] == 24 and m["accuracy"] == lower["accuracy"] and m["confusion"] == lower["confusion"]
    assert "not read: 1 file(s) of other types (.tif)" in proc.stdout
    assert "not read: 1 folder(s) below the class folders (GRAVEL/2024)" in proc.stdout


def test_predict_adapt_refuses_class_folders_of_one_road(project):
    one = project / "one_road"
    shutil.copytree(project / "photos/gravel", one / "gravel")
    shutil.copytree(project / "photos/gravel", one / "gravel_more")
    proc = run(["roadsense", "predict", "--images", "one_road", "--out", "results/one_road", "--adapt", "bn", *OVER,
                "+data.class_roads.gravel_more=gravel", "predict.adapt_max_share=0.9"], project, check=False)
    assert "the class folders put 100% of the photos on gravel (more than predict.adapt_max_share = 0.9)" in \
        _one_error(proc)
