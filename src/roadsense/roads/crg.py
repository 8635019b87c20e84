"""Measured road surfaces in ASAM OpenCRG files (`.crg`), read with pyopencrg (the optional `crg` extra): the long
section under one wheel track, as distance and elevation like a road CSV (roads/measured.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import InputError

INSTALL = "pip install pyopencrg==0.2.2 (the optional extra: pip install -e '.[crg]')"


def read_profile(path: str | Path, lateral_m: float, key: str = "crg") -> tuple[np.ndarray, np.ndarray]:
    """Distance along the reference line from its start, and the absolute elevation there (slope and banking
    included: what a simulator drives) at lateral offset `lateral_m` (OpenCRG's v, positive to the left), with the
    file's modifiers applied. Any problem is a one-line InputError naming the file (and `key`, the param)."""
    try:
        import pyopencrg
    except ImportError:
        raise InputError(f"{key}: reading {path} needs pyopencrg, which is not installed: {INSTALL}") from None
    if not Path(path).is_file():
        raise InputError(f"{key}: {path} is not a file (expected an OpenCRG .crg road)")
    try:
        road = pyopencrg.read(str(path), apply_mods=True)
        lo, hi = float(np.min(road.v)), float(np.max(road.v))
        if not lo <= lateral_m <= hi:
            raise InputError(f"{path}: the wheel track's lateral offset {lateral_m:g} m ({key}_lateral_m) is outside "
                             f"the road's data, v from {lo:g} to {hi:g} m")
        u, z = road.long_section(v=lateral_m)
    except InputError:
        raise
    except Exception as exc:  # pyopencrg's format and check errors: one line, the file named
        msg = " ".join(str(exc).split())
        raise InputError(msg if str(path) in msg else f"{path}: {msg}") from None
    u, z = np.asarray(u, dtype=float), np.asarray(z, dtype=float)
    if len(u) < 2 or not np.isfinite(z).all():
        raise InputError(f"{path}: the long section at v = {lateral_m:g} m has "
                         + ("fewer than 2 points" if len(u) < 2 else f"{int((~np.isfinite(z)).sum())} missing heights"))
    return u - u[0], z
