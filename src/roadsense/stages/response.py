"""The two response stages: `response_data` (simulate the drives) and `response` (train, calibrate and score the
recognisers; response/ holds the science)."""

from __future__ import annotations

import numpy as np
import pandas as pd
from tqdm import tqdm

from .. import paths
from ..io import InputError, atomic_path, read_json, write_csv, write_json
from .. import calibration as C
from ..response import features as F
from ..response import signals as S
from ..response import study
from ..run_record import stage_run

KINDS = ("linear", "cnn")


def classes(cfg) -> list[str]:
    return list(cfg.response.roads or cfg.roads)


def controller_currents(cfg) -> np.ndarray:
    """The currents the semi-active car applies: the GA's optimum of every configured road."""
    return np.array([read_json(paths.fill(paths.GA_RESULT, road=r))["best_current_a"] for r in cfg.roads])


def data(cfg) -> None:
    with stage_run("response_data", cfg) as run_:
        currents = controller_currents(cfg)
        n = len(S.plan(cfg))
        bar = tqdm(total=n, desc="response drives", unit="drive", mininterval=1.0)
        drives, signals = S.simulate_all(cfg, currents, progress=bar.update)
        bar.close()
        with atomic_path(paths.RESPONSE_DRIVES, ".npz") as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, signals=signals, road=[d.road for d in drives], split=[d.split for d in drives],
                         speed_m_s=[d.speed_m_s for d in drives], seed=[d.seed for d in drives],
                         gd_n0_m3=[d.gd_n0_m3 for d in drives], currents_a=currents)
        run_.log_metrics({"n_drives": n, "samples_per_drive": signals.shape[-1]})
        print(f"response_data: {n} drives of {cfg.response.drive_s:g} s, currents {np.round(currents, 3).tolist()} A")


def load_drives(path=paths.RESPONSE_DRIVES) -> tuple[list[S.Drive], np.ndarray]:
    d = np.load(path)
    drives = [S.Drive(str(r), str(s), float(v), int(k), float(g))
              for r, s, v, k, g in zip(d["road"], d["split"], d["speed_m_s"], d["seed"], d["gd_n0_m3"])]
    return drives, d["signals"]


def drive_currents(path=paths.RESPONSE_DRIVES) -> list[float]:
    """The damper currents the drives switched between (the roads' GA currents)."""
    return [float(a) for a in np.load(path)["currents_a"]]


def checkpoint(cfg, chosen: study.Scored, train: study.Windows, names: list[str], window_s: float,
               currents: list[float]) -> dict:
    """What predict-response needs to rebuild and run the recogniser (models.from_checkpoint) and to tell input unlike
    its training drives (currents: the damper currents they switched between)."""
    r = cfg.response
    return {"kind": r.model, "state_dict": chosen.model.state_dict(), "temperature": chosen.temperature,
            "classes": names, "signals": list(r.signals), "window_s": window_s, "sample_rate_hz": r.sample_rate_hz,
            "n_features": train.feats.shape[1], "n_channels": train.raw.shape[1] - 1,
            "speed_range_m_s": [min(r.speeds_m_s), max(r.speeds_m_s)],
            "typical": F.typical(train.feats, list(r.signals)),
            "current_range_a": [min(currents), max(currents)]}


def recogniser(cfg) -> None:
    from ..plots import response as plots  # lazy: matplotlib
    from ..vision.torch_utils import save   # lazy: torch

    r, conf_level = cfg.response, cfg.verdict.confidence
    names = classes(cfg)
    rank = study.iso_rank(cfg, names)
    with stage_run("response", cfg) as run_:
        drives, signals = load_drives()
        if sorted(set(d.road for d in drives)) != sorted(names):
            raise InputError(f"{paths.RESPONSE_DRIVES}: drives of {sorted(set(d.road for d in drives))}, but "
                             f"response.roads is {names}: rerun response_data")
        split = {s: study.windows(cfg, drives, signals, names, s, r.window_s) for s in S.SPLITS}
        scored, metrics = {}, {}
        for kind in KINDS:
            bar = tqdm(total=r.cnn_epochs if kind == "cnn" else None, desc=f"response {kind}", unit="epoch", mininterval=1.0)
            scored[kind] = study.train_and_score(cfg, kind, split, len(names), progress=bar.update)
            bar.close()
            metrics[kind] = study.summary(scored[kind], cfg, conf_level, rank)
        chosen = scored[r.model]
        lengths, route_w = [], cfg.fusion.response_window_s
        at = {r.window_s: (split, chosen)}                       # window -> (its windows, the chosen kind scored)
        for w in dict.fromkeys([*r.window_grid_s, route_w]):
            sw = split if w == r.window_s else {s: study.windows(cfg, drives, signals, names, s, w) for s in S.SPLITS}
            kinds = KINDS if w == r.window_s else (r.model,)
            for kind in kinds:
                sc = scored[kind] if w == r.window_s else study.train_and_score(cfg, kind, sw, len(names))
                if kind == r.model:
                    at[w] = (sw, sc)
                if w not in r.window_grid_s:
                    continue
                m = study.summary(sc, cfg, conf_level, rank)
                lengths.append({"model": kind, "window_s": w, "accuracy": m["accuracy_drive_mean"], "lo": m["accuracy_lo"],
                                "hi": m["accuracy_hi"], "accuracy_unseen_speeds": m["accuracy_unseen_speeds"],
                                "ece": m["ece"]})
        write_csv(paths.RESPONSE_WINDOWS, pd.DataFrame(lengths).sort_values(["model", "window_s"]))
        write_csv(paths.RESPONSE_SPEEDS, study.by_speed(chosen, cfg, conf_level))
        write_csv(paths.RESPONSE_CONFUSION, study.confusion(chosen, names))
        write_csv(paths.RESPONSE_PREDICTIONS, study.predictions(chosen, drives, names))
        rel = []
        for label, prob in (("uncalibrated", chosen.raw_prob),
                            (f"temperature {chosen.temperature:.2f}", chosen.prob)):
            rel += [{"probabilities": label, **row} for row in C.reliability(prob, chosen.test.label)[1]]
        write_csv(paths.RESPONSE_RELIABILITY, pd.DataFrame(rel))
        currents = drive_currents()
        for path, w in ((paths.RESPONSE_MODEL, r.window_s), (paths.RESPONSE_ROUTE_MODEL, route_w)):
            save(checkpoint(cfg, at[w][1], at[w][0]["train"], names, w, currents), path)   # bytes that depend on it only
        diff = study.paired_difference(scored["linear"], scored["cnn"], conf_level)
        result = {"model": r.model, **{f"{k}.{key}": v for k, m in metrics.items() for key, v in m.items()},
                  **dict(zip(("linear_minus_cnn", "linear_minus_cnn_lo", "linear_minus_cnn_hi"), diff))}
        write_json(paths.RESPONSE_METRICS, result)
        plots.recognition(paths.RESPONSE_WINDOWS, paths.RESPONSE_SPEEDS, paths.RESPONSE_CONFUSION,
                          paths.RESPONSE_RELIABILITY, paths.FIG_RESPONSE)
        run_.log_metrics({k: v for k, v in result.items() if k != "model"})
        run_.log_artifact(paths.FIG_RESPONSE, paths.RESPONSE_METRICS)
        m = metrics[r.model]
        print(f"response: {r.model}, {r.window_s:g} s windows: accuracy {m['accuracy']:.4f} (speeds never trained on "
              f"{m['accuracy_unseen_speeds']:.4f}), ECE {m['ece']:.4f}; "
              + ", ".join(f"{k} {metrics[k]['accuracy']:.4f}" for k in KINDS))
