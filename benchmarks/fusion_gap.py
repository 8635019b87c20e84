"""Where the fused filter's gap under a gate-passing corruption comes from: the `fusion` stage's weighting (read from
results/fusion/metrics.json, not refitted) rerun with an extra weight on the camera's frames from another failure
check, on the same validation routes (the fit's criterion of that one weighting) and reported routes:

  fitted      the stage's own filter (should reproduce results/fusion/summary.csv)
  oracle      told where the camera fails: its weight 0 inside the failing stretch (the response counted whole
              there), 1 elsewhere, under every condition: what a perfect failure check would give where the camera
              is the worse branch (its clean and mild-corruption rows drop a camera that still works)
  oracle+Ds   the same check D s late at both ends of the failing stretch (D = --delays): what a perfect check
              that needs D s of evidence to see the camera fail, and as long to see it back, would give
  conf@Q      the camera's own confidence: its running mean of the top probability over 2 s, full weight above the
              clean validation routes' Q quantile of it, falling linearly to 0 at their lowest (Q = --quantiles)
  tv@Ws,Q     the camera's disagreement with the response over the route rather than the frame: the total-variation
              distance between the running means (over W s, --tv-windows) of the camera's probabilities and of the
              response-only filter's posteriors; full weight up to the clean validation routes' Q quantile of it
              (--tv-quantiles), falling linearly to 0 at twice that

    python benchmarks/fusion_gap.py --project /tmp/r        # after `snakemake -j2 results/fusion/metrics.json` there

Prints per variant the fit's criterion, clean fused - camera, and fused - the better branch at its worst and at
--conditions. Reads only the project's results; writes nothing.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np
import pandas as pd

from roadsense import config, paths
from roadsense.fusion import route as fr
from roadsense.stages.fusion import inputs, summarise


def running_mean(x: np.ndarray, frames: float) -> np.ndarray:
    """(frames, K) exponential average over ~`frames` frames of the rows of x; a row with NaN (a gated frame, no
    response window yet) keeps the last value, NaN before the first."""
    out, cur, g = np.full(x.shape, np.nan), None, 1.0 / max(frames, 1.0)
    for i, row in enumerate(x):
        if not np.isnan(row).any():
            cur = row.copy() if cur is None else cur + g * (row - cur)
        if cur is not None:
            out[i] = cur
    return out


def as_it_comes(cam: np.ndarray) -> np.ndarray:
    """(frames, K): the camera's frames as they come, of its views (frames, views, K) (camera.mapped_view)."""
    return cam[:, 0] if cam.ndim == 3 else cam


def running_confidence(cam: np.ndarray, frames: float) -> np.ndarray:
    """(frames,) exponential average over ~`frames` frames of the camera's top probability (gated frames keep it)."""
    cam = as_it_comes(cam)
    top = np.where(np.isnan(cam).any(axis=1), np.nan, np.nan_to_num(cam).max(axis=1))
    return running_mean(top[:, None], frames)[:, 0]


def disagreement(cam: np.ndarray, ref: np.ndarray, frames: float) -> np.ndarray:
    """(frames,) total-variation distance between the running means of the camera's probabilities and of the
    response reference's posteriors."""
    return 0.5 * np.abs(running_mean(as_it_comes(cam), frames) - running_mean(ref, frames)).sum(axis=1)


def delayed(bad: np.ndarray, frames: int) -> np.ndarray:
    """(frames,) the failing-stretch mask `bad` seen `frames` frames late: on and off that much later."""
    out = np.zeros_like(bad)
    out[frames:] = bad[:len(bad) - frames] if frames else bad
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--project", type=Path, default=Path("."), help="a project where the fusion stage has run")
    ap.add_argument("--quantiles", default="0.10,0.05", help="conf@Q variants")
    ap.add_argument("--tv-windows", default="5,10", help="tv variants' averaging times, s")
    ap.add_argument("--tv-quantiles", default="0.5,0.75", help="tv variants' clean quantiles")
    ap.add_argument("--delays", default="", help="oracle+Ds variants' delays, s (e.g. 0.5,1,2)")
    ap.add_argument("--conditions", default="fog/2,fog/5,dirt/5,motion_blur/3,overexposure/1")
    ap.add_argument("overrides", nargs="*", help="the params overrides the project's run used")
    args = ap.parse_args()
    os.chdir(args.project)
    fitted = json.loads(Path(paths.FUSION_METRICS).read_text())
    cfg = config.load([*args.overrides, f"fusion.fit.response_evidence=[{fitted['fit.response_evidence']}]",
                       f"fusion.fit.trust_scale=[{fitted['fit.trust_scale'] if fitted['fit.trust_scale'] is not None else 'null'}]",
                       f"fusion.fit.agreement_s=[{fitted['fit.agreement_s']}]"])
    probs, val, labels, val_labels, classes, recognise, currents = inputs(cfg)
    window = 2.0 * cfg.control.frame_rate_hz
    drives, _, cams = fr.validation_drives(cfg, val, val_labels, classes, recognise, currents)
    clean_conf = np.concatenate([running_confidence(c, window)[d.scored] for c, d in zip(cams, drives)])

    def confidence(q):
        hi, lo = float(np.nanquantile(clean_conf, q)), float(np.nanmin(clean_conf))
        return lambda cam, d, photos: np.clip((np.nan_to_num(running_confidence(cam, window), nan=hi) - lo) / (hi - lo),
                                              0.0, 1.0)

    def route_level(window_s, q):
        frames = window_s * cfg.control.frame_rate_hz
        clean_tv = np.concatenate([disagreement(c, d.ref, frames)[d.scored] for c, d in zip(cams, drives)])
        lo = float(np.nanquantile(clean_tv, q))
        return lambda cam, d, photos: np.clip((2 * lo - np.nan_to_num(disagreement(cam, d.ref, frames), nan=0.0)) / lo,
                                              0.0, 1.0)

    variants = {"fitted": None, "oracle": lambda cam, d, photos: (~d.bad).astype(float)}
    variants |= {f"oracle+{dl}s": (lambda n: lambda cam, d, photos: (~delayed(d.bad, n)).astype(float))(
        int(round(float(dl) * cfg.control.frame_rate_hz))) for dl in filter(None, args.delays.split(","))}
    variants |= {f"conf@{q}": confidence(float(q)) for q in filter(None, args.quantiles.split(","))}
    variants |= {f"tv@{w}s,{q}": route_level(float(w), float(q)) for w in filter(None, args.tv_windows.split(","))
                 for q in filter(None, args.tv_quantiles.split(","))}
    wanted = args.conditions.split(",")
    for name, factor in variants.items():
        weighting, clean, rows = fr.fit(cfg, val, val_labels, classes, recognise, currents, factor=factor)
        summary = summarise(pd.DataFrame(fr.study(cfg, probs, labels, classes, recognise, currents, weighting, clean,
                                                  factor=factor)), cfg.verdict.confidence)
        fused = summary[summary["strategy"] == "fused"].set_index("camera")["vs_better"]
        failing = fused.drop("clean")
        shown = ", ".join(f"{c} {fused[c]:+.3f}" for c in wanted if c in fused.index)
        print(f"{name:10} fit criterion {rows[0]['criterion']:+.2f}; clean fused - camera {fused['clean']:+.4f}; "
              f"fused - better at worst {failing.min():+.3f} ({failing.idxmin()}); {shown}", flush=True)


if __name__ == "__main__":
    main()
