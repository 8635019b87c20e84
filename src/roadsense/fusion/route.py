"""The route of Fig. 8 recognised by camera, response and their fusion, over fresh realisations, with the camera
clean and failing over a stretch of the route, and each strategy's recogniser choosing the current.

Per realisation: each road of control.route is a fresh ISO 8608 realisation (roughness as response.roughness),
driven at its speed with the damper at the road's GA current (the oracle's: the recognisers' choices do not feed
back into what the sensors read); the car's sensors as in response_data. Per camera frame (control.frame_rate_hz):
- the camera's calibrated probabilities for a test photo of the road `control.preview_m` ahead (one photo per
  `control.photo_every_m`, results/camera/probabilities.npz), the corrupted photo's inside the failing stretch;
  none for a frame the camera's quality gate refuses (vision/quality.py);
- the response's calibrated probabilities for the latest whole window (fusion.response_window_s) of the sensors
  (results/response/model_route.pt).
Strategies: the camera, the response (each with the loop's vote, control.vote_frames), their average, and the
fused filter (filter.py, its camera frames weighted by trust.py, the weighting chosen on validation routes by fit()),
and the oracle (the true road). Frames are scored against the road under
the wheel, from the first frame with a response window on; the current follows each strategy's road through the
actuator, and the route objective is eq. 4.1 per segment against the passive car (control.drive), as in the loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control import drive as dr
from ..control import route as rt
from ..response import features as F
from ..response.signals import sense
from ..roads import iso8608, profile
from ..suspension import actuator as act
from ..suspension import metrics
from ..suspension import quarter_car as qc
from . import trust

STRATEGIES = ("camera", "response", "average", "fused", "oracle")


def realisation(cfg, n: int) -> rt.Route:
    """Route realisation n: a fresh realisation of each road, long enough for its segments."""
    f, iso, dt = cfg.fusion, cfg.iso8608, cfg.simulation.dt_s
    used = list(dict.fromkeys(s.road for s in cfg.control.route))
    rng = np.random.default_rng([f.seed, n])
    profiles = {}
    for r in used:
        gm = iso.gd_n0_m3[cfg.road(r).iso_class]
        gd = gm if cfg.response.roughness == "geomean" else gm * 2.0 ** rng.uniform(-1.0, 1.0)
        length = sum(s.length_m for s in cfg.control.route if s.road == r) + 1.0
        profiles[r] = iso8608.synthesize(length, profile.spacing_m(cfg.road(r).speed_m_s, dt), gd, iso.band_cycles_per_m,
                                         iso8608.realisation_seed(f.seed0 + n, r), iso.n0_cycles_per_m, iso.waviness)
    return rt.build([(s.road, s.length_m) for s in cfg.control.route], profiles, {r: cfg.road(r).speed_m_s for r in used})


def response_probabilities(cfg, rs: dr.RouteSetup, currents: np.ndarray, recognise, f_t: np.ndarray, seed: int):
    """Per frame the response's probabilities for the latest whole window before it (NaN before the first)."""
    r, w = cfg.response, cfg.fusion.response_window_s
    speed = rs.route.speed_m_s[rs.segment]
    s = sense(cfg, rs.road_half, speed, currents, seed)
    sig = np.stack([s[name] for name in r.signals] + [s["speed"]])
    feats, raw, starts = F.windows_of(sig, r.sample_rate_hz, w, 1.0 / cfg.control.frame_rate_hz,
                                      list(range(len(r.signals))))
    ends = cfg.simulation.settle_s + (starts + int(round(w * r.sample_rate_hz))) / r.sample_rate_hz
    prob = recognise(feats, raw)
    idx = np.searchsorted(ends, f_t, side="right") - 1
    out = np.full((len(f_t), prob.shape[1]), np.nan)
    out[idx >= 0] = prob[idx[idx >= 0]]
    return out, (ends[0] if len(ends) else np.inf)


def camera_frames(cfg, route: rt.Route, f_t: np.ndarray, labels: np.ndarray, classes: list[str], rng) -> np.ndarray:
    """Per frame the index of the test photo it shows (one per photo_every_m of the road ahead)."""
    c = cfg.control
    seen = rt.seen_segments(route, f_t, c.preview_m)
    stretch, _ = rt.photo_stretches(route, f_t, c.preview_m, c.photo_every_m)
    photo = {}
    for sid in np.unique(stretch):
        k = classes.index(route.roads[seen[np.argmax(stretch == sid)]])
        photo[sid] = int(rng.choice(np.flatnonzero(labels == k)))
    return np.array([photo[s] for s in stretch])


def failing(cfg, f_t: np.ndarray, duration_s: float) -> np.ndarray:
    f = cfg.fusion
    lo = f.failure_start * duration_s
    return (f_t >= lo) & (f_t < lo + f.failure_share * duration_s)


UNKNOWN = -1   # a strategy's road before its branch's first output: no recognition yet


def voted(prob: np.ndarray, k: int) -> np.ndarray:
    """The loop's switching rule on one branch's argmax (a frame with no output keeps the last command; before the
    branch's first output, UNKNOWN: the response's first window ends settle_s + its warm-up + the window into the
    route, inside the scored part, and taking that output there would see the future)."""
    pred = np.where(np.isnan(prob).any(axis=1), UNKNOWN, np.nan_to_num(prob).argmax(axis=1))
    for i in range(1, len(pred)):
        if pred[i] == UNKNOWN:
            pred[i] = pred[i - 1]
    return rt.majority_vote(pred, k)


def commanded(pred: np.ndarray, current_of: np.ndarray) -> np.ndarray:
    """The current each frame's road calls for; UNKNOWN: the mean of the roads' currents (no road is more likely)."""
    return np.where(pred == UNKNOWN, current_of.mean(), current_of[np.maximum(pred, 0)])


def switch_times(route: rt.Route, f_t: np.ndarray, truth: np.ndarray, pred: np.ndarray) -> list[float]:
    """Per road change, the time from the wheel reaching the new road to the first frame the strategy names it
    (the segment's duration when it never does)."""
    out = []
    for j in range(1, len(route.roads)):
        if route.roads[j] == route.roads[j - 1]:
            continue
        t0, t1 = route.start_s[j], route.start_s[j + 1]
        inside = (f_t >= t0) & (f_t < t1)
        hit = np.flatnonzero(inside & (pred == truth))
        out.append(float(f_t[hit[0]] - t0) if len(hit) else float(t1 - t0))
    return out


def rates(cfg) -> tuple[float, tuple[float, float], float]:
    """The filter's per-frame probabilities of a road change, each branch (camera, response) failing, and a
    branch coming back."""
    f, dt = cfg.fusion, 1.0 / cfg.control.frame_rate_hz

    def p(rate):
        return float(-np.expm1(-rate * dt))
    return p(f.change_rate_per_s), (p(f.camera_fail_rate_per_s), p(f.response_fail_rate_per_s)), p(f.recover_rate_per_s)


VALIDATION = 1000   # validation routes are realisations VALIDATION, VALIDATION + 1, ...: none shared with the reported
FAILURES = ("wrong", "stuck", "blind")   # the camera failures the fit guards against (no corruption of the study)


@dataclass
class Drive:
    """One route realisation driven: its sensors' response probabilities per frame, the truth, and what is scored."""
    route: rt.Route
    rs: dr.RouteSetup
    f_t: np.ndarray
    resp: np.ndarray        # (frames, K) response probabilities (NaN before the first window)
    ref: np.ndarray         # the response-only filter's posteriors (trust.reference)
    truth: np.ndarray       # the road under the wheel per frame
    under: np.ndarray       # the road under the wheel per simulation step
    scored: np.ndarray      # frames with a response window on
    bad: np.ndarray         # frames inside the camera's failing stretch


def drive(cfg, n: int, classes: list[str], recognise, current_of: np.ndarray) -> Drive:
    f, c = cfg.fusion, cfg.control
    route = realisation(cfg, n)
    rs = dr.drive(cfg, route)
    under = np.array([classes.index(route.roads[j]) for j in rs.segment])
    f_t = rt.frame_times(route, c.frame_rate_hz)
    resp, first = response_probabilities(cfg, rs, current_of[under], recognise, f_t, f.seed0 + 500_000 + n)
    truth = np.array([classes.index(route.roads[j]) for j in route.segment_at(route.position(f_t))])
    return Drive(route, rs, f_t, resp, trust.reference(resp, *_rates_lag(cfg)), truth, under, f_t >= first,
                 failing(cfg, f_t, route.duration_s))


def generic_failure(kind: str, cam: np.ndarray, photos: np.ndarray, bad: np.ndarray, probs: np.ndarray,
                    labels: np.ndarray, rng) -> np.ndarray:
    """The camera's frames with a failure of no corruption's making inside the failing stretch: "wrong" shows each
    photo's probabilities for a photo of another road, "stuck" for photos of one other road all along (a photo whose
    first frame is inside, all its frames), "blind" none. cam: the clean frames' probabilities (NaN where gated),
    (frames, K) or (frames, views, K); probs, labels: the photos' ((photos, K) or (photos, views, K): every view of
    the frame fails alike)."""
    out = cam.copy()
    if kind == "blind":
        out[bad] = np.nan
        return out
    k = probs.shape[-1]
    stuck = int(rng.integers(k))
    runs = trust.photo_runs(photos)
    first = np.r_[True, runs[1:] != runs[:-1]]
    for run in runs[first & bad]:     # a photo fails whole when its first frame is inside the stretch
        frames = runs == run
        true = labels[photos[frames][0]]
        other = stuck if kind == "stuck" and stuck != true else int(rng.choice([j for j in range(k) if j != true]))
        out[frames] = probs[int(rng.choice(np.flatnonzero(labels == other)))]
    return out


def views(camera: dict, cond: str) -> np.ndarray:
    """(photos, views, K): the camera's probabilities of its photos under `cond`, the frame as it comes and, where
    the camera stage read it mapped too (camera.mapped_view: "mapped/<cond>"), mapped."""
    return np.stack([camera[cond]] + ([camera[f"mapped/{cond}"]] if f"mapped/{cond}" in camera else []), axis=1)


def conditions(camera: dict) -> list[str]:
    """The camera conditions of the camera stage's probabilities: "clean", "<corruption>/<severity>", ..."""
    return [k for k in camera if not k.startswith(("ok/", "mapped/"))]


def _camera(camera: dict, photos: np.ndarray, bad: np.ndarray, cond: str) -> np.ndarray:
    """Per frame the camera's probabilities (frames, views, K) under `cond` inside the failing stretch (clean
    outside), NaN where the quality gate refuses the frame (no evidence from a frame unlike the training photos)."""
    cam_p, gate = views(camera, "clean")[photos], camera["ok/clean"][photos].copy()
    if cond != "clean":
        cam_p[bad], gate[bad] = views(camera, cond)[photos[bad]], camera[f"ok/{cond}"][photos[bad]]
    cam_p[~gate] = np.nan
    return cam_p


def validation_drives(cfg, camera: dict, labels: np.ndarray, classes: list[str], recognise, currents: dict[str, float],
                      progress=None) -> tuple[list[Drive], list[np.ndarray], list[np.ndarray]]:
    """The fusion.fit.routes validation routes driven, the validation photo each frame shows, and the clean camera's
    probabilities per frame and view (NaN where gated)."""
    f = cfg.fusion
    current_of = np.array([currents[r] for r in classes])
    drives, photos, cams = [], [], []
    for j in range(f.fit.routes):
        d = drive(cfg, VALIDATION + j, classes, recognise, current_of)
        ph = camera_frames(cfg, d.route, d.f_t, labels, classes, np.random.default_rng([f.seed, VALIDATION + j, 1]))
        drives.append(d)
        photos.append(ph)
        cams.append(_camera(camera, ph, d.bad, "clean"))
        if progress:
            progress()
    return drives, photos, cams


def fit(cfg, camera: dict, labels: np.ndarray, classes: list[str], recognise, currents: dict[str, float],
        progress=None, factor=None) -> tuple[trust.Weighting, float, list[dict]]:
    """The fused filter's weighting chosen on fusion.fit.routes validation routes with the validation photos
    (camera: "clean", "ok/clean" and, with a mapped view, "mapped/clean" of those photos, labels): the candidate of
    fusion.fit whose worst margin is largest, each margin in units of its tolerance — clean: fused - camera frame
    accuracy (clean_tolerance); each of FAILURES over the failing stretch: fused - the better branch
    (failing_tolerance). Returns it, each camera view's clean agreement with the response, and a row per candidate.
    factor: as in fused()."""
    f, c = cfg.fusion, cfg.control
    drives, photos, cams = validation_drives(cfg, camera, labels, classes, recognise, currents, progress)
    refs = [d.ref for d in drives]
    clean = tuple(trust.clean_agreement([cam[:, v] for cam in cams], refs) for v in range(cams[0].shape[1]))
    rng = np.random.default_rng([f.seed, VALIDATION, 2])   # not [seed, VALIDATION]: validation route 0's roughness
    conds = {"clean": cams} | {kind: [generic_failure(kind, cam, ph, d.bad, views(camera, "clean"), labels, rng)
                                      for cam, ph, d in zip(cams, photos, drives)] for kind in FAILURES}

    def accuracy(pred, d, failing_only):
        keep = d.scored & d.bad if failing_only else d.scored
        return float((pred == d.truth)[keep].mean())

    def mean_acc(preds, failing_only):
        return float(np.mean([accuracy(p, d, failing_only) for p, d in zip(preds, drives)]))

    response = [voted(d.resp, c.vote_frames) for d in drives]
    branch = {cond: (mean_acc([voted(cam[:, 0], c.vote_frames) for cam in cams_], cond != "clean"),
                     mean_acc(response, cond != "clean")) for cond, cams_ in conds.items()}
    rows, best = [], None
    for w in candidates(f.fit):
        row = {"response_evidence": w.response_evidence, "trust_scale": w.trust_scale, "agreement_s": w.agreement_s}
        margins = []
        for cond, cams_ in conds.items():
            acc = mean_acc([fused(cfg, w, cam, d, ph, clean, factor) for cam, d, ph in zip(cams_, drives, photos)],
                           cond != "clean")
            better = branch[cond][0] if cond == "clean" else max(branch[cond])
            row[f"{cond}.fused"], row[f"{cond}.vs_better"] = acc, acc - better
            margins.append((acc - better) / (f.fit.clean_tolerance if cond == "clean" else f.fit.failing_tolerance))
        row["criterion"] = float(min(margins))
        rows.append(row)
        if best is None or row["criterion"] > best[0]:
            best = (row["criterion"], w)
    return best[1], clean, rows


def candidates(fit_cfg) -> list[trust.Weighting]:
    """Every combination of fusion.fit's lists (one agreement window when the trust check is off)."""
    out = []
    for scale in fit_cfg.trust_scale:
        for window in (fit_cfg.agreement_s if scale is not None else fit_cfg.agreement_s[:1]):
            out += [trust.Weighting(float(r), scale, float(window)) for r in fit_cfg.response_evidence]
    return out


def _rates_lag(cfg):
    return rates(cfg), int(round(cfg.fusion.response_window_s * cfg.control.frame_rate_hz))


def fused(cfg, weighting: trust.Weighting, cam: np.ndarray, d: Drive, photos: np.ndarray, clean: float,
          factor=None) -> np.ndarray:
    """The fused filter's road per frame on drive d, the camera's frames `cam` ((frames, views, K); NaN: gated)
    showing `photos`; `clean`: each view's clean agreement (fit()); factor(cam, d, photos) -> an extra weight per
    camera frame (trust.Weighting.fuse's camera_factor), or None."""
    rates_, lag = _rates_lag(cfg)
    pred = weighting.fuse(cam, d.resp, d.ref, photos, rates_, lag, cfg.control.frame_rate_hz, cfg.fusion.camera_evidence,
                          clean, factor(cam, d, photos) if factor else None).argmax(axis=1)
    evidence = ~np.isnan(cam.reshape(len(cam), -1)).any(axis=1) | ~np.isnan(d.resp).any(axis=1)
    pred[np.cumsum(evidence) == 0] = UNKNOWN      # as voted(): no road before either branch says one (not road 0)
    return pred


def study(cfg, camera: dict, labels: np.ndarray, classes: list[str], recognise, currents: dict[str, float],
          weighting: trust.Weighting, clean: float, progress=None, factor=None) -> list[dict]:
    """Rows per realisation x camera condition x strategy: frame accuracy (all scored frames, and inside the
    failing stretch), mean time to switch, the route objective. camera: condition ("clean", or "<corruption>/<severity>")
    -> (photos, K) calibrated probabilities of the test photos (labels), "mapped/<condition>" those of the frames
    mapped (the fused filter's second view, where the camera stage made it), and "ok/<condition>" -> (photos,)
    whether each passes the camera's quality gate (a frame that does not gives no camera evidence to any strategy);
    the camera, its average with the response and the votes read the frame as it comes;
    recognise(features, raw windows) -> the response's calibrated probabilities; currents: each road's GA current;
    weighting, clean: the fused filter's (fit()); factor: as in fused()."""
    f, c, dt = cfg.fusion, cfg.control, cfg.simulation.dt_s
    car, actuator = metrics.car_from(cfg), act.Actuator.of(cfg)
    current_of = np.array([currents[r] for r in classes])
    rows = []
    for n in range(f.route_realisations):
        d = drive(cfg, n, classes, recognise, current_of)
        photos = camera_frames(cfg, d.route, d.f_t, labels, classes, np.random.default_rng([f.seed, n, 1]))

        def score(pred: np.ndarray, cmd: np.ndarray) -> dict:
            tr = qc.trace(d.rs.road_half, dt, car, metrics.mr_damper_from(cfg, act.apply(cmd, dt, actuator)))
            right = pred == d.truth
            inside = d.scored & d.bad
            return {"accuracy": float(right[d.scored].mean()),
                    "accuracy_failing": float(right[inside].mean()) if inside.any() else np.nan,
                    "switch_s": float(np.mean(switch_times(d.route, d.f_t, d.truth, pred))),
                    "objective": d.rs.score(cfg, tr)[1]}

        def by_frames(pred: np.ndarray) -> dict:
            return score(pred, rt.schedule(d.rs.t, d.f_t, commanded(pred, current_of)))

        # the response and the oracle never see the camera: driven once, the same row under every condition
        same = {"response": by_frames(voted(d.resp, c.vote_frames)), "oracle": score(d.truth, current_of[d.under])}
        for cond in conditions(camera):
            cam_v = _camera(camera, photos, d.bad, cond)
            cam_p = cam_v[:, 0]
            both = np.stack([cam_p, d.resp])
            seen = (~np.isnan(both)).sum(axis=0)
            avg = np.where(seen > 0, np.nansum(both, axis=0) / np.maximum(seen, 1), np.nan)   # one branch if one saw
            results = {"camera": by_frames(voted(cam_p, c.vote_frames)), "response": same["response"],
                       "average": by_frames(voted(avg, c.vote_frames)),
                       "fused": by_frames(fused(cfg, weighting, cam_v, d, photos, clean, factor)),
                       "oracle": same["oracle"]}
            rows += [{"realisation": n, "camera": cond, "strategy": name, **r} for name, r in results.items()]
        if progress:
            progress()
    return rows
