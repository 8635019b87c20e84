"""The semi-active verdict: bracketed gain sweeps, per-road seeds, intervals and verdicts, the best law chosen
before judging, the route's recognisers, and the claims' interval verdicts."""

import numpy as np
import pandas as pd
import pytest

from roadsense import config
from roadsense.control import route_verdict as rv
from roadsense.roads import profile
from roadsense.suspension import assumptions as A
from roadsense.suspension import claims
from roadsense.suspension import verdict as V
from roadsense.suspension.intervals import call, interval


@pytest.fixture(scope="module")
def cfg():
    return config.load(["preset=tiny"])


def test_bracket_extends_past_an_edge_then_refines_around_the_best():
    problems = {"lin": (np.array([1.0, 1.5, 2.0]), 0.0, 2.0, False), "log": (np.array([1000.0, 2000.0]), 0.0, 1e6, True)}
    out = V.bracket(lambda grids: {"lin": np.array([(grids["lin"] - 0.3) ** 2, -grids["lin"]]),
                                   "log": np.array([(np.log(np.maximum(grids["log"], 1e-9)) - np.log(150.0)) ** 2,
                                                    -grids["log"]])},
                    problems, rounds=3)
    (g, _, state), (g_hi, _, state_hi) = out["lin"]
    assert state == "interior" and abs(g - 0.3) < 0.1       # started at the low edge (1.0), extended down to 0.3
    assert g_hi == 2.0 and state_hi == "upper bound"        # -g is best at the physical bound
    (g, _, state), (g_hi, _, state_hi) = out["log"]
    assert state == "interior" and 100 < g < 230
    assert state_hi == "edge"                                # x 4 a round from 2000 does not reach the 1e6 cap in 3
    at_zero = V.bracket(lambda grids: {"log": np.array([grids["log"]])}, {"log": (np.array([100.0, 500.0]), 0.0, 1e6, True)},
                        rounds=2)
    assert at_zero["log"][0][0] == 0.0 and at_zero["log"][0][2] == "lower bound"   # reaches the bound 0, says so
    few = V.bracket(lambda grids: {"lin": np.array([(grids["lin"] - 0.3) ** 2])},
                    {"lin": (np.array([1.0, 1.5, 2.0]), 0.0, 2.0, False)}, rounds=0)
    assert few["lin"][0] == (1.0, pytest.approx(0.49), "edge")   # no refinement: still at the edge, and said so


def test_no_two_roads_share_a_realisation(cfg):
    """Asphalt and cement share length, spacing and speed: with one seed for both, cement was 2 x asphalt."""
    r = cfg.road("asphalt")
    dx = profile.spacing_m(r.speed_m_s, cfg.simulation.dt_s)
    _, za = A.realisation(cfg, "asphalt", 1000, dx)
    _, zc = A.realisation(cfg, "cement", 1000, dx)
    assert abs(np.corrcoef(za, zc)[0, 1]) < 0.5
    study = V.Study(cfg)
    seeds = [s for road in study.roads for s in (*study.tune_seeds[road], *study.eval_seeds[road])]
    assert len(set(seeds)) == len(seeds)                     # tuning and judging realisations all distinct
    a, c = V.realisation(cfg, "asphalt", study.eval_seeds["asphalt"][0]), V.realisation(cfg, "cement", study.eval_seeds["cement"][0])
    n = min(len(a), len(c))
    assert abs(np.corrcoef(a[:n], c[:n])[0, 1]) < 0.5


def test_interval_and_verdict():
    x = [0.9, 0.95, 1.05, 0.92, 0.99]
    m, lo, hi = interval(x, 0.95)
    # t(0.975, 4) = 2.7764
    assert m == pytest.approx(0.962) and hi - m == pytest.approx(2.7764 * np.std(x, ddof=1) / np.sqrt(5), rel=1e-4)
    assert m - lo == pytest.approx(hi - m)
    assert call(lo, hi) == "no difference"
    assert call(*interval([0.9, 0.91, 0.92], 0.95)[1:]) == "beats"
    assert call(*interval([1.1, 1.12, 1.11], 0.95)[1:]) == "worse"


def test_a_share_that_is_1_on_every_sample_keeps_an_interval():
    from roadsense.suspension.intervals import share_interval
    m, lo, hi = share_interval(np.ones(12), 0.95)
    assert (m, hi) == (1.0, 1.0) and lo == pytest.approx(0.025 ** (1 / 12)) and 0.7 < lo < 0.75
    m, lo, hi = share_interval(np.zeros(12), 0.95)
    assert (m, lo) == (0.0, 0.0) and hi == pytest.approx(1 - 0.025 ** (1 / 12))
    m, lo, hi = share_interval([0.9, 1.0, 0.95], 0.95)
    assert lo < m < hi == 1.0                                   # clipped to the share's range


def test_a_share_of_right_or_wrong_photos_gets_the_exact_binomial_interval():
    """0/1 samples: Clopper-Pearson (scipy's exact binomial interval), so one more error never raises the lower
    bound (the clipped t-interval put 239 of 240 right above 240 of 240)."""
    from scipy.stats import binomtest

    from roadsense.suspension.intervals import share_interval
    for k, n in ((231, 240), (239, 240), (3, 40), (0, 40)):
        m, lo, hi = share_interval(np.r_[np.ones(k), np.zeros(n - k)], 0.95)
        exact = binomtest(k, n).proportion_ci(0.95, method="exact")
        assert m == pytest.approx(k / n) and (lo, hi) == pytest.approx((exact.low, exact.high), abs=1e-9)
    lows = [share_interval(np.r_[np.ones(240 - e), np.zeros(e)], 0.95)[1] for e in range(4)]
    assert lows == sorted(lows, reverse=True)


def test_the_exact_interval_covers_an_accuracy_near_1_where_the_t_interval_does_not():
    """240 photos at a true accuracy of 0.97, 2000 draws: the Clopper-Pearson interval holds 0.97 at least 95 % of the
    time; the clipped t-interval (interval()) about 92 %, which is why 0/1 samples do not get it."""
    from roadsense.suspension.intervals import interval, share_interval
    rng = np.random.default_rng(0)
    draws = rng.random((2000, 240)) < 0.97
    exact = np.mean([lo <= 0.97 <= hi for _, lo, hi in (share_interval(d.astype(float), 0.95) for d in draws)])
    t = np.mean([lo <= 0.97 <= hi for _, lo, hi in (interval(d.astype(float), 0.95) for d in draws)])
    assert exact >= 0.95 and t < 0.935


def test_sets_cover_the_axes_and_put_params_yaml_first(cfg):
    sets = V.verdict_sets(cfg)
    assert sets[0] == V.headline_set(cfg)
    v = cfg.verdict
    assert {s.response_time_s for s in sets} == set(v.response_times_s)
    assert {s.travel_limit_m for s in sets} == set(v.travel_limits_m)
    assert not any(s.reference == "k0_out" and not s.stiffness_term for s in sets)
    assert V.semi_car(cfg, True).spring_n_per_m == pytest.approx(cfg.car.spring_n_per_m - 5100.0)


def test_the_best_law_is_chosen_on_the_tuning_realisations_not_the_judged_ones():
    keys = dict(set=0, response_time_s=0.02, reference="table3", stiffness_term=True, travel_limit_m=0.1, road="pebble")
    summary = pd.DataFrame([
        {**keys, "strategy": "skyhook", "tuning": "one", "tune_objective": 0.95, "mean": 1.02, "lo": 1.0, "hi": 1.04,
         "verdict": "worse", "gain": 1.0},
        {**keys, "strategy": "add", "tuning": "one", "tune_objective": 0.99, "mean": 0.90, "lo": 0.88, "hi": 0.92,
         "verdict": "beats", "gain": 1.0},
        {**keys, "strategy": "constant", "tuning": "scheduled", "tune_objective": 1.0, "mean": 1.0, "lo": 1.0, "hi": 1.0,
         "verdict": "no difference", "gain": 0.2},
        {**keys, "strategy": "reference", "tuning": "—", "tune_objective": np.nan, "mean": 1.0, "lo": 1.0, "hi": 1.0,
         "verdict": "no difference", "gain": np.nan, "max_constraint_excess": 0.004}])
    best = V.best_semi_active(summary)
    assert best["strategy"].tolist() == ["skyhook"] and best["table4_gain"].tolist() == [0.2]
    assert best["reference_excess"].tolist() == [0.004]


def test_a_law_is_judged_against_the_references_own_objective_past_the_travel_limit():
    """At a tight travel limit the reference car's objective carries its own penalty: a law at half of it beats it,
    though its objective is above 1."""
    keys = dict(set=0, response_time_s=0.02, reference="table3", stiffness_term=True, travel_limit_m=0.03, road="pebble")
    rows = []
    for seed, ref in enumerate([4.0, 5.0, 6.0, 7.0]):
        common = {**keys, "seed": seed, "constraint_excess": 0.0, "tyre_tension_share": 0.0}
        rows += [{**common, "strategy": "reference", "tuning": "—", "gain": np.nan, "objective": ref, "mean_current_a": 0.0},
                 {**common, "strategy": "skyhook", "tuning": "one", "gain": 1.0, "objective": ref / 2 + 0.01 * seed,
                  "mean_current_a": 0.5},
                 {**common, "strategy": "constant", "tuning": "scheduled", "gain": 0.2, "objective": ref, "mean_current_a": 0.2}]
    tuned = pd.DataFrame([{"set": 0, "road": "pebble", "strategy": s, "tuning": t, "bracket": "interior",
                           "tune_objective": 1.0} for s, t in [("skyhook", "one"), ("constant", "scheduled")]])
    summary = V.summarise(pd.DataFrame(rows), tuned, 0.95).set_index("strategy")
    assert summary.loc["reference", "mean"] == pytest.approx(1.0) and summary.loc["reference", "verdict"] == "no difference"
    assert summary.loc["skyhook", "mean"] == pytest.approx(np.mean([0.5 + 0.01 * s / r for s, r in enumerate([4, 5, 6, 7])]))
    assert summary.loc["skyhook", "verdict"] == "beats" and summary.loc["constant", "vs_table4_mean"] == pytest.approx(1.0)


def test_recogniser_rows_from_a_confusion_and_the_fallback():
    rec = rv.recogniser(["asphalt", "gravel", "other"], [[8, 2, 0], [0, 0, 0], [1, 1, 1]], ["asphalt", "gravel"], 0.6)
    np.testing.assert_allclose(rec.sum(1), 1.0)
    assert rec[0].tolist() == pytest.approx([0.8, 0.2])
    assert rec[1].tolist() == pytest.approx([0.4, 0.6])      # no photos of gravel: the fallback row
    flat = rv.recogniser([], None, ["a", "b", "c"], 0.7)
    assert flat.diagonal().tolist() == pytest.approx([0.7] * 3) and flat[0, 1] == pytest.approx(0.15)


def test_claim_verdicts_need_every_interval_on_the_paper_side():
    rows = []
    for seed, (a, c) in enumerate([(0.90, 0.95), (0.92, 0.97), (0.91, 1.05)]):
        rows += claims.long_rows([claims.Claim("better", {"asphalt": a, "cement": c}, 1.0, True)], seed=seed)
        rows += claims.long_rows([claims.Claim("worse", {"asphalt": 1.2 + a / 10, "cement": 0.9 + a / 100}, 1.0, False)],
                                 seed=seed)
    frame = pd.DataFrame(rows)
    frame.loc[frame["text"] == "worse", "claim"] = 1
    got = claims.judge(frame, 0.95).set_index("text")["verdict"]
    assert got["better"] == "undecided"     # asphalt holds, cement's interval straddles 1
    assert got["worse"] == "fails"          # cement lies below 1, the paper says above


def test_tiny_study_runs_tunes_every_law_and_judges_with_intervals(cfg):
    study = V.Study(cfg)
    tuned = study.tune()
    assert set(tuned["strategy"]) == set(V.STRATEGIES) and set(tuned["tuning"]) == {"one", "scheduled"}
    assert set(tuned["bracket"]) <= {"interior", "lower bound", "upper bound", "edge"}
    judged = study.judge(tuned)
    assert np.allclose(judged.loc[judged["strategy"] == "reference", "eq41"], 1.0)   # its own ratios are 1
    summary = V.summarise(judged, tuned, 0.95)
    assert (summary["n"] == cfg.verdict.realisations).all()
    t4 = summary[(summary["strategy"] == "constant") & (summary["tuning"] == "scheduled")]
    assert np.allclose(t4["vs_table4_mean"], 1.0)
    # the one gain of a law is one gain on every road
    one = tuned[tuned["tuning"] == "one"].groupby(["set", "strategy"])["gain"].nunique()
    assert (one == 1).all()
    # ... and its tuning objective on a road is that road's own at that gain (the best law of a road is chosen
    # by it), not the mean over every road it was tuned on
    s0 = study.sets[0]
    for row in tuned[(tuned["set"] == 0) & (tuned["tuning"] == "one") & (tuned["strategy"] == "skyhook")].itertuples():
        own = np.mean([study.score(s0, row.road, seed, study.simulate(s0.setup, study.road(row.road, seed),
                                                                      {"skyhook": [row.gain]})["skyhook"]["rms"])["objective"]
                       for seed in study.tune_seeds[row.road]])
        assert row.tune_objective == pytest.approx(own, rel=1e-9)
    assert tuned[(tuned["tuning"] == "one")].groupby(["set", "strategy"])["tune_objective"].nunique().gt(1).all()


def test_route_study_over_realisations_with_recognition_errors(cfg):
    tuned = V.Study(cfg).tune()
    used = list(dict.fromkeys(s.road for s in cfg.control.route))
    recs = {"perfect": rv.recogniser([], None, used, 1.0), "coin": rv.recogniser([], None, used, 0.25)}
    rows = rv.route_study(cfg, tuned, recs)
    assert rows["route"].nunique() == cfg.verdict.route_realisations
    assert (rows.loc[rows["by"] == "perfect", "frame_accuracy"] == 1.0).all()
    assert rows.loc[rows["by"] == "coin", "frame_accuracy"].mean() < 0.6
    summary = rv.route_summary(rows, 0.95).set_index(["strategy", "by"])
    assert summary.loc[("constant", "true road"), "vs_oracle_mean"] == pytest.approx(1.0)
    assert set(summary.loc["skyhook"].index) == {"one gain", "true road", "perfect", "coin"}
    # the routes differ: each is a fresh realisation
    assert rows[(rows["strategy"] == "constant") & (rows["by"] == "true road")]["objective"].nunique() == len(set(rows["route"]))


def test_a_photos_frames_share_its_recognition():
    """One draw per photo: every frame showing a photo reads the same road, and over many photos the confusion's
    accuracy holds."""
    conf = rv.recogniser([], None, ["a", "b", "c", "d"], 0.6)
    photo = np.repeat(np.arange(2000), 3)
    truth = np.repeat(np.random.default_rng(0).integers(0, 4, 2000), 3)
    pred = rv.recognised_frames(conf, truth, photo, np.random.default_rng(1))
    assert (pred.reshape(-1, 3) == pred.reshape(-1, 3)[:, :1]).all()
    assert np.mean(pred == truth) == pytest.approx(0.6, abs=0.03)


def test_shared_optimal_current_scans_equal_one_scan_per_set(cfg):
    study = V.Study(cfg)
    got = study.optimal_currents().set_index(["set", "road", "seed"])
    a, m = cfg.assumptions, cfg.mr_damper
    for j, s in enumerate(study.sets):
        name, seed = "pebble", study.eval_seeds["pebble"][0]
        car, road = V.semi_car(cfg, s.setup[2]), study.road(name, seed)

        def objective(currents):
            d = V.qc.Damper.mr(currents, m.sign_smoothing_m, s.stiffness_term)
            return study.score(s, name, seed, V.qc.rms(road, cfg.simulation.dt_s, car, d, cfg.simulation.settle_s))["objective"]

        current, f = A.scan(objective, tuple(cfg.ga.current_bounds_a), a.scan_coarse, a.scan_fine)
        assert got.loc[(j, name, seed), "current_a"] == pytest.approx(current, abs=1e-12)
        assert got.loc[(j, name, seed), "objective"] == pytest.approx(f, rel=1e-12)
