"""A photo folder's manifest: every image's relative path, size and content hash, as one JSON file.

Snakemake decides reruns by file modification times, and a folder's own mtime does not change when a
photo in a class sub-folder is replaced; so the Snakefile refreshes one manifest per folder when it is
parsed and the stages that read the folder depend on the manifest, which is rewritten only when its
content changes (added, replaced, deleted or renamed photos; `touch` alone changes nothing). DVC
hashes a folder dependency itself and needs none of this.

Hashes are cached per file by (size, mtime_ns, inode) next to the manifest, so an unchanged folder of
10 000 photos costs one stat per file (benchmarks/manifest_speed.py).
"""

from __future__ import annotations

import hashlib
import json
import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from . import repo_root
from .io import file_sha256, write_if_changed, write_text
from .sources import listing, resolve

MANIFEST_DIR = "data/manifests"


def manifest_path(entry: str) -> str:
    """Where the manifest of folder `entry` (as written in the config) lives, relative to the repo root."""
    root = resolve(entry).resolve()
    tag = hashlib.sha256(str(root).encode()).hexdigest()[:10]
    return f"{MANIFEST_DIR}/{root.name}-{tag}.json"


def build(root: Path, cache_file: Path | None = None) -> list[list]:
    """[[relative path, size, sha256], ...] sorted by path; reuses cached hashes of unchanged files."""
    files = listing(root)
    cache = {}
    if cache_file is not None and cache_file.is_file():
        try:
            cache = json.loads(cache_file.read_text())
        except ValueError:
            cache = {}
    rows, todo = {}, []
    stats = {}
    for p in files:
        rel = p.relative_to(root).as_posix()
        st = p.stat()
        stats[rel] = [st.st_size, st.st_mtime_ns, st.st_ino]
        hit = cache.get(rel)
        if hit and hit[:3] == stats[rel]:
            rows[rel] = hit[3]
        else:
            todo.append((rel, p))
    # hashlib releases the GIL on large buffers: threads overlap reading and hashing
    with ThreadPoolExecutor(max_workers=min(8, (os.cpu_count() or 2) * 2)) as pool:
        for (rel, _), digest in zip(todo, pool.map(lambda item: file_sha256(item[1]), todo)):
            rows[rel] = digest
    if cache_file is not None and (todo or len(cache) != len(rows)):
        write_text(cache_file, json.dumps({rel: [*stats[rel], rows[rel]] for rel in rows}))
    return [[rel, stats[rel][0], rows[rel]] for rel in sorted(rows)]


def refresh(entry: str) -> bool:
    """Rewrite folder `entry`'s manifest if its content changed; True when it did."""
    out = repo_root() / manifest_path(entry)
    cache = out.parent / ".cache" / out.name
    text = json.dumps({"folder": entry, "files": build(resolve(entry), cache)}, indent=0) + "\n"
    return write_if_changed(out, text)

