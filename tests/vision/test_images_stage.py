"""The images stage through the CLI with a folder of the user's own photos."""

import cv2
import numpy as np

from tests.conftest import copy_project, run


def _folder(root, bad=False):
    rng = np.random.default_rng(0)
    for cls in ("dry", "wet", "snow"):
        (root / cls).mkdir(parents=True)
        for k in range(4):
            cv2.imwrite(str(root / cls / f"{k}.png"), rng.integers(0, 255, (40 + k, 50, 3), dtype=np.uint8))
    if bad:
        (root / "wet" / "broken.jpg").write_bytes(b"not an image")
    return root


def test_folder_source_with_a_corrupt_file(tmp_path):
    project = copy_project(tmp_path / "proj")
    photos = _folder(tmp_path / "photos", bad=True)
    proc = run(["roadsense", "images", "preset=tiny", f"data.source={photos}"], project, check=False)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "broken.jpg" in proc.stderr
    assert not (project / "data/originals").exists()
    proc = run(["roadsense", "images", "preset=tiny", f"data.source={photos}", "data.skip_bad_files=true"], project)
    assert "skipped unreadable image" in proc.stdout and "broken.jpg" in proc.stdout
    meta = (project / "data/originals/meta.json").read_text()
    assert '"classes": [\n    "dry",\n    "snow",\n    "wet"\n  ]' in meta
    assert np.load(project / "data/originals/images.npy").shape == (12, 32, 32, 3)


def test_one_class_folder_is_refused(tmp_path):
    project = copy_project(tmp_path / "proj")
    photos = tmp_path / "one"
    (photos / "dry").mkdir(parents=True)
    cv2.imwrite(str(photos / "dry" / "a.png"), np.zeros((8, 8, 3), np.uint8))
    proc = run(["roadsense", "images", "preset=tiny", f"data.source={photos}"], project, check=False)
    assert proc.returncode == 2 and str(photos) in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
