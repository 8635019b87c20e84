"""Atomic writes and small readers/writers: a crashed stage never leaves a file that looks complete."""

from __future__ import annotations

import contextlib
import glob
import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Iterator


class InputError(Exception):
    """Bad user input (file or param). The CLI prints it as one line and exits non-zero."""


TEMP_TAG = ".tmp-"  # temp names are ".<target name>.tmp-<random><suffix>", next to the target


def one_line(exc: BaseException, limit: int | None = None) -> str:
    """An exception's message on one line (for one-line errors and warnings), cut to `limit` characters."""
    return " ".join(str(exc).split())[:limit]


def _temp_glob(path: Path) -> str:
    return f".{glob.escape(path.name)}{TEMP_TAG}*"


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temp path in the target's folder; rename it onto `path` only if the block succeeds.

    Works for files and folders (the block may create either at the yielded path). A replaced folder
    is first renamed to a temp name, so a kill at any point leaves the old folder whole, the new one
    whole, or none (and temps that `remove_stale_temps` clears).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temps(path)
    tmp = _new_temp(path, suffix)
    try:
        yield tmp
        if path.is_dir() and not path.is_symlink():
            old = _new_temp(path, ".old")
            os.replace(path, old)
            os.replace(tmp, path)
            shutil.rmtree(old)
        else:
            os.replace(tmp, path)
    finally:
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
        elif tmp.exists():
            tmp.unlink()


def _new_temp(path: Path, suffix: str | None) -> Path:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}{TEMP_TAG}", suffix=suffix or path.suffix or ".tmp", dir=path.parent)
    os.close(fd)
    os.unlink(tmp)  # the caller creates the file or folder itself
    return Path(tmp)


@contextlib.contextmanager
def out_folder(path: str | os.PathLike, option: str) -> Iterator[Path]:
    """A command's output folder (`option`: how the user named it, for the errors): a file there, or a folder that
    cannot be made, is a one-line error before any work; made here, it is removed again if still empty when the
    block raises, so a refused run leaves the disk as it was."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"{option} {path}: is a file; a folder is expected")
    made = not path.exists()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(f"{option} {path}: cannot be made ({e.strerror})") from None
    if not os.access(path, os.W_OK):
        raise InputError(f"{option} {path}: not writable")
    try:
        yield path
    except BaseException:
        if made and path.is_dir() and not any(path.iterdir()):
            path.rmdir()
        raise


def remove_stale_temps(path: str | os.PathLike) -> list[Path]:
    """Delete the temps that atomic_path(path) left behind when its process was killed (kill -9, power
    loss): at paper size a shard folder's temp is GBs. Only the writer of `path` may call this."""
    path = Path(path)
    stale = sorted(path.parent.glob(_temp_glob(path))) if path.parent.is_dir() else []
    for tmp in stale:
        if tmp.is_dir() and not tmp.is_symlink():
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            tmp.unlink(missing_ok=True)
    return stale


def write_text(path: str | os.PathLike, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_if_changed(path: str | os.PathLike, text: str) -> bool:
    """write_text unless the file already holds `text` (its mtime is what Snakemake and DVC compare); True if written."""
    path = Path(path)
    if path.is_file() and path.read_text() == text:
        return False
    write_text(path, text)
    return True


def write_json(path: str | os.PathLike, obj: Any) -> None:
    write_text(path, json.dumps(obj, indent=2, sort_keys=True, default=_json_default) + "\n")


def read_json(path: str | os.PathLike) -> Any:
    return json.loads(Path(path).read_text())


def write_csv(path: str | os.PathLike, frame) -> None:
    """Write a pandas DataFrame atomically (no index column)."""
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, index=False)


def save_figure(path: str | os.PathLike, fig) -> None:
    """Save a matplotlib figure atomically and close it."""
    import matplotlib.pyplot as plt

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=fig.dpi, format=Path(path).suffix.lstrip(".") or "png")
    plt.close(fig)


def file_sha256(path: str | os.PathLike) -> str:
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


def sha256_of(obj: Any) -> str:
    """Stable hash of a JSON-able object (used for params hashes)."""
    blob = json.dumps(obj, sort_keys=True, default=_json_default).encode()
    return hashlib.sha256(blob).hexdigest()


def _json_default(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON-serialisable: {type(o).__name__}")


def read_columns(path: str | os.PathLike, columns, what: str, min_rows: int = 2) -> dict:
    """The named columns of a CSV as float arrays, checked: the file, the columns, at least min_rows rows, every
    value a number. Each problem is a one-line InputError naming the file (`what`: what the file should be)."""
    import numpy as np
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: {'a folder' if path.is_dir() else 'no such file'} (expected {what})")
    try:
        frame = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a readable CSV ({one_line(exc)})") from None
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}; expected columns {', '.join(columns)}, "
                         f"found {', '.join(map(str, frame.columns)) or 'none'}")
    if len(frame) < min_rows:
        raise InputError(f"{path}: {len(frame)} data row(s); {what} needs at least {min_rows} points")
    data = {}
    for col in columns:
        values = pd.to_numeric(frame[col], errors="coerce").to_numpy(dtype=float)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise InputError(f"{path}: column {col} has a missing or non-numeric value at data row {bad[0] + 1}")
        data[col] = values
    return data
