"""The `camera` stage on originals and a model the test writes: the quality gates' masks, with and without the
feature gate (camera.feature_gate_quantile), as the fused filter reads them."""

import contextlib
import json

import numpy as np
import pandas as pd
import pytest

from roadsense.vision import synth
from tests.conftest import copy_project, run

OVER = ["preset=tiny", "classifier.input=raw", "classifier.device=cpu", "camera.corruptions=[fog,blackout]",
        "camera.severities=[1,5]"]


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    """A project copy with the images stage's originals (16 per road, a quarter of them test photos) and an
    untrained raw-input CNN saved as the trained one."""
    proj = copy_project(tmp_path_factory.mktemp("camera"))
    run(["roadsense", "images", "preset=tiny", "data.originals_per_class=16", "data.test_fraction=0.25"], proj,
        env={"ROADSENSE_THREADS": "1"})
    _save_model(proj, auto_contrast=False)
    return proj


def _save_model(project, auto_contrast: bool) -> None:
    """An untrained raw-input CNN (seed 0) saved as the trained one, marked trained with or without auto contrast."""
    import torch

    from roadsense import config
    from roadsense.vision.models import save_classifier
    from roadsense.vision.train import build_classifier

    with contextlib.chdir(project):
        torch.manual_seed(0)
        save_classifier(build_classifier(config.load(OVER).classifier, 4, 32).eval(), list(synth.ROAD_TYPES), 32, "raw",
                        auto_contrast)


def _masks(project, quantile: str) -> dict:
    run(["roadsense", "camera", *OVER, f"camera.feature_gate_quantile={quantile}"], project, env={"ROADSENSE_THREADS": "1"})
    with np.load(project / "results/camera/probabilities.npz") as data:
        return {k: data[k] for k in data.files}


def test_the_feature_gate_only_ever_refuses_more_frames_and_the_stage_reports_what_passes(project):
    without, with_gate = _masks(project, "null"), _masks(project, "0.5")   # 0.5: half the clean val photos refused
    conditions = [k for k in without if k.startswith("ok/")]
    assert conditions == ["ok/clean", "ok/fog/1", "ok/fog/5", "ok/blackout/1", "ok/blackout/5"]
    for k in conditions:
        assert not (with_gate[k] & ~without[k]).any()   # a frame the image gate refuses stays refused
        np.testing.assert_array_equal(with_gate[k.removeprefix("ok/")], without[k.removeprefix("ok/")])
    assert with_gate["ok/clean"].sum() < without["ok/clean"].sum()
    assert not without["ok/blackout/5"].any()
    n_val = len(without["val/labels"])   # the clean validation photos, which the fusion stage fits its filter on
    assert n_val > 0 and without["val/clean"].shape == (n_val, 4) and without["val/ok/clean"].shape == (n_val,)
    np.testing.assert_allclose(without["val/clean"].sum(axis=1), 1.0)
    assert not (with_gate["val/ok/clean"] & ~without["val/ok/clean"]).any()
    assert with_gate["val/ok/clean"].mean() <= 0.5 + 1.0 / n_val   # the threshold is their median distance
    metrics = json.loads((project / "results/camera/metrics.json").read_text())
    assert metrics["clean.passes_gate"] == pytest.approx(with_gate["ok/clean"].mean())
    # a frame the gates refuse reaches the fusion as uniform probabilities: the dead camera's ECE as fused is that
    # of a uniform guess (its argmax the first road), whatever its confident probabilities said
    table = pd.read_csv(project / "results/camera/corruption.csv").set_index(["corruption", "severity"])
    dead = table.loc[("blackout", 5)]
    assert dead["passes_gate"] == 0.0
    assert dead["ece_gated"] == pytest.approx(abs((without["labels"] == 0).mean() - 0.25))
    assert metrics["max_ece_gated"] == pytest.approx(table["ece_gated"].max())


def test_the_mapped_view_is_the_model_on_each_frame_mapped_and_is_off_with_auto_contrast(project):
    """camera.mapped_view: each condition's probabilities of the frames auto-contrast mapped, calibrated by their own
    temperature (the test photos' are those of the clean model on auto_contrast(frames), rescaled), beside the
    frames as they come; none with data.auto_contrast on (the model already reads every frame mapped) or the view
    off."""
    from roadsense import calibration as C
    from roadsense import config
    from roadsense.vision.exposure import auto_contrast
    from roadsense.vision.models import Recogniser

    data = _masks(project, "null")
    conditions = [k for k in data if not k.startswith(("ok/", "mapped/", "val/")) and k not in ("labels", "classes")]
    assert [k for k in data if k.startswith("mapped/")] == [f"mapped/{k}" for k in conditions]
    assert data["val/mapped/clean"].shape == data["val/clean"].shape
    metrics = json.loads((project / "results/camera/metrics.json").read_text())
    with contextlib.chdir(project):
        cfg = config.load(OVER)
        images, meta = np.load("data/originals/images.npy"), json.loads(open("data/originals/meta.json").read())
        raw = Recogniser(cfg, cfg.classifier.seed)(auto_contrast(images[np.asarray(meta["test"])]))
    np.testing.assert_allclose(data["mapped/clean"], C.rescaled(raw, metrics["mapped.temperature"]), atol=1e-6)
    table = pd.read_csv(project / "results/camera/corruption.csv")
    assert {"accuracy_mapped", "ece_mapped"} <= set(table.columns)
    for extra in ("camera.mapped_view=false", "data.auto_contrast=true"):
        _save_model(project, auto_contrast=extra.startswith("data."))   # the recogniser demands a model of its kind
        run(["roadsense", "camera", *OVER, extra], project, env={"ROADSENSE_THREADS": "1"})
        with np.load(project / "results/camera/probabilities.npz") as off:
            assert not any(k.startswith(("mapped/", "val/mapped/")) for k in off.files), extra
        assert "accuracy_mapped" not in pd.read_csv(project / "results/camera/corruption.csv")
    _save_model(project, auto_contrast=False)   # as the module's other tests read it
