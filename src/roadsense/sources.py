"""Where the road images come from (`data.source`) and which road each image class is.

`data.source` is `synthetic`, a photo folder `<root>/<class>/<image>`, or a list of both kinds.
A folder's class names go through `data.class_roads` (unlisted names map to themselves) to a key
of `roads`, so `concrete/` can train the `cement` class without renaming anything. Only pathlib
here: the config validates against these listings on every load, before any work.
"""

from __future__ import annotations

from pathlib import Path

from . import repo_root

SYNTHETIC = "synthetic"
IMAGE_EXTS = (".png", ".jpg", ".jpeg", ".bmp")
MAP_HINT = ("map it in params.yaml's data.class_roads ({folder}: <road>), or on the command line with "
            "'++data.class_roads.{folder}=<road>'")


def as_list(source: str | list[str]) -> list[str]:
    return [source] if isinstance(source, str) else list(source)


def folders(source: str | list[str]) -> list[str]:
    """The folder entries of data.source, as written (relative paths are relative to the repo root)."""
    return [s for s in as_list(source) if s != SYNTHETIC]


def resolve(path: str | Path) -> Path:
    path = Path(path).expanduser()
    return path if path.is_absolute() else repo_root() / path


def class_dirs(root: Path) -> list[Path]:
    """Sorted, non-hidden sub-folders of `root` (the classes)."""
    return sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))


def image_files(folder: Path) -> list[Path]:
    """Sorted image files of one folder (hidden files and other types are ignored)."""
    return sorted(p for p in folder.iterdir()
                  if p.is_file() and not p.name.startswith(".") and p.suffix.lower() in IMAGE_EXTS)


def listing(root: Path) -> list[Path]:
    """Every photo of a folder a stage reads: <class>/<image>, plus loose photos at the top (predict)."""
    return image_files(root) + [p for d in class_dirs(root) for p in image_files(d)]


def road_of(class_name: str, class_roads: dict[str, str], roads) -> str:
    """The road a class folder's name stands for: its data.class_roads entry, else itself; an exact match first
    (entry, then road), then regardless of case (`Asphalt/`, `CONCRETE/`), because photo folders come named by
    people and cameras. A name that is no road comes back as it is (the caller says so)."""
    if class_name in class_roads:
        return class_roads[class_name]
    if class_name in roads:
        return class_name
    key = mapped_key(class_name, class_roads)
    road = class_roads[key] if key is not None else class_name
    return road if road in roads else {r.casefold(): r for r in roads}.get(road.casefold(), road)


def mapped_key(class_name: str, class_roads: dict[str, str]) -> str | None:
    """The data.class_roads key a class folder's name matches (exactly, else regardless of case), or None."""
    if class_name in class_roads:
        return class_name
    return next((k for k in class_roads if k.casefold() == class_name.casefold()), None)


def check(source: str | list[str], class_roads: dict[str, str], roads: list[str], needed: list[str]) -> None:
    """Raise ValueError (one line) when a source folder is missing, one of its classes maps to no road,
    or a road in `needed` (the route's) has no image class."""
    covered = set(roads) if SYNTHETIC in as_list(source) else set()
    for entry in folders(source):
        root = resolve(entry)
        if not root.is_dir():
            raise ValueError(f"data.source: '{entry}' is not a folder (expected '{SYNTHETIC}' or a folder "
                             "<root>/<class>/<image>)")
        for d in class_dirs(root):
            road = road_of(d.name, class_roads, roads)
            if road not in roads:
                via = f" (data.class_roads maps it to '{road}')" if mapped_key(d.name, class_roads) else ""
                raise ValueError(f"data.source: class folder '{d.name}' in {entry} maps to no road{via}; roads: "
                                 f"{', '.join(roads)} ({MAP_HINT.format(folder=d.name)})")
            covered.add(road)
    missing = [r for r in needed if r not in covered]
    if missing:
        raise ValueError(f"control.route needs road(s) {', '.join(missing)} but no image class of data.source maps "
                         f"to them (classes give: {', '.join(sorted(covered)) or 'none'}); add a class folder or map "
                         "one with data.class_roads")
