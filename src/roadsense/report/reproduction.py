"""reports/reproduction.md: every headline number of ours next to the paper's, each qualitative claim
of section 4.2 checked against our results, and the decisions we made where the paper is silent.
Reads result files only (the `reproduction` stage runs last)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from .. import paths
from ..io import read_json
from ..suspension import actuator as act
from ..suspension import claims as claims_mod
from ..plots.suspension import LAW_LABEL
from ..suspension.metrics import band_ratio
from ..suspension.semi_active import GAIN_UNIT
from . import verdict as verdict_report
from .assumptions import claim_counts
from .. import git_commit

PAPER_ACCURACY = "close to 1 (Fig. 9; converged after ~300 iterations)"
MARK = {"holds": "**holds**", "fails": "**fails**", "undecided": "*undecided*"}


def _band_ratio(psd_csv: str, column: str, band: tuple[float, float]) -> float:
    """Mean semi-active PSD over mean passive PSD in a frequency band."""
    p = pd.read_csv(psd_csv)
    return band_ratio(p["frequency_hz"], p[f"{column}_semi_active"], p[f"{column}_passive"], band)


def design_claims(table4: pd.DataFrame) -> list[claims_mod.Claim]:
    """The claims of section 4.2 on the DAG's own road profiles (the simulate stage's PSDs)."""
    return claims_mod.claims(table4, lambda r, col, band: _band_ratio(paths.fill(paths.SIM_PSD, road=r), col, band))


def _claim_lines(cfg, table4: pd.DataFrame) -> list[str]:
    """Each claim on the DAG's roads, and its verdict over the assumption study's realisations (params.yaml's set)."""
    verdicts = pd.read_csv(paths.ASSUMPTIONS_CLAIM_VERDICTS)
    head = verdicts[verdicts["headline"]].set_index("claim")
    lines = ["## Claims of section 4.2", "",
             f"On the DAG's road profiles, and over {cfg.assumptions.seeds} fresh realisations per road under "
             f"params.yaml's assumptions (mean [{cfg.verdict.confidence:.0%} interval]; [assumptions.md](assumptions.md)). "
             "A claim **holds** when every interval lies on the paper's side, **fails** when one lies on the other.", "",
             "| claim | the DAG's roads | over the realisations | verdict |", "|---|---|---|---|"]
    for j, c in enumerate(design_claims(table4)):
        over = head.loc[j, "intervals"] if j in head.index else "—"
        verdict = MARK[head.loc[j, "verdict"]] if j in head.index else "n/a"
        lines.append(f"| {c.text} | {c.numbers} | {over} | {verdict} |")
    return lines + [""]


def decisions(cfg) -> list[str]:
    """Where the paper is silent or inconsistent: what we chose (with the param that changes it)."""
    c, m, g, ae = cfg.car, cfg.mr_damper, cfg.ga, cfg.autoencoder
    return [
        f"Suspension spring `car.spring_n_per_m` = {c.spring_n_per_m:g} N/m: Table 3 prints 2000 N/m (body mode "
        "0.35 Hz, 2 m static deflection), at odds with the paper's 1–2 Hz natural-frequency range.",
        f"MR damper: sgn(x) of eq. 2.2 regularised as tanh(x / {m.sign_smoothing_m:g} m) "
        "(`mr_damper.sign_smoothing_m`; the hard sign chatters at the step, +28 % RMS body accel, tested). "
        f"eq. 2.2's k·x term kept: `mr_damper.stiffness_term` = {m.stiffness_term}. f0 (gas preload): `mr_damper.include_f0` = "
        f"{m.include_f0}; dropping it is exact only if eq. 2.2's x is measured from the loaded ride height "
        "(the static equilibrium then sits at the sgn(x) switch); kept, the car settles ~1 cm extended at 0 A.",
        "Road profiles: the paper's measured profiles are unpublished; each road is an ISO 8608 synthesis of its "
        "class (`roads.<road>.iso_class`, geometric-mean Gd(n0), waviness "
        f"{cfg.iso8608.waviness:g}, band {list(cfg.iso8608.band_cycles_per_m)} cycles/m), a CSV "
        "(`roads.<road>.source: csv`) or an OpenCRG file (`source: crg`). Speeds are ours: "
        + ", ".join(f"{n} {r.speed_m_s:g} m/s" for n, r in cfg.roads.items()) + ".",
        f"Suspension-deflection constraint (named, not quantified in the paper): {g.deflection_sigmas:g} × RMS "
        f"deflection ≤ {g.travel_limit_m} m, penalty {g.penalty:g} per unit excess (`ga.travel_limit_m`, "
        "`ga.deflection_sigmas`, `ga.penalty`).",
        f"GA details the paper omits: tournament selection of size {g.tournament_size}, Gaussian mutation "
        f"σ = {g.mutation_sigma_a} A, elites not re-evaluated, seed {g.seed}.",
        f"Integration: fixed-step RK4, dt = {cfg.simulation.dt_s} s; the first {cfg.simulation.settle_s} s are left "
        "out of every RMS and PSD.",
        "Train/validation split made on the original images *before* augmenting (stratified, seeded): the paper "
        "augments first and splits after, so augmented copies of one photo sit on both sides and its validation "
        "accuracy is optimistic.",
        "Road images: a procedural generator by default (the paper's photos are unpublished); `data.source` takes "
        "a folder of real photos.",
        f"Autoencoder: `autoencoder.init` = {ae.init}. The paper gives the model and loss but no training "
        "recipe; from a Glorot start the tied sigmoid model learns little more than the mean image in a laptop "
        "budget, so by default it starts from principal directions coded as sigmoid staircases "
        "(vision/autoencoder.py). Adam, lr " f"{ae.lr:g}, {ae.epochs} epochs.",
        f"CNN: Table 1's topology at width × {cfg.classifier.width:g} and FC {cfg.classifier.fc_width} "
        f"(paper preset: full size), Adam lr {cfg.classifier.lr:g} with cosine decay, {cfg.classifier.epochs} epochs, "
        f"dropout {cfg.classifier.dropout}.",
        "Closed loop (Fig. 8, not simulated in the paper): route segments cut from the roads' profiles, each "
        "driven at its road's speed, joined without a step; the camera sees test originals only "
        f"(`data.test_fraction` = {cfg.data.test_fraction:g}: never trained on, never used to choose a param), "
        f"one photo per {cfg.control.photo_every_m:g} m shifted up to {cfg.control.frame_shift_px:g} px (at 228 px) "
        "across it as the car moves, so consecutive frames are correlated as a real camera's are; "
        f"majority vote of {cfg.control.vote_frames} frames, {cfg.control.preview_m:g} m camera preview, "
        f"{act.Actuator.of(cfg).label} of the damper current (`control.actuator`, assumed). The oracle knows the type under the wheel "
        "at every step (its current through the same actuator); the fixed strategy is the single current that minimises the route's "
        f"eq. 4.1 plus the GA's travel penalty ({cfg.control.fixed_grid}-point scan).",
    ]


def _external(cfg) -> list[str]:
    """The predict stage's result on predict.images, when the DAG has it."""
    if cfg.predict.images is None or not Path(paths.PREDICT_METRICS).is_file():
        return []
    m = read_json(paths.PREDICT_METRICS)
    head = [f"### Photos it never saw (`predict.images` = `{cfg.predict.images}`)", ""]
    if "accuracy" not in m:
        return head + [f"{m['n_images']} photos without class folders: predicted counts {m['predicted_counts']} "
                       f"(`{paths.PREDICTIONS}`).", ""]
    recall = ", ".join(f"{k} {v:.3f}" for k, v in m["recall"].items())
    adapted = (f" after adaptation (`predict.adapt` = {m['adapt']}; unadapted {m['before_adapt']['accuracy']:.4f})"
               if "before_adapt" in m else "")
    if "before_head" in m:
        by = (f"a head fitted on `predict.labelled` = `{m['head']['labelled']}` (block {m['head']['block']}, the best "
              f"candidate's cross-validated accuracy {m['head']['cv_accuracy']:.3f}" if "head" in m
              else f"the read-out file `{m['readout']['file']}` (blocks {m['readout']['blocks']}")
        adapted = f" read out by {by}; the CNN's own read-out {m['before_head']['accuracy']:.4f})"
    ece = (f" ECE {m['ece']:.3f}, {m['ece_calibrated']:.3f} at the camera's temperature ({m['temperature']:.2f}, fitted "
           "on synthetic validation photos)." if "ece_calibrated" in m else
           f" ECE {m['ece']:.3f} at the head's temperature ({m['head']['temperature']:.2f}, fitted on its out-of-fold "
           "probabilities)." if "head" in m else f" ECE {m['ece']:.3f}." if "ece" in m else "")
    return head + [f"Accuracy **{m['accuracy']:.4f}**{adapted}, macro F1 {m['macro_f1']:.4f} on {m['n_labelled']} photos "
                   f"in class folders ({m['n_skipped']} skipped); recall per road: {recall}.{ece} Per photo: "
                   f"`{paths.PREDICTIONS}`; confusion: figures/predict_confusion.png.", ""]


def _baselines(cfg, ctl) -> list[str]:
    """The field's semi-active controllers next to passive, Table 4's constant current and the oracle."""
    t = pd.read_csv(paths.BASELINE_TABLE)
    names = {"passive": "passive (Table 3, 1 700 N·s/m)", "table4": "Table 4 current (our GA)",
             "paper": "paper's Table 4 current", "oracle": "Table 4 current of the true road (oracle)",
             "recognition": "road recognition in the loop (control stage)", **LAW_LABEL}
    roads = list(dict.fromkeys(t["road"]))
    strategies = list(dict.fromkeys(["passive", "table4", "paper", "oracle", "recognition", *cfg.semi_active.laws]))
    obj = {(r.road, r.strategy): r.objective for r in t.itertuples()}
    obj[("route", "recognition")] = ctl["recognition"]["objective"]
    gains = {r.strategy: r.gain for r in t.itertuples() if r.strategy in GAIN_UNIT}
    lines = ["## Semi-active baselines on the same MR damper", "",
             f"Current limited to {list(cfg.ga.current_bounds_a)} A, {act.Actuator.of(cfg).label} "
             "of the current, measured signals only (body and wheel velocities, deflection and its rate, body "
             "acceleration). One gain per controller for every road, tuned by the verdict stage on other realisations "
             "(tuned once, as a car is); the 'our GA' row is the current optimised on this very realisation, as the paper's "
             "Table 4 is (in-sample: the table favours it; the verdict tunes every strategy, Table 4's included, on "
             "other realisations). Objective: eq. 4.1 with the road's Table 4 weights plus the GA's travel "
             "penalty (passive = 1; lower is better); the route row uses each segment's weights, as the control stage "
             "does. One realisation per road: which differences are beyond the noise is in [verdict.md](verdict.md).", "",
             "| strategy | gain | " + " | ".join(roads) + " |", "|---|---|" + "---|" * len(roads)]
    for s in strategies:
        if not any((r, s) in obj for r in roads):
            continue
        gain = f"{gains[s]:g} {GAIN_UNIT[s]}" if s in gains else "—"
        cells = [f"{obj[(r, s)]:.4f}" if (r, s) in obj else "—" for r in roads]
        lines.append(f"| {names.get(s, s)} | {gain} | " + " | ".join(cells) + " |")
    return lines + ["", f"Every gain of the sweep and the constant currents: `{paths.BASELINE_SWEEP}`; Pareto fronts: "
                    "figures/semi_active_pareto.png.", ""]


def camera_lines(cfg) -> list[str]:
    """The camera under corruption: accuracy per corruption and severity (intervals over test photos), ECE."""
    m, table = read_json(paths.CAMERA_METRICS), pd.read_csv(paths.CAMERA_CORRUPTION)
    sev = sorted(table["severity"].unique())
    lines = ["## The camera under corruption", "",
             f"The recogniser on its {m['n_test']} test photos (never trained on): clean accuracy "
             f"{m['clean.accuracy']:.3f} [{m['clean.lo']:.3f}, {m['clean.hi']:.3f}], ECE {m['clean.ece']:.3f} after one "
             f"temperature ({m['temperature']:.2f}) fitted on the clean validation photos ({m['clean.ece_uncalibrated']:.3f} "
             f"before it; on the validation photos {m['val.ece_uncalibrated']:.3f} -> {m['val.ece']:.3f}; the "
             f"reliability diagram is in the figure). Under each corruption "
             f"(accuracy per severity; [{cfg.verdict.confidence:.0%} interval] at the highest; largest ECE, of the "
             f"probabilities and of what the fusion receives: a frame the quality gates refuse carries no evidence, "
             f"uniform probabilities, clean {m['clean.ece_gated']:.3f}; the share of the highest's frames that pass the "
             f"gates, against {m['clean.passes_gate']:.3f} of the clean ones):", "",
             "| corruption | " + " | ".join(f"severity {s}" for s in sev)
             + " | interval at the highest | ECE up to | ECE as fused, up to | pass the gates |",
             "|---|" + "---|" * (len(sev) + 4)]
    mapped = "accuracy_mapped" in table
    for kind, g in table.groupby("corruption", sort=False):
        g = g.set_index("severity")
        top = g.loc[sev[-1]]
        lines.append(f"| {kind} | " + " | ".join(f"{g.loc[s, 'accuracy']:.3f}" for s in sev)
                     + f" | [{top['lo']:.3f}, {top['hi']:.3f}] | {g['ece'].max():.3f} | {g['ece_gated'].max():.3f} "
                     f"| {top['passes_gate']:.3f} |")
        if mapped:
            lines.append(f"| {kind}, mapped | " + " | ".join(f"{g.loc[s, 'accuracy_mapped']:.3f}" for s in sev)
                         + f" | — | {g['ece_mapped'].max():.3f} | — | — |")
    if mapped:
        lines += ["", f"The rows \"mapped\": the same model reading each frame auto-contrast mapped (`camera.mapped_view`, "
                  f"the fused filter's second camera view; its own temperature {m['mapped.temperature']:.2f}, fitted on "
                  f"the mapped validation photos): clean {m['clean.accuracy_mapped']:.3f}, ECE {m['clean.ece_mapped']:.3f}."]
    return lines + ["", "Chance is 1 / (number of roads). `results/camera/corruption.csv`; "
                        "[the figure](figures/camera_corruption.png).", ""]


def fusion_lines(cfg) -> list[str]:
    """The route recognised by camera, response, average and the fused filter: clean, and the camera failing."""
    f, m = cfg.fusion, read_json(paths.FUSION_METRICS)
    s = pd.read_csv(paths.FUSION_SUMMARY)
    conf = f"{cfg.verdict.confidence:.0%}"

    def iv(row, key, scale=1.0, fmt=".3f"):
        return f"{scale * row[key]:{fmt}} [{scale * row[key + '_lo']:{fmt}}, {scale * row[key + '_hi']:{fmt}}]"

    lines = ["## Camera and response fused on the route", "",
             f"`control.route` over {f.route_realisations} fresh realisations (mean [{conf} interval] over them); the "
             f"camera fails from {f.failure_start:.0%} of the route for {f.failure_share:.0%} of it under each "
             f"corruption of the camera study, at each severity. The response reads {f.response_window_s:g} s windows "
             "(`fusion.response_window_s`). Frames are scored against the road under the wheel; "
             "the route objective is eq. 4.1 per segment against the passive car (oracle = the true road's current). "
             f"The fused filter's weighting was chosen on {f.fit.routes} validation routes with the validation photos "
             "and three camera failures of no corruption's making (`fusion.fit`, `results/fusion/fit.csv`): response "
             f"evidence {m['fit.response_evidence']:g} per frame the camera sees (on a frame its gate refuses, up to whole as the camera has given nothing over the trust's span), the camera's trust "
             + ("not checked" if m["fit.trust_scale"] is None else
                f"falling from {m['fit.trust_scale']:g} x the clean camera's agreement with the response "
                f"({m['fit.clean_agreement']:.3f}"
                + (f"; mapped {m['fit.clean_agreement_mapped']:.3f}" if "fit.clean_agreement_mapped" in m else "")
                + f") to chance, averaged over {m['fit.agreement_s']:g} s") + "."
             + (" The fused filter reads the camera twice, each frame as it comes and auto-contrast mapped "
                "(`camera.mapped_view`), each view a branch with its own failure state and trust, sharing the frame's "
                "evidence; the camera and the average read the frame as it comes." if "fit.clean_agreement_mapped" in m
                else ""), "",
             "| camera | strategy | frame accuracy | while failing | − the better branch | time to switch [s] | "
             "objective over the oracle's |", "|---|---|---|---|---|---|---|"]
    shown = s[s["camera"].isin(["clean", *[c for c in s["camera"].unique() if c.endswith(f"/{max(cfg.camera.severities)}")]])]
    for r in shown[shown["strategy"] != "oracle"].to_dict("records"):
        failing = "—" if r["camera"] == "clean" else iv(r, "accuracy_failing")
        lines.append(f"| {r['camera']} | {r['strategy']} | {iv(r, 'accuracy')} | {failing} | {iv(r, 'vs_better', fmt='+.3f')} "
                     f"| {r['switch_s']:.2f} | {iv(r, 'objective_vs_oracle', 100, '+.2f')} % |")
    lines += ["", f"Camera clean: fused − camera {m['clean.fused_minus_camera']:+.4f}. Camera failing (every corruption "
              f"and severity, `results/fusion/summary.csv`): the fused filter's accuracy while failing minus the better "
              f"branch's is {m['failing.worst_vs_better']:+.4f} at worst ({m['failing.worst_vs_better_condition']}); its "
              f"route objective is {100 * m['failing.objective_vs_oracle_mean']:+.2f} % over the oracle's on average "
              f"(at worst {100 * m['failing.objective_vs_oracle_worst']:+.2f} %), the camera-only car's "
              f"{100 * m['failing.camera_objective_vs_oracle_mean']:+.2f} %.", ""]
    return lines


def response_lines(cfg) -> list[str]:
    """Recognition beyond the camera: the response recogniser's accuracy (intervals over test drives), against
    window length and speed, and its calibration. The fusion with the camera is not built yet; this says so."""
    r, m = cfg.response, read_json(paths.RESPONSE_METRICS)
    wl, sp = pd.read_csv(paths.RESPONSE_WINDOWS), pd.read_csv(paths.RESPONSE_SPEEDS)
    conf = f"{cfg.verdict.confidence:.0%}"

    def acc(k: str, base: str) -> str:
        return f"{m[f'{k}.{base}_drive_mean']:.3f} [{m[f'{k}.{base}_lo']:.3f}, {m[f'{k}.{base}_hi']:.3f}]"

    lines = ["## Recognition beyond the camera: the road from the car's own response", "",
             f"The quarter car's sensors ({', '.join(r.signals)} and speed, {r.sample_rate_hz:g} Hz, with noise and a "
             f"bias per drive) over fresh ISO 8608 drives of each road's class (roughness: `{r.roughness}`), the GA's "
             f"currents switched every {r.current_switch_s:g} s; {m[f'{r.model}.n_test_drives']} test drives, "
             f"{len(r.test_speeds_m_s)} of their speeds never trained on. Accuracy: mean over test drives "
             f"[{conf} interval]; ECE after temperature scaling on the validation drives.", "",
             f"| model ({r.window_s:g} s windows) | test accuracy | at speeds never trained on | ECE | "
             "largest error [ISO classes] |", "|---|---|---|---|---|"]
    for k in ("linear", "cnn"):
        chosen = " (used)" if k == r.model else ""
        lines.append(f"| {k}{chosen} | {acc(k, 'accuracy')} | {acc(k, 'accuracy_unseen')} | {m[f'{k}.ece']:.3f} | "
                     f"{m[f'{k}.max_class_distance']} |")
    d, lo, hi = m["linear_minus_cnn"], m["linear_minus_cnn_lo"], m["linear_minus_cnn_hi"]
    call = "the linear model is better" if lo > 0 else "the CNN is better" if hi < 0 else "no difference"
    chosen = wl[wl["model"] == r.model]
    lines += ["", f"Linear minus CNN, paired over the test drives: {d:+.4f} [{lo:+.4f}, {hi:+.4f}]: {call}.",
              f"Against window length ({r.model}): " + ", ".join(
        f"{w.window_s:g} s {w.accuracy:.3f} [{w.lo:.3f}, {w.hi:.3f}]" for w in chosen.itertuples()) + ".",
        f"Against speed: lowest {sp['accuracy'].min():.3f} at {sp.loc[sp['accuracy'].idxmin(), 'speed_m_s']:g} m/s, "
        f"highest {sp['accuracy'].max():.3f} at {sp.loc[sp['accuracy'].idxmax(), 'speed_m_s']:g} m/s "
        "(`results/response/speed.csv`).",
        ""]
    return lines


def markdown(cfg) -> str:
    table4 = pd.read_csv(paths.TABLE4_CSV)
    cls, ae = read_json(paths.CLASSIFIER_METRICS), read_json(paths.AE_METRICS)
    abl, ctl = read_json(paths.ABLATION_METRICS), read_json(paths.CONTROL_METRICS)
    source = cfg.data.source
    lines = ["# Reproduction of Sun & Cong (2021) — roadsense", "",
             f"Preset `{cfg.preset}` · data source `{source}` · git commit `{git_commit()}` · "
             f"params hash `{cfg.params_hash()}`. Regenerated by the DAG (`reproduction` stage); "
             "every number below is read from `results/`.", "",
             "## Does semi-active control pay?", "",
             verdict_report.paragraph(cfg, pd.read_csv(paths.VERDICT_BEST),
                                      verdict_report.table4_reached(cfg, pd.read_csv(paths.VERDICT_OPTIMA))),
             "", "The map, every law, the travel limit, tyre lift-off and the route with intervals: "
             "[verdict.md](verdict.md).", "",
             "## Table 4 — optimised control current", "",
             "| road | w1 | w2 | ours [A] | paper [A] | BA ratio | SWS ratio | DTD ratio |", "|---|---|---|---|---|---|---|---|"]
    for r in table4.itertuples():
        paper = "—" if pd.isna(r.paper_current_a) else f"{r.paper_current_a:.4f}"
        lines.append(f"| {r.road} | {r.w1:g} | {r.w2:g} | {r.current_a:.4f} | {paper} | {r.ratio_body_accel:.3f} | "
                     f"{r.ratio_suspension_deflection:.3f} | {r.ratio_tyre_deflection:.3f} |")
    study = read_json(paths.ASSUMPTIONS_METRICS)
    lines += ["", "Ratios: semi-active / passive RMS (below 1 = better than passive). The paper gives no ratios, "
              "only Figs. 11–12.", "",
              f"Under the paper's unstated assumptions ([assumptions.md](assumptions.md): road realisations, speed, "
              f"roughness within the class, eq. 2.2's k·x, the spring, the passive reference), "
              f"{study['n_sets_all_paper_inside']} of {study['n_sets']} assumption sets put all four paper currents "
              f"inside their 5–95 % bands over {cfg.assumptions.seeds} realisations; of section 4.2's claims under "
              f"params.yaml's set, {claim_counts(study)}.", "",
              "## Road recognition", "",
              "| | ours | paper |", "|---|---|---|",
              f"| validation accuracy ({cls['input']} input, {cls['n_val']} images) | {cls['accuracy']:.4f} | "
              f"{PAPER_ACCURACY} |",
              f"| macro F1 | {cls['macro_f1']:.4f} | — |",
              f"| autoencoder validation PSNR | {ae['val_psnr_db']:.2f} dB | — |", "",
              *_external(cfg),
              *_claim_lines(cfg, table4)]
    lines += ["## Ablation — does the autoencoder make CNN training more efficient?", "",
              "Same classifier params (epochs, batch, lr, seed) for both inputs.", "",
              "| CNN input | validation accuracy | CNN training [s] | iterations to 90 % val. accuracy | autoencoder training [s] |",
              "|---|---|---|---|---|"]
    for name in ("decoded", "raw"):
        a = abl[name]
        reach = "never" if a["iterations_to_90"] is None else str(a["iterations_to_90"])
        extra = f"{a['autoencoder_s']:.1f}" if name == "decoded" else "—"
        lines.append(f"| {name} | {a['accuracy']:.4f} | {a['train_s']:.1f} | {reach} | {extra} |")
    lines += ["", f"Paper's claim (section 1, contribution 1): the autoencoder 'greatly reduces the amount of training "
              f"data and improves the training efficiency'. Here: {abl['verdict']}", "",
              "## Recognition in the loop (Fig. 8) on a route", "",
              f"{ctl['route_length_m']:.0f} m, {ctl['duration_s']:.1f} s, {ctl['n_frames']} camera frames, frame "
              f"recognition accuracy {ctl['recognition_accuracy']:.3f}; best single fixed current "
              f"{ctl['fixed_current_a']:.4f} A.", "",
              "| strategy | route objective (eq. 4.1, per-segment weights) | RMS body accel [m/s²] | RMS suspension defl. [mm] | RMS tyre defl. [mm] | time off the oracle's current [s] |",
              "|---|---|---|---|---|---|"]
    for s in ("passive", "fixed", "recognition", "oracle"):
        v = ctl[s]
        wrong = "—" if s == "passive" else f"{v['wrong_current_s']:.2f}"
        lines.append(f"| {s} | {v['objective']:.4f} | {v['rms_body_accel']:.4f} | {v['rms_suspension_deflection'] * 1e3:.3f} | "
                     f"{v['rms_tyre_deflection'] * 1e3:.3f} | {wrong} |")
    seg = pd.read_csv(paths.CONTROL_SEGMENTS)
    seg = seg[seg["strategy"] == "recognition"]
    vd = pd.read_csv(paths.CONTROL_VOTE_DELAY)
    delays = sorted(vd["response_time_s"].unique())
    lines += ["", "Per segment: `results/control/segments.csv`. The objective is each segment's eq. 4.1 against the "
              "passive car on that segment, time-weighted (passive = 1).", "",
              f"Frame accuracy per segment ({ctl.get('n_photos', '?')} test photos for {ctl['n_frames']} frames): "
              + ", ".join(f"{r.segment + 1} {r.road} {r.recognition_accuracy:.2f}" for r in seg.itertuples()) + ".", "",
              "This one route is one realisation and one draw of test photos; the intervals over "
              f"{cfg.verdict.route_realisations} realisations follow below.", "",
              "Route objective by vote length (frames) and actuator response time:", "",
              "| vote frames | " + " | ".join(f"{d * 1e3:g} ms" for d in delays) + " | commanded type right |",
              "|---|" + "---|" * (len(delays) + 1)]
    for k, g in vd.groupby("vote_frames"):
        obj = g.set_index("response_time_s")["objective"]
        lines.append(f"| {k} | " + " | ".join(f"{obj[d]:.4f}" for d in delays) + f" | {g['command_accuracy'].iloc[0]:.3f} |")
    lines += ["", "#" + verdict_report.route_lines(cfg, pd.read_csv(paths.VERDICT_ROUTE_SUMMARY))[0],
              *verdict_report.route_lines(cfg, pd.read_csv(paths.VERDICT_ROUTE_SUMMARY))[1:], "",
              *_baselines(cfg, ctl),
              *camera_lines(cfg),
              *response_lines(cfg),
              *fusion_lines(cfg),
              "## Decisions where the paper is silent", ""]
    lines += [f"- {d}" for d in decisions(cfg)]
    lines += ["", "## Figures", ""]
    reports = Path(paths.REPRODUCTION_MD).parent
    lines += [f"- [{title}]({Path(p).relative_to(reports).as_posix()})" for p, title in paths.FIGURES.items()]
    return "\n".join(lines) + "\n"
