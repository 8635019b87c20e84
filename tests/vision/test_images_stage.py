"""The images stage through the CLI with folders of the user's own photos: class -> road mapping, bad
files, and a folder mixed with the generator's images."""

import json

import cv2
import numpy as np

from roadsense.testing import write_photo_folder
from tests.conftest import copy_project, run

ROUTE = ["asphalt", "cement", "gravel", "pebble"]   # the tiny preset's route needs all four


def photo_folder(root, names=("asphalt", "concrete", "gravel", "cobblestone"), per_class=4, bad=False):
    write_photo_folder(root, names, per_class)
    if bad:
        (root / "gravel" / "broken.jpg").write_bytes(b"not an image")
    return root


def test_folder_source_maps_classes_and_refuses_a_corrupt_file(tmp_path):
    project = copy_project(tmp_path / "proj")
    photos = photo_folder(tmp_path / "photos", bad=True)
    proc = run(["roadsense", "images", "preset=tiny", f"data.source={photos}"], project, check=False)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "broken.jpg" in proc.stderr and "not an image" in proc.stderr
    assert not (project / "data/originals").exists()
    proc = run(["roadsense", "images", "preset=tiny", f"data.source={photos}", "data.skip_bad_files=true"], project)
    assert "skipped bad image" in proc.stdout and "broken.jpg" in proc.stdout
    meta = json.loads((project / "data/originals/meta.json").read_text())
    assert meta["classes"] == ROUTE                   # concrete -> cement, cobblestone -> pebble (params.yaml default)
    assert meta["sources"][0]["classes"] == {"asphalt": "asphalt", "cobblestone": "pebble", "concrete": "cement",
                                             "gravel": "gravel"}
    assert len(meta["skipped"]) == 1 and "broken.jpg" in meta["skipped"][0]
    assert np.load(project / "data/originals/images.npy").shape == (16, 32, 32, 3)


def test_synthetic_plus_a_folder_gives_one_class_per_road(tmp_path):
    project = copy_project(tmp_path / "proj")
    photos = photo_folder(tmp_path / "photos", names=("gravel", "cobblestone"), per_class=3)
    run(["roadsense", "images", "preset=tiny", f"data.source=[synthetic,{photos}]"], project)
    meta = json.loads((project / "data/originals/meta.json").read_text())
    labels = np.load(project / "data/originals/labels.npy")
    assert meta["classes"] == ROUTE
    # 6 synthetic originals per road (tiny preset) + 3 photos each for gravel and pebble
    assert np.bincount(labels).tolist() == [6, 6, 9, 9]
    assert [s["n_images"] for s in meta["sources"]] == [24, 6]


def test_unmapped_class_or_uncovered_route_road_is_refused_at_load(tmp_path):
    project = copy_project(tmp_path / "proj")
    photos = photo_folder(tmp_path / "photos", names=("asphalt", "snow", "gravel", "cobblestone"))
    proc = run(["roadsense", "config", "preset=tiny", f"data.source={photos}"], project, check=False)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "class folder 'snow'" in proc.stderr and "asphalt, cement, gravel, pebble" in proc.stderr
    proc = run(["roadsense", "images", "preset=tiny", f"data.source={photos}", "+data.class_roads.snow=cement"], project)
    assert json.loads((project / "data/originals/meta.json").read_text())["classes"] == ROUTE
    partial = photo_folder(tmp_path / "partial", names=("asphalt", "concrete"))
    proc = run(["roadsense", "images", "preset=tiny", f"data.source={partial}"], project, check=False)
    assert proc.returncode == 2 and "control.route needs road(s) gravel, pebble" in proc.stderr


def test_one_class_folder_is_refused(tmp_path):
    project = copy_project(tmp_path / "proj")
    photos = tmp_path / "one"
    (photos / "gravel").mkdir(parents=True)
    cv2.imwrite(str(photos / "gravel" / "a.png"), np.zeros((20, 20, 3), np.uint8))
    proc = run(["roadsense", "images", "preset=tiny", f"data.source={photos}",
                "control.route=[{road:gravel,length_m:10}]"], project, check=False)
    assert proc.returncode == 2 and "a recogniser needs at least 2" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
