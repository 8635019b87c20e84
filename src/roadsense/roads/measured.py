"""Measured road profiles from CSV (columns distance_m, elevation_m)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import InputError, read_columns

COLUMNS = ("distance_m", "elevation_m")


def read_profile(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Distance and elevation arrays, checked: both columns, numeric, no NaN, >= 2 points,
    strictly increasing distance. Any problem is a one-line InputError naming the file."""
    data = read_columns(path, COLUMNS, "a road profile CSV")
    step = np.diff(data["distance_m"])
    if (step <= 0).any():
        row = int(np.flatnonzero(step <= 0)[0]) + 2
        raise InputError(f"{path}: distance_m must be strictly increasing; it is not at data row {row}")
    return data["distance_m"], data["elevation_m"]


SEAM_SHARE = 0.1  # of a repeated section, cross-faded into the next copy
MIN_POINTS = 22   # a floor on the points a measured road is made of (fewer describe no surface)
ISO_H_UPPER_M3 = 524288e-6   # ISO 8608's roughest class (H) ends at Gd(n0) = 2 x its 262144e-6 m^3


def prepared(distance: np.ndarray, elevation: np.ndarray, path, band: tuple[float, float]) -> tuple[np.ndarray, float]:
    """A measured profile made fit to drive and to fit a PSD to, or a one-line error: its points dense enough for
    the ISO 8608 band (at least two per shortest wavelength: a coarser survey has lost the roughness the band fit
    and the car read, and one in millimetres reads as a survey every few metres), and at least MIN_POINTS; its
    linear trend (the grade) removed, as ISO 8608's analysis removes it: a constant grade does not move a quarter
    car, but it dominates a PSD. Returns the detrended elevation and the grade removed (rise / run)."""
    step = float(np.median(np.diff(distance)))
    finest = 1.0 / (2.0 * band[1])
    if step > finest * (1 + 1e-9):
        raise InputError(f"{path}: points every {step:.3g} m (median); the ISO 8608 band up to {band[1]:g} cycles/m "
                         f"needs them every {finest:.3g} m or closer (iso8608.band_cycles_per_m; is distance_m in m?)")
    if len(distance) < MIN_POINTS:
        raise InputError(f"{path}: {len(distance)} points; a road needs at least {MIN_POINTS}")
    grade, offset = np.polyfit(distance, elevation, 1)
    return elevation - (grade * distance + offset), float(grade)


def check_roughness(gd_n0_m3: float, path) -> None:
    """Refuses a profile rougher than ISO 8608's roughest class, H: heights in mm or cm, not m."""
    if gd_n0_m3 > ISO_H_UPPER_M3:
        raise InputError(f"{path}: roughness Gd(n0) = {gd_n0_m3:.3g} m^3, beyond ISO 8608's roughest class (H, up to "
                         f"{ISO_H_UPPER_M3:g} m^3); is elevation_m in m (not mm or cm)?")


def covers(distance: np.ndarray, dx_m: float, length_m: float) -> bool:
    """Whether the profile reaches length_m, to within one sample (else `resample` refuses or tiles it)."""
    return distance[-1] - distance[0] + 1e-9 >= length_m - dx_m


def resample(distance: np.ndarray, elevation: np.ndarray, dx_m: float, length_m: float,
             path: str | Path = "profile", repeat: bool = False) -> np.ndarray:
    """Elevation every dx_m over [0, length_m) from the start of the profile (linear interpolation); a shorter
    profile is an error, or with `repeat` tiled (`tile`)."""
    covered = distance[-1] - distance[0]
    n = int(round(length_m / dx_m))
    if not covers(distance, dx_m, length_m):
        if not repeat:
            raise InputError(f"{path}: profile covers {covered:.2f} m but the road needs length_m = {length_m} m "
                             "(repeat: true tiles a shorter section)")
        return tile(np.interp(distance[0] + np.arange(int(covered / dx_m + 1e-9) + 1) * dx_m, distance, elevation),
                    n, path)
    return np.interp(distance[0] + np.arange(n) * dx_m, distance, elevation)


def tile(section: np.ndarray, n: int, path: str | Path = "profile") -> np.ndarray:
    """`n` samples of `section` (evenly spaced) repeated. Detrended first, so that the copies meet at one height and
    grade (a grade does not move a quarter car); each seam cross-fades the end of one copy into the start of the
    next over SEAM_SHARE of the section, with weights cos(pi/2 s), sin(pi/2 s), s = sin^2 of a quarter turn: their
    squares sum to 1 (the roughness of uncorrelated ends is kept) and their slopes are 0 at both ends of the seam,
    so height and slope run on without a step or a kink where a plain copy would jump."""
    m = len(section)
    blend = max(2, int(round(SEAM_SHARE * m)))
    if m < 2 * blend + 2:
        raise InputError(f"{path}: a section of {m} samples is too short to repeat (needs {2 * blend + 2})")
    x = np.arange(m, dtype=float)
    h = section - np.polyval(np.polyfit(x, section, 1), x)
    s = np.sin((np.arange(blend) + 0.5) / blend * np.pi / 2) ** 2
    fade_in, fade_out = np.sin(np.pi / 2 * s), np.cos(np.pi / 2 * s)
    period = m - blend
    out = np.zeros(n + m)
    for start in range(0, n, period):
        w = np.ones(m)
        if start:
            w[:blend] = fade_in
        w[-blend:] = fade_out
        out[start:start + m] += w * h
    return out[:n]
