"""The `fusion` stage: camera, response, their average and the fused filter on control.route over fresh
realisations, the camera clean and failing over a stretch (fusion/route.py), with intervals over realisations."""

from __future__ import annotations

import numpy as np
import pandas as pd
from tqdm import tqdm

from .. import calibration as C
from .. import paths
from ..fusion import route as fr
from ..io import InputError, read_json, write_csv, write_json
from ..run_record import stage_run
from ..suspension.intervals import interval
from .predict_response import load
from .response import classes as response_classes

METRICS = ("accuracy", "accuracy_failing", "switch_s", "objective")


def summarise(rows: pd.DataFrame, confidence: float) -> pd.DataFrame:
    """Per camera condition and strategy: each metric's mean and interval over realisations, and the fused
    filter's paired difference to the better branch (its accuracy, the more accurate of camera and response on
    that condition) and its objective's ratio to the oracle's."""
    out = []
    wide = rows.pivot_table(index=["camera", "realisation"], columns="strategy", values=list(METRICS))
    for (cond, strategy), g in rows.groupby(["camera", "strategy"], sort=False):
        row = {"camera": cond, "strategy": strategy}
        for m in METRICS:
            v = g[m].dropna()
            row[m], row[f"{m}_lo"], row[f"{m}_hi"] = interval(v, confidence) if len(v) else (np.nan,) * 3
        w = wide.loc[cond]
        key = "accuracy_failing" if cond != "clean" else "accuracy"
        better = "camera" if w[(key, "camera")].mean() >= w[(key, "response")].mean() else "response"
        row["better_branch"] = better
        d = w[(key, strategy)] - w[(key, better)]
        row["vs_better"], row["vs_better_lo"], row["vs_better_hi"] = interval(d, confidence)
        ratio = w[("objective", strategy)] / w[("objective", "oracle")] - 1.0
        row["objective_vs_oracle"], row["objective_vs_oracle_lo"], row["objective_vs_oracle_hi"] = interval(ratio, confidence)
        out.append(row)
    return pd.DataFrame(out)


def inputs(cfg):
    """What the fused filter reads, from the camera, response and GA stages' results: the test photos' camera
    probabilities (as the frames come and, where the camera stage read them mapped too, mapped) and gates per
    condition, the validation photos' (clean), their labels, the roads, the response
    recogniser recognise(features, raw windows) -> calibrated probabilities, and each road's GA current."""
    from ..response import models as M

    ckpt = load(paths.RESPONSE_ROUTE_MODEL)
    model = M.from_checkpoint(ckpt)

    def recognise(feats, raw):
        return C.softmax(M.logits(model, feats if ckpt["kind"] == "linear" else raw), ckpt["temperature"])

    cam = np.load(paths.CAMERA_PROBABILITIES)
    classes, cam_classes = list(ckpt["classes"]), [str(c) for c in cam["classes"]]
    if sorted(classes) != sorted(cam_classes) or classes != response_classes(cfg):
        raise InputError(f"{paths.CAMERA_PROBABILITIES}: the camera's roads {cam_classes} are not the response "
                         f"recogniser's {classes}: rerun camera and response")
    if "val/clean" not in cam.files:
        raise InputError(f"{paths.CAMERA_PROBABILITIES}: no validation photos' probabilities (val/clean), which the "
                         "fused filter is fitted on: rerun the camera stage")
    order = [cam_classes.index(c) for c in classes]          # the camera's columns in the response's order

    def columns(key):
        return cam[key] if "ok/" in key else cam[key][:, order]

    def relabel(key):
        return np.array([classes.index(cam_classes[k]) for k in cam[key]])

    probs = {k: columns(k) for k in cam.files if k not in ("labels", "classes") and not k.startswith("val/")}
    val = {k.removeprefix("val/"): columns(k) for k in ("val/clean", "val/ok/clean", "val/mapped/clean") if k in cam.files}
    if any(k.startswith("mapped/") for k in probs) != ("mapped/clean" in val):
        raise InputError(f"{paths.CAMERA_PROBABILITIES}: the mapped view is there for the test photos or the validation "
                         "photos only: rerun the camera stage")
    currents = {r: read_json(paths.fill(paths.GA_RESULT, road=r))["best_current_a"] for r in classes}
    return probs, val, relabel("labels"), relabel("val/labels"), classes, recognise, currents


def stage(cfg) -> None:
    from ..plots import control as plots  # lazy: matplotlib

    with stage_run("fusion", cfg) as run_:
        probs, val, labels, val_labels, classes, recognise, currents = inputs(cfg)
        f = cfg.fusion
        bar = tqdm(total=f.fit.routes + f.route_realisations, desc="fusion routes (validation, then reported)",
                   unit="route", mininterval=1.0)
        weighting, clean, fit_rows = fr.fit(cfg, val, val_labels, classes, recognise, currents, progress=bar.update)
        write_csv(paths.FUSION_FIT, pd.DataFrame(fit_rows))
        rows = fr.study(cfg, probs, labels, classes, recognise, currents, weighting, clean, progress=bar.update)
        bar.close()
        table = pd.DataFrame(rows)
        write_csv(paths.FUSION_ROUTE, table)
        summary = summarise(table, cfg.verdict.confidence)
        write_csv(paths.FUSION_SUMMARY, summary)
        result = headline(summary) | {
            "fit.response_evidence": weighting.response_evidence,
            "fit.trust_scale": weighting.trust_scale,
            "fit.agreement_s": weighting.agreement_s, "fit.clean_agreement": clean[0],
            **({"fit.clean_agreement_mapped": clean[1]} if len(clean) > 1 else {}),
            "fit.criterion": max(r["criterion"] for r in fit_rows)}
        write_json(paths.FUSION_METRICS, result)
        plots.fusion(summary, paths.FIG_FUSION)
        run_.log_metrics({k: v for k, v in result.items() if isinstance(v, (int, float))})
        run_.log_artifact(paths.FUSION_SUMMARY, paths.FUSION_FIT, paths.FIG_FUSION)
        print(f"fusion: weighting fitted on {f.fit.routes} validation routes: response evidence "
              f"{weighting.response_evidence:g}, trust scale {weighting.trust_scale}, agreement over {weighting.agreement_s:g} s")
        print(f"fusion: camera clean, fused - camera {result['clean.fused_minus_camera']:+.4f}; camera failing, fused - "
              f"better branch at worst {result['failing.worst_vs_better']:+.4f}; objective over the oracle's "
              f"{result['failing.objective_vs_oracle_mean']:+.2%} (camera only {result['failing.camera_objective_vs_oracle_mean']:+.2%})")


def headline(summary: pd.DataFrame) -> dict:
    s = summary.set_index(["camera", "strategy"])
    failing = summary[(summary["camera"] != "clean")]
    fused, camera = failing[failing["strategy"] == "fused"], failing[failing["strategy"] == "camera"]
    return {"clean.fused_minus_camera": float(s.loc[("clean", "fused"), "accuracy"] - s.loc[("clean", "camera"), "accuracy"]),
            "clean.fused_accuracy": float(s.loc[("clean", "fused"), "accuracy"]),
            "failing.worst_vs_better": float(fused["vs_better"].min()),
            "failing.worst_vs_better_condition": str(fused.loc[fused["vs_better"].idxmin(), "camera"]),
            "failing.objective_vs_oracle_mean": float(fused["objective_vs_oracle"].mean()),
            "failing.objective_vs_oracle_worst": float(fused["objective_vs_oracle"].max()),
            "failing.camera_objective_vs_oracle_mean": float(camera["objective_vs_oracle"].mean())}
