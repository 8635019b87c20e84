"""The photo-folder manifest Snakemake depends on: rewritten exactly when a photo's content changes."""

import json
import os

from roadsense import manifest
from roadsense.testing import write_photo_folder


def test_manifest_changes_exactly_when_content_does(tmp_path, monkeypatch):
    monkeypatch.setenv("ROADSENSE_ROOT", str(tmp_path))
    folder = write_photo_folder(tmp_path / "photos", names=("asphalt", "gravel"), per_class=2)
    entry = str(folder)
    out = tmp_path / manifest.manifest_path(entry)
    assert manifest.refresh(entry) and out.is_file()
    rows = json.loads(out.read_text())["files"]
    assert [r[0] for r in rows] == ["asphalt/0.png", "asphalt/1.jpg", "gravel/0.png", "gravel/1.jpg"]
    mtime = out.stat().st_mtime_ns
    os.utime(folder / "gravel/0.png")                          # touch: same content
    assert not manifest.refresh(entry) and out.stat().st_mtime_ns == mtime
    (folder / "gravel/0.png").write_bytes((folder / "asphalt/0.png").read_bytes())  # replaced
    assert manifest.refresh(entry)
    assert json.loads(out.read_text())["files"][2][2] == rows[0][2]   # the hash of the content now there
    (folder / "gravel/2.png").write_bytes(b"x")                 # added
    assert manifest.refresh(entry)
    (folder / "gravel/2.png").unlink()                          # deleted
    assert manifest.refresh(entry)
    (folder / "gravel/notes.txt").write_text("not a photo")     # not read by any stage
    assert not manifest.refresh(entry)


def test_cached_hash_is_not_trusted_when_size_or_mtime_differ(tmp_path, monkeypatch):
    monkeypatch.setenv("ROADSENSE_ROOT", str(tmp_path))
    folder = write_photo_folder(tmp_path / "photos", names=("asphalt", "gravel"), per_class=1)
    first = manifest.build(folder, tmp_path / "cache.json")
    photo = folder / "asphalt/0.png"
    st = photo.stat()
    photo.write_bytes(photo.read_bytes()[::-1])                 # same size, new content
    os.utime(photo, ns=(st.st_atime_ns, st.st_mtime_ns + 1))
    assert manifest.build(folder, tmp_path / "cache.json")[0][2] != first[0][2]
