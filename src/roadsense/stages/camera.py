"""The `camera` stage: the trained recogniser (autoencoder, then CNN, as in the loop) on the test originals under
each corruption of vision/corrupt.py at each severity, with its probabilities calibrated by one temperature fitted
on the clean validation originals, and whether each frame passes the quality gates (vision/quality.py: its
statistics of camera.gate_stats inside the clean validation photos' range, and, unless
camera.feature_gate_quantile is null, its CNN features no farther from the nearest road's than that quantile of
the clean validation photos'). With camera.mapped_view (and data.auto_contrast off) every frame is read a second
time auto-contrast mapped (vision/exposure.py), with its own temperature fitted on the mapped validation
originals: the fused filter's second camera view ("mapped/<condition>"; its accuracy in the table's
accuracy_mapped). Accuracy intervals are over the test photos (each an independent original)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .. import calibration as C
from .. import paths
from ..io import InputError, atomic_path, write_csv, write_json
from ..run_record import stage_run
from ..suspension.intervals import share_interval
from ..vision.corrupt import corrupt
from ..vision.exposure import auto_contrast
from ..vision.quality import FeatureGate, Gate
from .vision import originals_for


def scores(prob: np.ndarray, y: np.ndarray, ok: np.ndarray, confidence: float) -> dict:
    """Accuracy with its interval, ECE, and ece_gated: the ECE of what the fusion receives, a frame the quality gates
    refuse carrying no evidence (uniform probabilities) instead of its confident guess."""
    m, lo, hi = share_interval((prob.argmax(1) == y).astype(float), confidence)
    gated = np.where(ok[:, None], prob, 1.0 / prob.shape[1])
    return {"accuracy": m, "lo": lo, "hi": hi, "ece": C.reliability(prob, y)[0],
            "ece_gated": C.reliability(gated, y)[0], "mean_confidence": float(prob.max(1).mean()),
            "passes_gate": float(ok.mean()), "n": int(len(y))}


def robustness(cfg) -> None:
    from ..plots import vision as plots  # lazy: matplotlib
    from ..vision.models import Recogniser

    c, conf_level = cfg.camera, cfg.verdict.confidence
    with stage_run("camera", cfg) as run_:
        recogniser = Recogniser(cfg, cfg.classifier.seed)
        imgs, labels, meta = originals_for(recogniser)
        val, test = (np.asarray(meta.get(k, []), dtype=int) for k in ("val", "test"))
        if test.size == 0:
            raise InputError("data.test_fraction is 0: the camera's corruption study needs test originals (set it > 0)")
        use_features = c.feature_gate_quantile is not None

        def look(frames):
            """Probabilities, and the CNN's features only where the feature gate needs them."""
            return recogniser.with_features(frames) if use_features else (recogniser(frames), None)

        val_p, val_f = look(imgs[val])
        val_logp = C.log_probs(val_p)
        t = C.temperature(val_logp, labels[val])
        y = labels[test]
        gate = Gate.fit(imgs[val], c.gate_margin, c.gate_stats)
        if use_features:
            train = np.asarray(meta["train"], dtype=int)
            features = FeatureGate.fit(look(imgs[train])[1], labels[train], val_f, c.feature_gate_quantile)

        def passes(frames, feats):
            return gate.ok(frames) & (features.ok(feats) if use_features else True)

        def seen(frames):
            """Probabilities, and whether each frame passes the gates."""
            p, f = look(frames)
            return p, passes(frames, f)

        raw, ok_clean = seen(imgs[test])        # clean test photos before the temperature: the reliability diagram
        probs = {"clean": C.rescaled(raw, t), "ok/clean": ok_clean}
        clean = scores(probs["clean"], y, ok_clean, conf_level)
        mapped = c.mapped_view and not cfg.data.auto_contrast    # with auto contrast every frame is read mapped already
        if mapped:
            val_mapped = C.log_probs(recogniser(auto_contrast(imgs[val])))
            t_mapped = C.temperature(val_mapped, labels[val])
            probs["mapped/clean"] = C.rescaled(recogniser(auto_contrast(imgs[test])), t_mapped)

        def accuracy_mapped(key):
            """The mapped view's accuracy and ECE (calibrated) under one condition, where there is one."""
            if not mapped:
                return {}
            p = probs[f"mapped/{key}"]
            return {"accuracy_mapped": float((p.argmax(1) == y).mean()), "ece_mapped": C.reliability(p, y)[0]}
        rows, samples = [], {"clean": imgs[test[0]]}
        for kind in c.corruptions:
            for sev in c.severities:
                frames = corrupt(imgs[test], kind, sev, c.seed)
                p, probs[f"ok/{kind}/{sev}"] = seen(frames)
                probs[f"{kind}/{sev}"] = C.rescaled(p, t)
                if mapped:
                    probs[f"mapped/{kind}/{sev}"] = C.rescaled(recogniser(auto_contrast(frames)), t_mapped)
                rows.append({"corruption": kind, "severity": sev,
                             **scores(probs[f"{kind}/{sev}"], y, probs[f"ok/{kind}/{sev}"], conf_level),
                             **accuracy_mapped(f"{kind}/{sev}")})
                if sev == max(c.severities):
                    samples[f"{kind} {sev}"] = frames[0]
        # the clean validation photos too: the fusion stage fits its filter on them, never on the test photos
        val_cal = C.softmax(val_logp, t)
        val_probs = {"val/labels": labels[val], "val/clean": val_cal, "val/ok/clean": passes(imgs[val], val_f)}
        if mapped:
            val_probs["val/mapped/clean"] = C.softmax(val_mapped, t_mapped)
        with atomic_path(paths.CAMERA_PROBABILITIES, ".npz") as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, labels=y, classes=np.array(meta["classes"]), **probs, **val_probs)
        table = pd.DataFrame(rows)
        write_csv(paths.CAMERA_CORRUPTION, table)
        worst = table.loc[table["accuracy"].idxmin()]
        result = {"temperature": t, "clean.accuracy": clean["accuracy"], "clean.lo": clean["lo"], "clean.hi": clean["hi"],
                  "clean.ece": clean["ece"], "clean.passes_gate": clean["passes_gate"], "n_test": clean["n"],
                  "worst.corruption": worst["corruption"], "worst.severity": int(worst["severity"]),
                  "worst.accuracy": float(worst["accuracy"]), "max_ece": float(table["ece"].max()),
                  "clean.ece_gated": clean["ece_gated"], "max_ece_gated": float(table["ece_gated"].max())}
        if mapped:
            result |= {"mapped.temperature": t_mapped, **{f"clean.{k}": v for k, v in accuracy_mapped("clean").items()}}
        ece_raw, bins_raw = C.reliability(raw, y)
        _, bins_cal = C.reliability(probs["clean"], y)
        result |= {"clean.ece_uncalibrated": ece_raw,
                   "val.ece": C.reliability(val_cal, labels[val])[0],
                   "val.ece_uncalibrated": C.reliability(np.exp(val_logp), labels[val])[0]}
        write_json(paths.CAMERA_METRICS, result)
        reliability = pd.DataFrame([{"probabilities": "softmax", **b} for b in bins_raw]
                                   + [{"probabilities": f"temperature {t:.2f}", **b} for b in bins_cal])
        plots.camera_corruption(table, clean, samples, reliability, paths.FIG_CAMERA)
        run_.log_metrics({k: v for k, v in result.items() if not isinstance(v, str)})
        run_.log_artifact(paths.CAMERA_CORRUPTION, paths.FIG_CAMERA)
        print(f"camera: clean {clean['accuracy']:.3f} on {clean['n']} test photos (ECE {clean['ece']:.3f}, T {t:.2f}); "
              f"worst {worst['corruption']} at severity {int(worst['severity'])}: {worst['accuracy']:.3f}")
