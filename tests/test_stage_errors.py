"""Bad input through the real CLI: one line on stderr, non-zero exit, nothing written."""

import json

import pytest

from roadsense.testing import crg_road_heights, write_crg_road
from tests.conftest import copy_project, run


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    return copy_project(tmp_path_factory.mktemp("proj"))


def _check(project, args, expect):
    proc = run(["roadsense", *args], project, check=False)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and expect in lines[0], proc.stderr
    assert not (project / "results").exists() or not any(p.is_file() for p in (project / "results").rglob("*"))


def test_unknown_road(project):
    _check(project, ["road", "--road", "mud"], "road 'mud' is not configured; roads in params.yaml: asphalt")


def test_bad_param(project):
    _check(project, ["ga", "--road", "asphalt", "ga.elites=500"], "elites (500) must be < population")


@pytest.mark.parametrize("text, expect", [
    ("distance_m,elev\n0,0\n1,1\n", "missing column(s) elevation_m"),
    ("distance_m,elevation_m\n0,0\n1,NaN\n", "missing or non-numeric value"),
    ("distance_m,elevation_m\n0,0\n2,0\n1,0\n", "strictly increasing"),
    ("distance_m,elevation_m\n0,0\n", "at least 2 points"),
    ("distance_m,elevation_m\n" + "".join(f"{i * 0.5},{0.001 * (i % 3)}\n" for i in range(400)),   # a coarse survey
     "points every 0.5 m (median); the ISO 8608 band up to 2.83 cycles/m needs them every 0.177 m or closer"),
    ("distance_m,elevation_m\n" + "".join(f"{i * 0.01:.2f},0\n" for i in range(10)), "10 points; a road needs at "
                                                                                     "least 22"),
    ("distance_m,elevation_m\n" + "".join(f"{i * 0.05:.2f},{(i * 7919) % 97 - 48}\n" for i in range(16000)),   # mm
     "beyond ISO 8608's roughest class (H, up to 0.524288 m^3); is elevation_m in m (not mm or cm)?"),
])
def test_bad_road_csv(project, text, expect):
    csv = project / "measured.csv"
    csv.write_text(text)
    _check(project, ["road", "--road", "gravel", "roads.gravel.source=csv", f"roads.gravel.csv={csv}"], expect)


def test_short_measured_road_is_refused_at_road_naming_the_minimum(project):
    """A 10 m test-track scan: refused by `road` in one line (it used to pass and fail in `ga` with a traceback)."""
    csv = project / "scan.csv"
    csv.write_text("distance_m,elevation_m\n" + "".join(f"{i * 0.01:.2f},0.0\n" for i in range(1001)))
    _check(project, ["road", "--road", "gravel", "preset=tiny", "roads.gravel.source=csv", f"roads.gravel.csv={csv}",
                     "roads.gravel.length_m=10"], "roads.gravel.length_m = 10 m is 0.67 s at 15 m/s; the simulation "
                                                  "needs at least 15 m")


def test_short_measured_road_with_repeat_is_tiled(project):
    csv = project / "scan.csv"
    csv.write_text("distance_m,elevation_m\n" + "".join(f"{i * 0.01:.2f},{0.002 * (i % 7)}\n" for i in range(1001)))
    run(["roadsense", "road", "--road", "gravel", "preset=tiny", "roads.gravel.source=csv", f"roads.gravel.csv={csv}",
         "roads.gravel.length_m=30", "roads.gravel.repeat=true"], project)
    meta = json.loads((project / "results/roads/gravel.json").read_text())
    assert meta["repeated"] and len((project / "results/roads/gravel.csv").read_text().splitlines()) - 1 == round(30 / meta["dx_m"])


def test_good_road_csv_is_used(project):
    csv = project / "measured_ok.csv"
    csv.write_text("distance_m,elevation_m\n" + "".join(f"{i * 0.05:.2f},{0.001 * (i % 3) + 0.05 * i * 0.05}\n"
                                                         for i in range(2000)))         # on a 5 % grade
    run(["roadsense", "road", "--road", "gravel", "preset=tiny", "roads.gravel.source=csv", f"roads.gravel.csv={csv}"],
        project)
    assert (project / "results/roads/gravel.csv").read_text().startswith("distance_m,elevation_m")
    meta = json.loads((project / "results/roads/gravel.json").read_text())
    assert meta["grade_removed"] == pytest.approx(0.05, rel=1e-3)


@pytest.mark.parametrize("fmt", ["KRBI", "LDFI"])
def test_an_opencrg_road_is_read_at_the_wheel_tracks_offset(project, fmt):
    import numpy as np

    crg = write_crg_road(project / f"track_{fmt}.crg", fmt)
    run(["roadsense", "road", "--road", "gravel", "preset=tiny", "roads.gravel.source=crg", f"roads.gravel.crg={crg}",
         "roads.gravel.crg_lateral_m=0.5"], project)
    meta = json.loads((project / "results/roads/gravel.json").read_text())
    prof = np.loadtxt(project / "results/roads/gravel.csv", delimiter=",", skiprows=1)
    assert meta["source"] == "crg" and meta["crg_lateral_m"] == 0.5 and not meta["repeated"]
    np.testing.assert_allclose(prof[:, 1], crg_road_heights(prof[:, 0], 0.5), atol=2e-5)   # at v = 0.5 m, detrended
    assert abs(meta["grade_removed"]) < 1e-3


def test_bad_opencrg_roads_get_one_line(project):
    import shutil

    shutil.rmtree(project / "results", ignore_errors=True)   # the good roads above wrote theirs: none may be written here
    crg = write_crg_road(project / "track.crg")
    road = ["road", "--road", "gravel", "preset=tiny", "roads.gravel.source=crg"]
    _check(project, [*road, f"roads.gravel.crg={crg}", "roads.gravel.crg_lateral_m=2.0"],
           "the wheel track's lateral offset 2 m (roads.gravel.crg_lateral_m) is outside the road's data, v from -1.5 to 1.5 m")
    (project / "bad.crg").write_text("not an OpenCRG file\n")
    _check(project, [*road, f"roads.gravel.crg={project / 'bad.crg'}"], f"{project / 'bad.crg'}: no $KD_DEFINITION")
    _check(project, [*road, f"roads.gravel.crg={project / 'none.crg'}"], "is not a file (expected an OpenCRG .crg road)")
    _check(project, [*road], "source is crg but no crg path is given")


def test_without_pyopencrg_a_crg_road_says_how_to_install_it(tmp_path, monkeypatch):
    import sys

    from roadsense.io import InputError
    from roadsense.roads import crg

    monkeypatch.setitem(sys.modules, "pyopencrg", None)     # what an install without the crg extra sees
    with pytest.raises(InputError, match=r"roads.gravel.crg: reading .* needs pyopencrg, which is not installed: pip "
                                         r"install pyopencrg==0.2.2"):
        crg.read_profile(tmp_path / "track.crg", 0.0, "roads.gravel.crg")


def test_classifier_model_of_the_other_input_is_refused(tmp_path, monkeypatch):
    """A model trained on decoded images is not silently used with classifier.input=raw (by-hand runs)."""
    import torch

    from roadsense import config
    from roadsense.io import InputError
    from roadsense.vision.models import load_classifier

    monkeypatch.chdir(tmp_path)
    (tmp_path / "results/classifier").mkdir(parents=True)
    torch.save({"state": {}, "classes": ["a", "b"], "image_size": 32, "input": "decoded"},
               tmp_path / "results/classifier/model.pt")
    with pytest.raises(InputError, match="trained on decoded images but classifier.input = raw"):
        load_classifier(config.load(["preset=tiny", "classifier.input=raw"]), torch.device("cpu"))


def test_classifier_model_of_another_preset_is_one_line(tmp_path, monkeypatch):
    """A tiny-preset model loaded with the default preset's widths: a one-line error, not torch's list of tensors."""
    import torch

    from roadsense import config
    from roadsense.io import InputError
    from roadsense.vision.models import load_classifier
    from roadsense.vision.train import build_classifier

    monkeypatch.chdir(tmp_path)
    (tmp_path / "results/classifier").mkdir(parents=True)
    tiny = build_classifier(config.load(["preset=tiny"]).classifier, 2, 32)
    torch.save({"state": tiny.state_dict(), "classes": ["a", "b"], "image_size": 32, "input": "decoded"},
               tmp_path / "results/classifier/model.pt")
    with pytest.raises(InputError, match=r"has another shape than classifier.width / fc_width / data.image_size build "
                                         r"\(0.125 / 256 / 32 px\): it was trained with other params or preset") as err:
        load_classifier(config.load([]), torch.device("cpu"))
    assert "\n" not in str(err.value)


class _Payload:
    """Unpickling this runs code (os.system would do the same): the weights-only loader must refuse it."""

    def __reduce__(self):
        return (print, ("unpickled code ran",))


def test_a_model_file_that_is_not_only_weights_is_refused(tmp_path, monkeypatch, capsys):
    import torch

    from roadsense import config, paths
    from roadsense.io import InputError
    from roadsense.vision.models import load_autoencoder, load_classifier

    monkeypatch.chdir(tmp_path)
    for path in (paths.AE_MODEL, paths.CNN_MODEL):
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        torch.save({"state": {}, "payload": _Payload(), "input": "decoded"}, tmp_path / path)
    cfg = config.load(["preset=tiny"])
    for load in (load_autoencoder, lambda dev: load_classifier(cfg, dev)):
        with pytest.raises(InputError, match=r"model.pt: not a roadsense model file \(refused by the weights-only"):
            load(torch.device("cpu"))
    assert "unpickled code ran" not in capsys.readouterr().out


def test_the_loop_refuses_a_classifier_whose_classes_are_in_another_order(tmp_path, monkeypatch):
    """The closed loop compares the CNN's outputs with the frames' truth by index: a model whose class order is not
    the originals' is refused before anything is simulated, not scored against the wrong roads."""
    import numpy as np

    from roadsense import config
    from roadsense.io import InputError
    from roadsense.stages import control, vision
    from roadsense.vision import models

    class Reversed:
        def __init__(self, cfg, seed):
            self.classes, self.image_size = ["gravel", "asphalt"], 32

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(models, "Recogniser", Reversed)
    monkeypatch.setattr(vision, "read_originals", lambda: (np.zeros((2, 32, 32, 3), np.uint8), np.array([0, 1]),
                                                         {"classes": ["asphalt", "gravel"], "image_size": 32}))
    with pytest.raises(InputError, match=r"classes \['gravel', 'asphalt'\] at 32 px differ from .*\['asphalt', 'gravel'\]"):
        control.control(config.load(["preset=tiny"]))
