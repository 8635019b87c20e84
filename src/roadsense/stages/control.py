"""The `control` stage: recognition in the loop (Fig. 8) on a route, against passive, the best single
fixed current and an oracle that knows the true road type."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .. import paths
from ..io import InputError, read_json, write_csv, write_json
from ..suspension import actuator as act
from ..suspension import metrics
from ..suspension import quarter_car as qc
from ..control import route as rt
from ..run_record import stage_run
from .routes import route_setup
from .vision import originals_for

STRATEGIES = ("passive", "fixed", "recognition", "oracle")


def control(cfg) -> None:
    from ..plots import control as plots

    c, dt = cfg.control, cfg.simulation.dt_s
    with stage_run("control", cfg) as run:
        used = sorted({s.road for s in c.route})
        # camera -> autoencoder -> CNN -> switching rule, on test originals only (never trained on, never used
        # to choose a param), one photo per photo_every_m shifted across as the car moves
        from ..vision.augment import NEUTRAL, apply_params
        from ..vision.models import Recogniser

        recogniser = Recogniser(cfg, cfg.control.seed)
        imgs, labels, meta = originals_for(recogniser)   # the frames' truth and the CNN's outputs in one class order
        classes, test = meta["classes"], np.asarray(meta.get("test", []), dtype=int)
        missing = [r for r in used if r not in classes]
        if missing:
            raise InputError(f"control.route uses road(s) {missing} that the classifier does not know "
                             f"(its classes: {classes}); control needs image classes named like the roads")
        if test.size == 0:
            raise InputError("data.test_fraction is 0: the closed loop's camera needs test originals (set it > 0)")
        rs = route_setup(cfg)
        route, road_half, t, segment, keep = rs.route, rs.road_half, rs.t, rs.segment, rs.keep
        f_t = rt.frame_times(route, c.frame_rate_hz)
        f_seg = rt.seen_segments(route, f_t, c.preview_m)
        f_true = np.array([classes.index(route.roads[j]) for j in f_seg])
        stretch, along = rt.photo_stretches(route, f_t, c.preview_m, c.photo_every_m)
        rng = np.random.default_rng(c.seed)
        photo = {}
        for sid in np.unique(stretch):   # one test photo of the true type per stretch of road
            photo[sid] = int(rng.choice(test[labels[test] == f_true[np.argmax(stretch == sid)]]))
        pick = np.array([photo[sid] for sid in stretch])
        shift_px = c.frame_shift_px * meta["image_size"] / 228.0
        frames_img = np.stack([apply_params(imgs[i], {**NEUTRAL, "shift_y_px": a * shift_px})
                               for i, a in zip(pick, along)])
        probs = recogniser(frames_img)   # columns in `classes` order (originals_for)
        f_pred = probs.argmax(1)
        f_cmd = rt.majority_vote(f_pred, c.vote_frames)

        table4 = {r: float(read_json(paths.fill(paths.GA_RESULT, road=r))["best_current_a"]) for r in cfg.roads}
        unknown = sorted({classes[k] for k in f_cmd} - set(table4))
        if unknown:
            raise InputError(f"classifier predicted class(es) {unknown} with no road in params.yaml roads "
                             f"({sorted(table4)}): no Table 4 current to apply")
        class_current = np.array([table4.get(name, np.nan) for name in classes])
        seg_current = np.array([table4[r] for r in route.roads])
        actuator = act.Actuator.of(cfg)
        current = {"recognition": act.apply(rt.schedule(t, f_t, class_current[f_cmd]), dt, actuator),
                   "oracle": act.apply(seg_current[segment], dt, actuator)}

        car = metrics.car_from(cfg)
        passive, n_seg, weights, dur = rs.passive, len(route.roads), rs.weights, rs.dur
        rms = {"passive": rs.passive_rms}
        g = cfg.ga
        grid = np.linspace(*g.current_bounds_a, c.fixed_grid)
        scores = [rs.score(cfg, qc.trace(road_half, dt, car, metrics.mr_damper_from(cfg, [i])))[1] for i in grid]
        current["fixed"] = np.full(len(t), grid[int(np.argmin(scores))])
        traces = {"passive": passive}
        for s in ("fixed", "recognition", "oracle"):
            traces[s] = qc.trace(road_half, dt, car, metrics.mr_damper_from(cfg, current[s]))
            rms[s] = rs.score(cfg, traces[s])[0]

        # vote length x response time: the same frames and predictions, each switching rule and actuator time
        grid_rows = []
        for k in c.vote_grid:
            cmd = rt.majority_vote(f_pred, k)
            for d in c.delay_grid_s:
                applied = act.apply(rt.schedule(t, f_t, class_current[cmd]), dt, act.Actuator.of(cfg, d))
                tr = qc.trace(road_half, dt, car, metrics.mr_damper_from(cfg, applied))
                grid_rows.append({"vote_frames": k, "response_time_s": d, "objective": rs.score(cfg, tr)[1],
                                  "command_accuracy": float(np.mean(cmd == f_true))})
        write_csv(paths.CONTROL_VOTE_DELAY, pd.DataFrame(grid_rows))

        rows, totals = [], {}
        f_ok = f_pred == f_true
        for s in STRATEGIES:
            eq41, objective = rt.route_objective(rms[s], rms["passive"], weights, dur)
            wrong = (np.abs(current[s] - current["oracle"]) > 1e-9) if s != "passive" else np.zeros(len(t), bool)
            excess = rt.travel_excess(rms[s], g.deflection_sigmas, g.travel_limit_m)
            for j in range(n_seg):
                in_seg, steps = f_seg == j, keep & (segment == j)
                rows.append({"strategy": s, "segment": j, "road": route.roads[j], "start_m": route.start_m[j],
                             "end_m": route.start_m[j + 1], "duration_s": dur[j],
                             **{f"rms_{m}": rms[s][j, i] for i, m in enumerate(rt.RMS_KEYS)}, "eq41": eq41[j],
                             "constraint_excess": excess[j],
                             "mean_current_a": float(np.mean(current[s][steps])) if s != "passive" and steps.any() else np.nan,
                             "wrong_current_s": float(np.sum(wrong & steps) * dt),
                             "frames": int(in_seg.sum()),
                             "recognition_accuracy": float(f_ok[in_seg].mean()) if in_seg.any() else np.nan})
            whole = {f"rms_{m}": float(np.sqrt(np.mean(traces[s][col][keep] ** 2))) for m, col in rt.RMS_KEYS.items()}
            # the route's objective as RouteSetup.score (the GA's, the vote grid's, the baselines'): with the travel penalty
            totals[s] = {**whole, "objective": objective + g.penalty * rt.time_mean(excess, dur),
                         "constraint_excess": rt.time_mean(excess, dur),
                         "wrong_current_s": float(np.sum(wrong[keep]) * dt)}
        summary = {"route_length_m": float(route.start_m[-1]), "duration_s": route.duration_s,
                   "n_frames": int(len(f_t)), "n_photos": int(len(photo)), "recognition_accuracy": float(f_ok.mean()),
                   "fixed_current_a": float(current["fixed"][0]), **totals}

        step = max(1, int(round(0.005 / dt)))   # 5 ms is plenty for the figure and keeps the CSV small
        series = {"time_s": t[::step], "distance_m": route.position(t[::step]),
                  "road": np.array(route.roads)[segment[::step]]}
        for s in STRATEGIES:
            if s != "passive":
                series[f"current_{s}_a"] = current[s][::step]
            for m, col in rt.RMS_KEYS.items():
                series[f"{m}_{s}"] = traces[s][col][::step]
        frames = pd.DataFrame({"time_s": f_t, "seen_m": np.minimum(route.position(f_t) + c.preview_m, route.start_m[-1]),
                               "true": [classes[k] for k in f_true], "predicted": [classes[k] for k in f_pred],
                               "probability": probs[np.arange(len(f_pred)), f_pred],
                               "commanded": [classes[k] for k in f_cmd], "photo": stretch, "original_index": pick,
                               "shift_px": along * shift_px})
        write_csv(paths.CONTROL_TIMESERIES, pd.DataFrame(series))
        write_csv(paths.CONTROL_FRAMES, frames)
        write_csv(paths.CONTROL_SEGMENTS, pd.DataFrame(rows))
        write_json(paths.CONTROL_METRICS, summary)
        plots.route_figure(paths.CONTROL_TIMESERIES, paths.CONTROL_FRAMES, list(cfg.roads), paths.FIG_ROUTE)
        run.log_metrics({"recognition_accuracy": summary["recognition_accuracy"],
                         "fixed_current_a": summary["fixed_current_a"],
                         **{f"{s}.{k}": v for s in STRATEGIES for k, v in totals[s].items()}})
        run.log_artifact(paths.CONTROL_SEGMENTS, paths.CONTROL_METRICS, paths.FIG_ROUTE)
        print(f"control: {len(f_t)} frames, recognition accuracy {summary['recognition_accuracy']:.3f}; route objective "
              + ", ".join(f"{s} {totals[s]['objective']:.4f}" for s in STRATEGIES))
