"""What predict-response's 'unlike every training window' check (response/features.unseen) marks, on a project where
the `response` stage has run: how often it fires on the drives it should pass, and what it catches.

    python benchmarks/response_unseen.py --project /tmp/r

Prints, with the project's trained recogniser (results/response/model.pt):
- the validation and test windows of its own drives marked (false alarms: should be none);
- test drives driven again at a constant damper current (--currents): the share of their windows marked;
- the same test drives with a column in other units (deflection in mm; one or both accelerations in g);
- ISO 8608 profiles driven at --speed: the roughest class's Gd(n0) x --rough-factors (1 is a trained road), and
  classes A-C: windows marked and the roads read.
Reads only the project's results; writes nothing.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

from roadsense import config, paths
from roadsense.response import features as F
from roadsense.response import signals as S
from roadsense.response import study
from roadsense.roads import iso8608, profile
from roadsense.stages import predict_response as P
from roadsense.stages import response as stage


def windows(cfg, sig: np.ndarray, fs: float, w: float) -> np.ndarray:
    return F.windows_of(sig, fs, w, w, list(range(len(cfg.response.signals))))[0]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--project", type=Path, default=Path("."), help="a project where the response stage has run")
    ap.add_argument("--currents", default="0.3,0.5,1.0,2.0", help="constant damper currents, A")
    ap.add_argument("--rough-factors", default="1,4,16", help="x the roughest class's Gd(n0)")
    ap.add_argument("--speed", type=float, default=15.0, help="profile speed, m/s")
    ap.add_argument("--every", type=int, default=8, help="every n-th test drive is driven again")
    ap.add_argument("overrides", nargs="*", help="the params overrides the project's run used")
    args = ap.parse_args()
    os.chdir(args.project)
    cfg = config.load(args.overrides)
    ckpt = P.load(paths.RESPONSE_MODEL)
    t, fs, w = ckpt["typical"], ckpt["sample_rate_hz"], ckpt["window_s"]
    drives, sig = stage.load_drives()
    names = stage.classes(cfg)
    for split in ("val", "test"):
        far = F.unseen(study.windows(cfg, drives, sig, names, split, w).feats, t)[0]
        print(f"{split} windows of the drives marked: {int(far.sum())} of {len(far)}", flush=True)

    test = [j for j, d in enumerate(drives) if d.split == "test"][::args.every]
    for amps in map(float, args.currents.split(",")):
        shares = []
        for j in test:
            s = S.simulate(cfg, drives[j], np.array([amps]))
            shares.append(F.unseen(windows(cfg, np.stack([s[n] for n in cfg.response.signals] + [s["speed"]]), fs, w),
                                   t)[0].mean())
        print(f"{len(test)} test drives at a constant {amps:g} A: {np.mean(shares):.1%} of the windows marked", flush=True)

    units = {"deflection in mm": ("deflection", 1000.0), "body_accel in g": ("body_accel", 1 / 9.81),
             "both accelerations in g": ("accel", 1 / 9.81)}
    for label, (which, scale) in units.items():
        rows = [k for k, n in enumerate(cfg.response.signals) if which in n]
        if not rows:
            continue
        marked, named = [], set()
        for j in test:
            x = sig[j][[*[S.SIGNALS.index(n) for n in cfg.response.signals], -1]].astype(np.float64)
            x[rows] *= scale
            far, odd, side = F.unseen(windows(cfg, x, fs, w), t)
            marked.append(far.mean())
            named.add(odd or side or "-")
        print(f"{label}: {np.mean(marked):.1%} of the windows marked; named {sorted(named)}", flush=True)

    iso, dt = cfg.iso8608, cfg.simulation.dt_s
    roughest = max(iso.gd_n0_m3, key=iso.gd_n0_m3.get)
    cases = [(f"class {c}", iso.gd_n0_m3[c]) for c in sorted(iso.gd_n0_m3) if c != roughest]
    cases += [(f"{float(f):g} x class {roughest}", iso.gd_n0_m3[roughest] * float(f)) for f in args.rough_factors.split(",")]
    used = list(cfg.response.signals)
    for label, gd in cases:
        d, z = iso8608.synthesize(300.0, 0.05, gd, iso.band_cycles_per_m, 11)
        road_half = profile.time_signal(d, z, args.speed, dt)
        s = S.sense(cfg, road_half, args.speed, np.full((len(road_half) - 1) // 2, 0.1), cfg.response.seed)
        frame = P.classify(ckpt, np.stack([s[n] for n in used] + [s["speed"]]), cfg.simulation.settle_s)
        reads = frame["predicted"].value_counts().to_dict()
        print(f"{label} at {args.speed:g} m/s, 0.1 A: {int(frame['unseen'].sum())} of {len(frame)} windows marked "
              f"({frame.attrs.get('side') or frame.attrs.get('odd_signal') or '-'}); read as {reads}", flush=True)


if __name__ == "__main__":
    main()
