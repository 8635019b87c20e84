"""How far the fused filter's margins move between trainings of the camera's recogniser. The route intervals in
results/fusion/summary.csv are over route realisations with one trained camera; this is the spread they leave out.
The same data, routes and response model; the autoencoder and the CNN retrained with other seeds
(autoencoder.seed and classifier.seed + 100 x training), then the camera and fusion stages rerun:

    python benchmarks/fusion_trainings.py --project /tmp/r                  # after `make reproduce` in /tmp/r
    python benchmarks/fusion_trainings.py --project /tmp/r --trainings 3 --preset default

Training 0 is the project's own results (read, not rerun). Every other training runs in a temp copy of the project
(its own MLflow store), one after the other, with the current interpreter's `roadsense`. Prints per training the
camera's clean accuracy on its test photos, the fit's criterion, clean fused - camera and fused - the better branch
at its worst; then per camera condition fused - the better branch in each training, its mean, and in how many
trainings it is below -0.01 (the target); each training's wall time. Writes nothing into the project.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from roadsense import config

STAGES = ("autoencoder", "decode", "classifier", "camera", "fusion")   # what a camera training moves, in order
SEED_STEP = 100
COPY_IGNORE = shutil.ignore_patterns(".venv", "mlruns", "mlflow.db", "logs", "benchmarks")


def outcome(results: Path) -> tuple[dict, pd.Series]:
    """(headline figures, fused - the better branch per camera condition) of one project's results."""
    metrics = json.loads((results / "fusion/metrics.json").read_text())
    summary = pd.read_csv(results / "fusion/summary.csv")
    fused = summary[summary.strategy == "fused"].set_index("camera")
    camera = json.loads((results / "camera/metrics.json").read_text())   # the camera stage's (evaluate's is not rerun)
    head = {"camera_clean": camera["clean.accuracy"],
            "criterion": metrics["fit.criterion"], "clean": metrics["clean.fused_minus_camera"],
            "worst": metrics["failing.worst_vs_better"], "worst_condition": metrics["failing.worst_vs_better_condition"]}
    return head, fused["vs_better"]


def retrain(project: Path, preset: str, k: int, overrides: list[str]) -> tuple[dict, pd.Series, float]:
    """Training k: the camera's models retrained in a temp copy of the project with seeds + SEED_STEP x k."""
    cfg = config.load([f"preset={preset}", *overrides], params_file=project / "params.yaml")
    seeds = [f"autoencoder.seed={cfg.autoencoder.seed + SEED_STEP * k}",
             f"classifier.seed={cfg.classifier.seed + SEED_STEP * k}"]
    roadsense = Path(sys.executable).with_name("roadsense")
    with tempfile.TemporaryDirectory(prefix=f"roadsense-training{k}-") as tmp:
        copy = Path(tmp) / "project"
        shutil.copytree(project, copy, ignore=COPY_IGNORE, symlinks=True)
        env = os.environ | {"MLFLOW_TRACKING_URI": f"sqlite:///{copy / 'mlflow.db'}", "ROADSENSE_THREADS": str(os.cpu_count())}
        t0 = time.perf_counter()
        for stage in STAGES:
            print(f"  training {k}: {stage} ({' '.join(seeds)})", flush=True)
            proc = subprocess.run([str(roadsense), stage, f"preset={preset}", *seeds, *overrides], cwd=copy, env=env,
                                  capture_output=True, text=True)
            if proc.returncode:
                sys.exit(f"fusion_trainings: training {k}'s {stage} failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
        wall = time.perf_counter() - t0
        head, margins = outcome(copy / "results")
    return head, margins, wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--project", type=Path, required=True, help="a project whose results hold the fusion stage's")
    ap.add_argument("--trainings", type=int, default=3, help="trainings in all, the project's own included")
    ap.add_argument("--preset", default="default")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides the project's results were made with")
    args = ap.parse_args()
    project = args.project.resolve()
    if not (project / "results/fusion/summary.csv").is_file():
        sys.exit(f"fusion_trainings: {project / 'results/fusion/summary.csv'} is missing: run the DAG there first")
    runs = [(*outcome(project / "results"), float("nan"))]
    runs += [retrain(project, args.preset, k, args.overrides) for k in range(1, args.trainings)]
    heads, margins, walls = zip(*runs)
    print(f"\n{'training':>8} {'camera':>8} {'criterion':>9} {'clean':>7} {'worst':>7}  worst at   wall [s]")
    for k, (h, w) in enumerate(zip(heads, walls)):
        print(f"{k:>8} {h['camera_clean']:>8.4f} {h['criterion']:>9.2f} {h['clean']:>+7.3f} {h['worst']:>+7.3f}  "
              f"{h['worst_condition']:<10} {w:>8.0f}")
    table = pd.concat(margins, axis=1, keys=[f"t{k}" for k in range(len(margins))]).drop(index="clean")
    table["mean"] = table.mean(axis=1)
    table["below -0.01"] = (table.iloc[:, :len(margins)] < -0.01).sum(axis=1)
    print("\nfused - the better branch while the camera fails, per training:")
    print(table.to_string(float_format=lambda x: f"{x:+.3f}"))
    worst = table.iloc[:, :len(margins)].min()
    print(f"\nworst per training: {', '.join(f'{x:+.3f}' for x in worst)}; conditions below -0.01 in any training: "
          f"{int((table['below -0.01'] > 0).sum())} of {len(table)}, in every training: "
          f"{int((table['below -0.01'] == len(margins)).sum())}")


if __name__ == "__main__":
    main()
