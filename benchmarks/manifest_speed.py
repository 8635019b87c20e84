"""How long the photo-folder manifest takes (what the Snakefile refreshes on every parse): a synthetic
folder of N photos (default 10 000, JPEG-sized files of random bytes in 4 class folders) in a temp dir,
timed cold (every file hashed), warm (nothing changed: one stat per file), and after one photo is replaced.

    python benchmarks/manifest_speed.py --n 10000 --kb 150
"""

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=10_000, help="photos")
    ap.add_argument("--kb", type=int, default=150, help="size of each photo in kB (a 1080p JPEG is ~150-400 kB)")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="roadsense-manifest-"))
    os.environ["ROADSENSE_ROOT"] = str(tmp)
    try:
        from roadsense import manifest

        folder = tmp / "photos"
        blob = os.urandom(args.kb * 1024)
        for k in range(args.n):
            d = folder / f"class{k % 4}"
            d.mkdir(parents=True, exist_ok=True)
            (d / f"{k:06d}.jpg").write_bytes(blob[:-8] + k.to_bytes(8, "little"))
        gb = args.n * args.kb / 1024**2
        for label, change in (("cold (every file hashed)", None), ("warm (nothing changed)", None),
                              ("one photo replaced", lambda: (folder / "class1/000001.jpg").write_bytes(os.urandom(2048)))):
            if change:
                change()
            t0 = time.perf_counter()
            changed = manifest.refresh(str(folder))
            dt = time.perf_counter() - t0
            print(f"{label:28s} {dt:7.3f} s  manifest rewritten: {changed}  ({args.n} photos, {gb:.2f} GB"
                  + (f", {gb / dt:.2f} GB/s" if label.startswith("cold") else "") + ")", flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
