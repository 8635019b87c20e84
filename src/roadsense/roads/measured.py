"""Measured road profiles from CSV (columns distance_m, elevation_m)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..io import InputError, one_line

COLUMNS = ("distance_m", "elevation_m")


def read_profile(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Distance and elevation arrays, checked: both columns, numeric, no NaN, >= 2 points,
    strictly increasing distance. Any problem is a one-line InputError naming the file."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: road profile CSV not found")
    try:
        frame = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a readable CSV ({one_line(exc)})") from None
    missing = [c for c in COLUMNS if c not in frame.columns]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}; expected columns {', '.join(COLUMNS)}, "
                         f"found {', '.join(map(str, frame.columns)) or 'none'}")
    if len(frame) < 2:
        raise InputError(f"{path}: {len(frame)} data row(s); a road profile needs at least 2 points")
    data = {}
    for col in COLUMNS:
        values = pd.to_numeric(frame[col], errors="coerce").to_numpy(dtype=float)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise InputError(f"{path}: column {col} has a missing or non-numeric value at data row {bad[0] + 1}")
        data[col] = values
    step = np.diff(data["distance_m"])
    if (step <= 0).any():
        row = int(np.flatnonzero(step <= 0)[0]) + 2
        raise InputError(f"{path}: distance_m must be strictly increasing; it is not at data row {row}")
    return data["distance_m"], data["elevation_m"]


def resample(distance: np.ndarray, elevation: np.ndarray, dx_m: float, length_m: float,
             path: str | Path = "profile") -> np.ndarray:
    """Elevation every dx_m over [0, length_m) from the start of the profile (linear interpolation)."""
    covered = distance[-1] - distance[0]
    if covered + 1e-9 < length_m - dx_m:
        raise InputError(f"{path}: profile covers {covered:.2f} m but the road needs length_m = {length_m} m")
    x = distance[0] + np.arange(int(round(length_m / dx_m))) * dx_m
    return np.interp(x, distance, elevation)
