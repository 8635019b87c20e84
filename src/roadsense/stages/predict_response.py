"""`roadsense predict-response`: the trained response recogniser on the user's own input, measured car signals
(--signals FILE) or a road profile driven through the car (--profile FILE --speed V): per window the road's
calibrated probabilities, written with a figure to --out."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .. import paths
from ..io import InputError, out_folder, write_csv
from ..response import features as F
from ..response import measured
from .. import calibration as C
from ..response import models as M
from ..response.signals import sense


CHECKPOINT_KEYS = ("kind", "signals", "sample_rate_hz", "window_s", "classes", "temperature")


def load(path: str = paths.RESPONSE_MODEL) -> dict:
    import torch

    if not Path(path).is_file():
        how = (f"run `snakemake -j2 {path}` or `dvc repro response`" if str(path) == paths.RESPONSE_MODEL
               else "--model takes a model.pt of the response stage")
        raise InputError(f"{path}: no trained response recogniser; {how}")
    try:
        ckpt = torch.load(path, weights_only=False)
    except Exception as exc:   # not a torch file at all (a CSV, a truncated download)
        raise InputError(f"{path}: not a response recogniser of roadsense ({type(exc).__name__})") from None
    if not isinstance(ckpt, dict) or any(k not in ckpt for k in CHECKPOINT_KEYS):
        raise InputError(f"{path}: not a response recogniser of roadsense (a model.pt of the response stage has "
                         f"{', '.join(CHECKPOINT_KEYS)}; the camera's model is results/classifier/model.pt)")
    return ckpt


def classify(ckpt: dict, sig: np.ndarray, t0: float) -> pd.DataFrame:
    """Per disjoint window of sig ((signals + speed, samples) at the model's rate): its time, mean speed, the
    calibrated probabilities, the prediction (none while the car stands), and `unseen`: unlike every training
    window (features.unseen; the prediction there is an extrapolation)."""
    fs, w, classes = ckpt["sample_rate_hz"], ckpt["window_s"], ckpt["classes"]
    feats, raw, starts = F.windows_of(sig, fs, w, w, list(range(len(ckpt["signals"]))))
    model = M.from_checkpoint(ckpt)
    prob = C.softmax(M.logits(model, feats if ckpt["kind"] == "linear" else raw), ckpt["temperature"])
    speed = raw[:, -1].mean(axis=1)
    moving = speed >= measured.MIN_SPEED_M_S
    frame = pd.DataFrame({"start_s": t0 + starts / fs, "end_s": t0 + starts / fs + w, "speed_m_s": speed,
                          "predicted": np.where(moving, np.array(classes)[prob.argmax(1)], "")})
    for k, c in enumerate(classes):
        frame[f"p_{c}"] = np.where(moving, prob[:, k], np.nan)
    if "typical" in ckpt and len(feats):   # (older checkpoints do not say)
        far, odd, side = F.unseen(feats, ckpt["typical"])
        frame["unseen"] = far & moving
        frame.attrs["odd_signal"], frame.attrs["side"] = odd, side
    return frame


def unseen_note(frame: pd.DataFrame) -> str | None:
    """One line when windows are unlike every training window: how many, and the signal that makes them so."""
    if "unseen" not in frame or not frame["unseen"].any():
        return None
    odd, side = frame.attrs.get("odd_signal"), frame.attrs.get("side")
    if odd:
        which = (f"{odd} disagrees with the other signals (it alone leaves what training saw): check the units of "
                 f"{measured.COLUMNS[odd]}, or of the others")
    elif side:
        rough, most = ("rougher", "roughest") if side == "above" else ("smoother", "smoothest")
        which = (f"their band powers lie {side} every training window's (a road {rough} than every trained road "
                 f"reads as the {most} one; or signals in other units)")
    else:
        which = "check the units (m/s^2, m), the damper current and the sensors"
    return (f"predict-response: {int(frame['unseen'].sum())} of {len(frame)} window(s) are unlike every training "
            f"window, so their predictions are extrapolations: {which}")


def run(cfg, signals_csv: str | None, profile_csv: str | None, speed_m_s: float | None, current_a: float,
        out: str, model: str = paths.RESPONSE_MODEL) -> None:
    with out_folder(out, "predict-response: --out") as out_dir:
        _run(cfg, signals_csv, profile_csv, speed_m_s, current_a, out_dir, model)


def _run(cfg, signals_csv, profile_csv, speed_m_s, current_a, out_dir: Path, model) -> None:
    from ..plots import response as plots  # lazy: matplotlib

    ckpt = load(model)
    used, fs = ckpt["signals"], ckpt["sample_rate_hz"]
    if signals_csv:
        sig, t0 = measured.read_signals(signals_csv, used, fs, ckpt["window_s"])
        source = signals_csv
    else:
        sig, t0 = _drive(cfg, profile_csv, speed_m_s, current_a, used, ckpt)
        source = f"{profile_csv} at {speed_m_s:g} m/s, {current_a:g} A"
        write_csv(out_dir / "signals.csv", pd.DataFrame(
            {"time_s": t0 + np.arange(sig.shape[1]) / fs, **{measured.COLUMNS[s]: sig[j] for j, s in enumerate(used)},
             "speed_m_s": sig[-1]}))
    frame = classify(ckpt, sig, t0)
    write_csv(out_dir / "predictions.csv", frame)
    stale = out_dir / "signals.csv"      # an earlier --profile run's, not these signals (unless they are its own)
    if signals_csv and stale.resolve() != Path(signals_csv).resolve():
        stale.unlink(missing_ok=True)
    plots.measured(sig, t0, fs, used, frame, ckpt["classes"], source, out_dir / "predictions.png")
    lo, hi = ckpt.get("speed_range_m_s", (0.0, np.inf))     # (older checkpoints do not say)
    outside = int(((frame["speed_m_s"] >= measured.MIN_SPEED_M_S)
                   & ((frame["speed_m_s"] < 0.9 * lo) | (frame["speed_m_s"] > 1.1 * hi))).sum())
    if outside:
        print(f"predict-response: {outside} window(s) at speeds outside the {lo:g}-{hi:g} m/s the recogniser was "
              "trained on: read with care (is speed_m_s in m/s, not km/h?)")
    note = unseen_note(frame)
    if note:
        print(note)
    counts = frame["predicted"].replace("", "standing").value_counts()
    print(f"predict-response: {len(frame)} windows of {ckpt['window_s']:g} s from {source}: "
          + ", ".join(f"{k} {v}" for k, v in counts.items()) + f"; {out_dir / 'predictions.csv'}")


def _drive(cfg, profile_csv: str, speed_m_s: float | None, current_a: float, used: list[str], ckpt: dict):
    from ..roads import measured as road_csv
    from ..roads import profile

    if speed_m_s is None or not np.isfinite(speed_m_s) or speed_m_s < measured.MIN_SPEED_M_S:
        raise InputError(f"--profile needs --speed (m/s, a number of at least {measured.MIN_SPEED_M_S:g}: slower is "
                         "the car standing): the speed the profile is driven at")
    if not 0.0 <= current_a <= 2.0:
        raise InputError(f"--current {current_a:g}: the MR damper takes 0-2 A")
    lo, hi = ckpt.get("current_range_a", (0.0, 2.0))     # (older checkpoints do not say)
    if not lo - 0.05 <= current_a <= hi + 0.05:
        print(f"predict-response: --current {current_a:g} A is outside the {lo:.3g}-{hi:.3g} A the recogniser's drives "
              "switched between (the roads' GA currents): the damper moves the band powers as much as a road class "
              "does, so read the predictions with care")
    if cfg.response.sample_rate_hz != ckpt["sample_rate_hz"]:
        raise InputError(f"response.sample_rate_hz = {cfg.response.sample_rate_hz:g} but the trained recogniser reads "
                         f"{ckpt['sample_rate_hz']:g} Hz: rerun the response stages")
    dist, elev = road_csv.read_profile(profile_csv)
    elev, _ = road_csv.prepared(dist, elev, profile_csv, cfg.iso8608.band_cycles_per_m)
    road_half = profile.time_signal(dist, elev, speed_m_s, cfg.simulation.dt_s)
    need_s = cfg.simulation.settle_s + F.WARMUP_S + ckpt["window_s"]
    if (len(road_half) - 1) / 2 * cfg.simulation.dt_s < need_s:
        raise InputError(f"{profile_csv}: {dist[-1] - dist[0]:.3g} m is {(dist[-1] - dist[0]) / speed_m_s:.3g} s at "
                         f"{speed_m_s:g} m/s; one window needs {need_s:g} s (simulation.settle_s + 1 s of filter "
                         f"start-up + response.window_s): {need_s * speed_m_s:.3g} m (a road of the DAG can tile a shorter "
                         "section: repeat: true)")
    try:   # road_half is the profile every spacing_m(speed) (time_signal's half steps)
        gd = profile.fitted_gd_n0(cfg, road_half, profile.spacing_m(speed_m_s, cfg.simulation.dt_s))
    except ValueError:
        gd = None  # too short for a PSD inside the band: its roughness cannot be told, nor checked
    if gd is not None:
        road_csv.check_roughness(gd, profile_csv)
    n_steps = (len(road_half) - 1) // 2
    s = sense(cfg, road_half, speed_m_s, np.full(n_steps, current_a), cfg.response.seed)
    return np.stack([s[n] for n in used] + [s["speed"]]), cfg.simulation.settle_s
