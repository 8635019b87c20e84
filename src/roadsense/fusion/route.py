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
fused filter (filter.py), and the oracle (the true road). Frames are scored against the road under
the wheel, from the first frame with a response window on; the current follows each strategy's road through the
actuator, and the route objective is eq. 4.1 per segment against the passive car (control.drive), as in the loop.
"""

from __future__ import annotations

import numpy as np

from ..control import drive as dr
from ..control import route as rt
from ..response import features as F
from ..response.signals import sense
from ..roads import iso8608, profile
from ..suspension import actuator as act
from ..suspension import metrics
from ..suspension import quarter_car as qc
from .filter import forward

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


def voted(prob: np.ndarray, k: int) -> np.ndarray:
    """The loop's switching rule on one branch's argmax (a frame with no output keeps the last command)."""
    pred = np.where(np.isnan(prob).any(axis=1), -1, np.nan_to_num(prob).argmax(axis=1))
    first = np.argmax(pred >= 0) if (pred >= 0).any() else len(pred)
    pred[:first] = pred[first] if first < len(pred) else 0
    for i in range(first, len(pred)):
        if pred[i] < 0:
            pred[i] = pred[i - 1]
    return rt.majority_vote(pred, k)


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


def study(cfg, camera: dict, labels: np.ndarray, classes: list[str], recognise, currents: dict[str, float],
          progress=None) -> list[dict]:
    """Rows per realisation x camera condition x strategy: frame accuracy (all scored frames, and inside the
    failing stretch), mean time to switch, the route objective. camera: condition ("clean", or "<corruption>/<severity>")
    -> (photos, K) calibrated probabilities of the test photos (labels), and "ok/<condition>" -> (photos,) whether
    each passes the camera's quality gate (a frame that does not gives no camera evidence to any strategy);
    recognise(features, raw windows) -> the response's calibrated probabilities; currents: each road's GA current."""
    f, c, dt = cfg.fusion, cfg.control, cfg.simulation.dt_s
    car, actuator = metrics.car_from(cfg), act.Actuator.of(cfg)
    current_of = np.array([currents[r] for r in classes])
    change_p, fail_p, recover_p = rates(cfg)
    weights = (f.camera_evidence, f.response_evidence)
    lag = int(round(f.response_window_s * c.frame_rate_hz))      # frames a response window spans
    rows = []
    for n in range(f.route_realisations):
        route = realisation(cfg, n)
        rs = dr.drive(cfg, route)
        under = np.array([classes.index(route.roads[j]) for j in rs.segment])
        f_t = rt.frame_times(route, c.frame_rate_hz)
        resp_p, first = response_probabilities(cfg, rs, current_of[under], recognise, f_t, f.seed0 + 500_000 + n)
        truth = np.array([classes.index(route.roads[j]) for j in route.segment_at(route.position(f_t))])
        scored, bad = f_t >= first, failing(cfg, f_t, route.duration_s)
        photos = camera_frames(cfg, route, f_t, labels, classes, np.random.default_rng([f.seed, n, 1]))
        def score(pred: np.ndarray, cmd: np.ndarray) -> dict:
            tr = qc.trace(rs.road_half, dt, car, metrics.mr_damper_from(cfg, act.apply(cmd, dt, actuator)))
            right = pred == truth
            return {"accuracy": float(right[scored].mean()),
                    "accuracy_failing": float(right[scored & bad].mean()) if (scored & bad).any() else np.nan,
                    "switch_s": float(np.mean(switch_times(route, f_t, truth, pred))), "objective": rs.score(cfg, tr)[1]}

        def by_frames(pred: np.ndarray) -> dict:
            return score(pred, rt.schedule(rs.t, f_t, current_of[pred]))

        # the response and the oracle never see the camera: driven once, the same row under every condition
        same = {"response": by_frames(voted(resp_p, c.vote_frames)), "oracle": score(truth, current_of[under])}
        for cond in (k for k in camera if not k.startswith("ok/")):
            cam_p = camera["clean"][photos].copy()
            gate = camera["ok/clean"][photos].copy()
            if cond != "clean":
                cam_p[bad], gate[bad] = camera[cond][photos[bad]], camera[f"ok/{cond}"][photos[bad]]
            cam_p[~gate] = np.nan           # the quality gate: no evidence from a frame unlike the training photos
            fused, _ = forward(cam_p, resp_p, change_p, fail_p, recover_p, weights, lag)
            both = np.stack([cam_p, resp_p])
            seen = (~np.isnan(both)).sum(axis=0)
            avg = np.where(seen > 0, np.nansum(both, axis=0) / np.maximum(seen, 1), np.nan)   # one branch if one saw
            results = {"camera": by_frames(voted(cam_p, c.vote_frames)), "response": same["response"],
                       "average": by_frames(voted(avg, c.vote_frames)), "fused": by_frames(fused.argmax(axis=1)),
                       "oracle": same["oracle"]}
            rows += [{"realisation": n, "camera": cond, "strategy": name, **r} for name, r in results.items()]
        if progress:
            progress()
    return rows
