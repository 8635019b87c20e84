"""The install step, uv against pip, on the same lock: a fresh venv each, one after the other.

`uv` is the Makefile's step (workflow/scripts/install.sh: venv, uv bootstrapped with pip, the lock with uv, the
project editable); `pip` is the same done with pip (venv, pip upgraded, the lock, the project editable), the
Makefile's step before uv. Both with the machine's caches as they are (run it twice for warm caches on both).
Prints each wall time, the ratio and the installed package count; checks both venvs hold the lock's versions;
then the time to import the stack a stage imports (best of 3, PYTHONDONTWRITEBYTECODE=1 so that a venv without
.pyc files pays the compile on every start, as a stage does), and for uv's venv again with its site-packages'
.pyc removed (what an install without --compile-bytecode leaves).
Run from the repo root: python benchmarks/install_speed.py [--python python3.11] [--rounds 1]
"""

import argparse
import json
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from roadsense import lockfile

ROOT = Path(__file__).resolve().parents[1]


def pip_install(venv: Path, python: str) -> None:
    subprocess.run([python, "-m", "venv", str(venv)], check=True)
    pip = str(venv / "bin/pip")
    for args in (["--upgrade", "pip"], ["-r", "requirements.lock"], ["--no-deps", "-e", "."]):
        subprocess.run([pip, "install", "-q", *args], cwd=ROOT, check=True, stderr=subprocess.DEVNULL)


def uv_install(venv: Path, python: str) -> None:
    subprocess.run([str(ROOT / "workflow/scripts/install.sh"), str(venv), python], cwd=ROOT, check=True,
                   stderr=subprocess.DEVNULL)


def installed(venv: Path) -> dict[str, str]:
    out = subprocess.run([str(venv / "bin/python"), "-m", "pip", "list", "--format", "json"], check=True,
                         capture_output=True, text=True).stdout
    return {p["name"]: p["version"] for p in json.loads(out)}


STACK = "import numpy, scipy.signal, pandas, numba, cv2, torch, hydra, mlflow"


def import_time(venv: Path) -> float:
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    walls = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run([str(venv / "bin/python"), "-c", STACK], check=True, env=env)
        walls.append(time.perf_counter() - t0)
    return min(walls)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--python", default="python3.11")
    ap.add_argument("--rounds", type=int, default=1, help="pip then uv, this many times")
    args = ap.parse_args()
    walls: dict[str, list[float]] = {"pip": [], "uv": []}
    for _ in range(args.rounds):
        for name, step in (("pip", pip_install), ("uv", uv_install)):
            with tempfile.TemporaryDirectory() as tmp:
                venv = Path(tmp) / "venv"
                t0 = time.perf_counter()
                step(venv, args.python)
                walls[name].append(time.perf_counter() - t0)
                wrong = lockfile.mismatches(ROOT / "requirements.lock", installed(venv))
                print(f"{name}: {walls[name][-1]:.1f} s, {len(installed(venv))} packages, "
                      f"{'all at the lock' if not wrong else 'NOT the lock: ' + '; '.join(wrong)}; "
                      f"importing the stack {import_time(venv):.2f} s", flush=True)
                if name == "uv":
                    for cache in list((venv / "lib").glob("python*/site-packages/**/__pycache__")):
                        shutil.rmtree(cache)
                    print(f"uv, its site-packages without .pyc: importing the stack {import_time(venv):.2f} s",
                          flush=True)
    best = {k: min(v) for k, v in walls.items()}
    print(f"install step, best of {args.rounds}: pip {best['pip']:.1f} s, uv {best['uv']:.1f} s, "
          f"uv {best['pip'] / best['uv']:.2f} x faster")


if __name__ == "__main__":
    main()
