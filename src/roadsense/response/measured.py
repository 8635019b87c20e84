"""Measured car signals from a CSV (time_s, body_accel_m_s2[, wheel_accel_m_s2, deflection_m], speed_m_s): read,
checked (each fault one line naming the file and what was expected), and put on the recogniser's uniform grid."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy import signal as sps

from ..io import InputError, read_columns
from . import features as F

COLUMNS = {"body_accel": "body_accel_m_s2", "wheel_accel": "wheel_accel_m_s2", "deflection": "deflection_m"}
MIN_SPEED_M_S = 1.0   # a window slower than this on average is the car standing: no road under the sensors to read


def read_signals(path: str | Path, signals: list[str], fs: float, window_s: float) -> tuple[np.ndarray, float]:
    """The used signals and speed, shape (len(signals) + 1, samples) at fs from the file's first time, and that time."""
    need = ["time_s", *(COLUMNS[s] for s in signals), "speed_m_s"]
    data = read_columns(path, need, f"a CSV of car signals (the recogniser reads {', '.join(need)}: response.signals "
                                    f"= {list(signals)}; a model trained on fewer signals needs fewer columns)")
    t = data["time_s"]
    dt = np.diff(t)
    if len(t) < 2 or np.any(dt <= 0):
        row = int(np.argmax(dt <= 0)) + 3 if len(t) >= 2 else 2
        raise InputError(f"{path}: time_s must increase from row to row (row {row} does not)")
    step = float(np.median(dt))
    rate = 1.0 / step
    if rate < 0.99 * fs:
        raise InputError(f"{path}: sampled at {rate:.4g} Hz; the recogniser needs at least {fs:g} Hz "
                         f"(response.sample_rate_hz: its band powers reach {F.bands(fs)[-1][1]:g} Hz)")
    gap = int(np.argmax(dt))
    if dt[gap] > 3.0 * step:
        raise InputError(f"{path}: a gap of {dt[gap]:.4g} s in time_s at row {gap + 3} (sampled every {step:.4g} s "
                         "otherwise); split the file at the gap")
    speed = data["speed_m_s"]
    if np.any(speed <= -MIN_SPEED_M_S):   # a standing car's sensor may read a little below 0: that is standing
        row = int(np.argmax(speed <= -MIN_SPEED_M_S)) + 2
        raise InputError(f"{path}: speed_m_s is {speed[row - 2]:g} at row {row}; expected the car's speed, 0 or more "
                         "(is its sign flipped?)")
    need_s = F.WARMUP_S + window_s
    if t[-1] - t[0] < need_s:
        raise InputError(f"{path}: {t[-1] - t[0]:.3g} s of signal; one window needs {need_s:g} s "
                         f"({F.WARMUP_S:g} s of filter start-up + response.window_s)")
    grid = t[0] + np.arange(int(np.floor((t[-1] - t[0]) * fs + 1e-3)) + 1) / fs   # (t's rounding: keep the last sample)
    out = []
    for c in need[1:]:
        x = data[c]
        if rate > 1.01 * fs:   # anti-alias before the grid takes every (rate / fs)-th sample's worth
            x = sps.sosfiltfilt(sps.butter(8, 0.4 * fs, fs=rate, output="sos"), x)
        out.append(np.interp(grid, t, x))
    return np.stack(out), float(t[0])
