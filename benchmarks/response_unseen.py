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
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from roadsense import config, paths
from roadsense.response import features as F
from roadsense.response import signals as S
from roadsense.response import study
from roadsense.roads import iso8608
from roadsense.stages import predict_response as P
from roadsense.stages import response as stage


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
    t, w, used = ckpt["typical"], ckpt["window_s"], list(ckpt["signals"])
    drives, sig = stage.load_drives()
    names = stage.classes(cfg)
    for split in ("val", "test"):
        far = F.unseen(study.windows(cfg, drives, sig, names, split, w).feats, t)[0]
        print(f"{split} windows of the drives marked: {int(far.sum())} of {len(far)}", flush=True)

    def measured(signals: dict) -> np.ndarray:   # (used signals + speed, samples), as read from a CSV
        return np.stack([signals[n] for n in used] + [signals["speed"]]).astype(np.float64)

    test = [j for j, d in enumerate(drives) if d.split == "test"][::args.every]
    for amps in map(float, args.currents.split(",")):
        shares = [P.classify(ckpt, measured(S.simulate(cfg, drives[j], np.array([amps]))), 0.0)["unseen"].mean()
                  for j in test]
        print(f"{len(test)} test drives at a constant {amps:g} A: {np.mean(shares):.1%} of the windows marked", flush=True)

    units = {"deflection in mm": ("deflection", 1000.0), "body_accel in g": ("body_accel", 1 / 9.81),
             "both accelerations in g": ("accel", 1 / 9.81)}
    for label, (which, scale) in units.items():
        rows = [k for k, n in enumerate(used) if which in n]
        if not rows:
            continue
        marked, named = [], set()
        for j in test:
            x = measured({n: sig[j][S.SIGNALS.index(n)] for n in used} | {"speed": sig[j][-1]})
            x[rows] *= scale
            frame = P.classify(ckpt, x, 0.0)
            marked.append(frame["unseen"].mean())
            named.add(frame.attrs.get("odd_signal") or frame.attrs.get("side") or "-")
        print(f"{label}: {np.mean(marked):.1%} of the windows marked; named {sorted(named)}", flush=True)

    iso = cfg.iso8608
    roughest = max(iso.gd_n0_m3, key=iso.gd_n0_m3.get)
    cases = [(f"class {c}", iso.gd_n0_m3[c]) for c in sorted(iso.gd_n0_m3) if c != roughest]
    cases += [(f"{float(f):g} x class {roughest}", iso.gd_n0_m3[roughest] * float(f))
              for f in args.rough_factors.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        for label, gd in cases:      # through predict-response --profile's own drive
            d, z = iso8608.synthesize(300.0, 0.05, gd, iso.band_cycles_per_m, 11)
            csv = Path(tmp, "road.csv")
            pd.DataFrame({"distance_m": d, "elevation_m": z}).to_csv(csv, index=False)
            frame = P.classify(ckpt, *P._drive(cfg, str(csv), args.speed, 0.1, used, ckpt))
            reads = frame["predicted"].value_counts().to_dict()
            print(f"{label} at {args.speed:g} m/s, 0.1 A: {int(frame['unseen'].sum())} of {len(frame)} windows marked "
                  f"({frame.attrs.get('side') or frame.attrs.get('odd_signal') or '-'}); read as {reads}", flush=True)


if __name__ == "__main__":
    main()
