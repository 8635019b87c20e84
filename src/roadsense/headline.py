"""The study's headline numbers, read from the results files: what a pipeline run in MLflow is compared on."""

from __future__ import annotations

import json
import os
from pathlib import Path

from . import repo_root


def headline_metrics(root: Path | None = None, outputs: list[str] | None = None) -> dict[str, float]:
    """The study's results, from the results files present: Table 4 currents, autoencoder PSNR, CNN accuracy,
    route objectives (what two pipeline runs are compared on). `outputs`: the files of the run's DAG, so a
    partial run (`snakemake control`) does not report files that other params may have made."""
    import csv

    root = root or repo_root()
    out: dict[str, float] = {}
    wanted = None if outputs is None else {os.path.normpath(o) for o in outputs}

    def present(rel):
        return (root / rel).is_file() and (wanted is None or rel in wanted)

    def read(rel):
        return json.loads((root / rel).read_text()) if present(rel) else {}

    table4 = root / "results/suspension/table4.csv"
    if present("results/suspension/table4.csv"):
        with open(table4) as fh:
            out.update({f"table4.current_a.{r['road']}": float(r["current_a"]) for r in csv.DictReader(fh)})
    ae = read("results/vision/autoencoder/metrics.json")
    if "val_psnr_db" in ae:
        out["autoencoder.val_psnr_db"] = ae["val_psnr_db"]
    cnn = read("results/classifier/metrics.json")
    out.update({f"classifier.{k}": cnn[k] for k in ("accuracy", "macro_f1") if k in cnn})
    ctl = read("results/control/metrics.json")
    out.update({f"control.{s}.objective": ctl[s]["objective"] for s in ("passive", "fixed", "recognition", "oracle")
                if isinstance(ctl.get(s), dict) and "objective" in ctl[s]})
    if "recognition_accuracy" in ctl:
        out["control.recognition_accuracy"] = ctl["recognition_accuracy"]
    abl = read("results/ablation/metrics.json")
    out.update({f"ablation.{k}.accuracy": abl[k]["accuracy"] for k in ("decoded", "raw") if k in abl})
    return {k: float(v) for k, v in out.items()}
