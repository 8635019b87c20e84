"""Camera and response fused: the filter follows agreeing branches, lets a contradicted branch fade, reduces to the
filtered product without failure states, and uses one branch where the other saw nothing; the route study scores
every strategy on the same realisations, and the oracle's current is the best."""

import numpy as np
import pandas as pd
import pytest

from roadsense import calibration as C
from roadsense import config
from roadsense.fusion import route as fr
from roadsense.fusion import trust
from roadsense.fusion.filter import forward
from roadsense.stages import response as stage
from roadsense.stages.fusion import summarise


def _onehot(k, n, frames, p=0.9):
    out = np.full((frames, n), (1 - p) / (n - 1))
    out[np.arange(frames), k] = p
    return out


def test_agreeing_branches_are_followed_and_a_change_is_taken_up():
    truth = np.r_[np.zeros(20, int), np.full(20, 2)]
    post, working = forward(_onehot(truth, 4, 40), _onehot(truth, 4, 40, 0.7), 0.05, 0.002, 0.02)
    assert (post.argmax(1)[:20] == 0).all() and (post.argmax(1)[22:] == 2).all()
    assert working.min() > 0.9


def test_a_contradicted_branch_fades_and_a_gated_camera_gives_no_evidence():
    """The camera turns to 'asphalt' (0.9) at frame 10 while the response keeps 'gravel' (0.9): the filter keeps
    gravel (one failure is likelier than a road change and the response failing) and the camera's working
    probability drops; without the failure states it follows whichever branch is more confident. A confidently
    wrong camera that is MORE confident than the response would win in the end (the posteriors alone cannot tell
    which branch failed): that is what the quality gate is for, and a gated frame (NaN) leaves the response."""
    n = 40
    cam, resp = _onehot(np.r_[np.full(10, 2), np.zeros(30, int)], 4, n, 0.9), _onehot(np.full(n, 2), 4, n, 0.9)
    post, working = forward(cam, resp, 0.05, 0.01, 0.1)
    assert (post.argmax(1) == 2).all()
    assert working[-1, 0] < 0.1 and working[-1, 1] > 0.9
    louder = _onehot(np.r_[np.full(10, 2), np.zeros(30, int)], 4, n, 0.97)
    plain, _ = forward(louder, resp, 0.05, 0.0, 0.1)           # no failure states: the more confident branch wins
    assert (plain.argmax(1)[12:] == 0).all()
    gated = louder.copy()
    gated[10:] = np.nan
    post, _ = forward(gated, resp, 0.05, 0.01, 0.1)
    assert (post.argmax(1) == 2).all()


def test_which_branch_a_contradiction_blames_follows_each_branchs_failure_rate():
    """Equally confident branches disagree throughout: the filter follows the one the priors say fails less."""
    n = 40
    cam, resp = _onehot(np.zeros(n, int), 4, n, 0.9), _onehot(np.full(n, 2), 4, n, 0.9)
    post, working = forward(cam, resp, 0.05, (0.02, 0.001), 0.1)
    assert (post.argmax(1) == 2).all() and working[-1, 0] < 0.1 < 0.9 < working[-1, 1]
    post, working = forward(cam, resp, 0.05, (0.001, 0.02), 0.1)
    assert (post.argmax(1) == 0).all() and working[-1, 1] < 0.1 < 0.9 < working[-1, 0]
    np.testing.assert_allclose(forward(cam, resp, 0.05, 0.01, 0.1)[0], forward(cam, resp, 0.05, (0.01, 0.01), 0.1)[0])


def test_a_response_window_that_holds_the_last_road_does_not_hold_the_filter_back():
    """The road changes from 0 to 2 at frame 20: the camera sees it at once, the response's 10-frame window keeps
    saying 0 for 10 frames. With the window's lag modelled the filter follows the camera within two frames; without
    it, the lagging response (as confident as the camera) holds the filter on the old road for frames."""
    truth = np.r_[np.zeros(20, int), np.full(20, 2)]
    cam = _onehot(truth, 4, 40, 0.9)
    resp = _onehot(np.r_[np.zeros(30, int), np.full(10, 2)], 4, 40, 0.9)
    lagged, _ = forward(cam, resp, 0.02, 0.002, 0.02, lag=10)
    assert (lagged.argmax(1)[22:] == 2).all()
    plain, _ = forward(cam, resp, 0.02, 0.002, 0.02, lag=0)
    assert (plain.argmax(1)[20:25] == 0).all()


def test_a_window_still_reading_the_last_road_holds_a_weak_camera_back():
    """What the lag model costs (docs/science.md, 'The response's window on the route'): a camera only 0.6 sure of
    the new road at frame 20, the response's 10-frame window still reading the old road until frame 30. Read as no
    evidence under 'changed' but in full under 'still on the old road', the window votes against the change: the
    filter stays on the old road until the window has passed and holds the camera failed meanwhile."""
    truth = np.r_[np.zeros(20, int), np.full(20, 2)]
    resp = _onehot(np.r_[np.zeros(30, int), np.full(10, 2)], 4, 40, 0.9)
    post, working = forward(_onehot(truth, 4, 40, 0.6), resp, 0.02, 0.002, 0.02, lag=10)
    assert (post.argmax(1)[20:30] == 0).all() and (post.argmax(1)[32:] == 2).all()
    assert working[20:32, 0].min() < 0.4


def test_without_failure_states_one_frame_is_the_normalised_product_and_nan_is_no_evidence():
    rng = np.random.default_rng(0)
    cam, resp = rng.dirichlet(np.ones(4), 1), rng.dirichlet(np.ones(4), 1)
    post, _ = forward(cam, resp, 0.1, 0.0, 0.1)
    np.testing.assert_allclose(post[0], cam[0] * resp[0] / (cam[0] * resp[0]).sum())
    post, _ = forward(cam, np.full((1, 4), np.nan), 0.1, 0.0, 0.1)
    np.testing.assert_allclose(post[0], cam[0])


def test_a_zero_weight_frame_is_no_evidence_and_per_frame_weights_equal_scalar_ones():
    rng = np.random.default_rng(1)
    cam, resp = rng.dirichlet(np.ones(4), 30), rng.dirichlet(np.ones(4), 30)
    w = np.ones(30)
    w[[3, 17]] = 0.0
    gated = cam.copy()
    gated[[3, 17]] = np.nan
    np.testing.assert_allclose(forward(cam, resp, 0.05, 0.01, 0.1, (w, 1.0))[0], forward(gated, resp, 0.05, 0.01, 0.1)[0])
    np.testing.assert_allclose(forward(cam, resp, 0.05, 0.01, 0.1, (np.full(30, 0.4), np.full(30, 0.7)), lag=2)[0],
                               forward(cam, resp, 0.05, 0.01, 0.1, (0.4, 0.7), lag=2)[0])


def test_a_photo_shown_over_several_frames_counts_once():
    np.testing.assert_allclose(trust.per_photo(np.array([3, 3, 3, 5, 5, 3, 8])), [1 / 3, 1 / 3, 1 / 3, 0.5, 0.5, 1, 1])
    assert trust.per_photo(np.array([], int)).size == 0


def test_agreement_averages_the_branches_overlap_and_trust_falls_from_the_clean_level_to_chance():
    ref = _onehot(np.zeros(60, int), 4, 60, 1.0)
    cam = _onehot(np.r_[np.zeros(30, int), np.full(30, 2)], 4, 60, 1.0)      # agrees, then names another road
    cam[5] = np.nan                                                           # a gated frame keeps the last value
    ref[:2] = np.nan                                                          # no response window yet
    a = trust.agreement(cam, ref, frames=5)
    assert np.isnan(a[:2]).all() and a[5] == a[4] == 1.0 and a[29] == 1.0
    assert a[-1] < 0.01 and np.all(np.diff(a[30:]) < 0)
    t = trust.camera_trust(a, clean_agreement=0.85, k=4, scale=1.0)
    assert (t[:30] == 1.0).all() and t[-1] == 0.0                             # NaN (no reference yet): trusted
    half = trust.camera_trust(np.array([0.25 + 0.3]), 0.85, 4, 1.0)
    np.testing.assert_allclose(half, [0.5])                                   # linear from chance to the clean level
    assert trust.camera_trust(np.array([0.25 + 0.3]), 0.85, 4, 0.5)[0] == 1.0 # half the height is enough at scale 0.5
    assert (trust.camera_trust(a, 0.85, 4, None) == 1.0).all()
    assert (trust.camera_trust(a, float("nan"), 4, 1.0) == 1.0).all() and (trust.camera_trust(a, 0.2, 4, 1.0) == 1.0).all()


def test_a_camera_confidently_naming_the_wrong_road_loses_its_trust_and_the_response_is_followed():
    """The camera (0.95, a new photo each frame) names road 0 over a long stretch of road 2 that the response (0.5,
    weaker) reads right: with its evidence counted whole it outvotes the response, failure states or not; with the
    trust check its agreement with the response's own filter falls to chance and the fused filter follows the
    response for most of the stretch. Before the stretch (both right) nothing changes."""
    n = 200
    truth = np.r_[np.zeros(50, int), np.full(150, 2)]
    cam = _onehot(np.zeros(n, int), 4, n, 0.95)
    resp = _onehot(truth, 4, n, 0.5)
    photos = np.arange(n)
    rates = (0.02, (0.002, 0.0002), 0.02)
    ref = trust.reference(resp, rates, lag=0)
    blind = trust.Weighting(1.0, None, 1.0).fuse(cam, resp, ref, photos, rates, 0, 10.0, 1.0, clean=0.8)
    checked = trust.Weighting(1.0, 1.0, 1.0).fuse(cam, resp, ref, photos, rates, 0, 10.0, 1.0, clean=0.8)
    assert (blind.argmax(1)[50:] == 0).mean() > 0.9
    assert (checked.argmax(1)[50:] == 2).mean() > 0.8 and (checked.argmax(1)[:50] == 0).all()


def test_with_the_camera_gated_the_response_counts_whole():
    """The response's discount (response_evidence < 1) keeps a working camera from being outvoted by the response's
    overlapping windows; with the camera's gate refusing every frame there is nothing to outvote, so the fused filter
    is the response-only filter (its evidence counted whole), not a sluggish quarter of it; beside a seen frame the
    discount holds, and on a gap in a camera that sees most frames the response counts only the share of the span
    the camera was out."""
    n = 60
    truth = np.r_[np.zeros(20, int), np.full(20, 2), np.full(20, 1)]
    resp = _onehot(truth, 4, n, 0.6)
    rates = (0.05, (0.002, 0.0002), 0.02)
    ref = trust.reference(resp, rates, lag=0)
    blind = np.full_like(resp, np.nan)
    fused = trust.Weighting(0.25, 1.0, 1.0).fuse(blind, resp, ref, np.arange(n), rates, 0, 10.0, 1.0, clean=0.8)
    np.testing.assert_allclose(fused, forward(blind, resp, *rates, (1.0, 1.0))[0])
    np.testing.assert_allclose(trust.response_weight(0.25, np.array([False, True]), 4), [1.0, 0.25])
    seen = np.array([True, True, True, False, True, True, True, False, False, False, False])
    np.testing.assert_allclose(trust.response_weight(0.25, seen, 4),
                               [0.25, 0.25, 0.25, 0.25 + 0.75 / 4, 0.25, 0.25, 0.25, 0.25 + 0.75 / 4,
                                0.25 + 0.75 / 2, 0.25 + 0.75 * 3 / 4, 1.0])


def test_generic_failures_never_show_the_true_road():
    rng = np.random.default_rng(0)
    labels = np.repeat(np.arange(4), 3)
    probs = np.eye(4)[labels] * 0.9 + 0.025
    photos = np.repeat(np.arange(12), 2)
    cam, bad = probs[photos], np.r_[np.zeros(8, bool), np.ones(16, bool)]
    for kind in ("wrong", "stuck"):
        out = fr.generic_failure(kind, cam, photos, bad, probs, labels, rng)
        np.testing.assert_array_equal(out[~bad], cam[~bad])
        named = out[bad].argmax(1)
        assert (named != labels[photos[bad]]).all()
        if kind == "stuck":   # one road wherever it is not the true one
            true = labels[photos[bad]]
            assert any((named[true != r] == r).all() for r in range(4))
    out = fr.generic_failure("blind", cam, photos, bad, probs, labels, rng)
    assert np.isnan(out[bad]).all() and not np.isnan(out[~bad]).any()


@pytest.fixture(scope="module")
def tiny():
    """The tiny config on a longer route whose roads have one speed each, and a response 'recogniser' that reads
    the road from the window's speed (log speed is the features' last column): a branch that is right once its
    window has left the last road, so the test checks the study's mechanics, not a model's accuracy."""
    cfg = config.load(["preset=tiny", "fusion.route_realisations=2", "fusion.failure_start=0.4", "fusion.failure_share=0.6",
                       "control.route=[{road:asphalt,length_m:80},{road:gravel,length_m:45},{road:pebble,length_m:30}]"])
    names = stage.classes(cfg)
    speeds = np.array([cfg.road(r).speed_m_s for r in names])
    speeds[names.index("cement")] = -1.0                      # asphalt and cement share 20 m/s: the route has no cement

    def recognise(feats, raw):
        k = np.abs(np.exp(feats[:, -1])[:, None] - speeds[None, :]).argmin(axis=1)
        return C.softmax(4.0 * np.eye(len(names))[k])

    return cfg, names, recognise


def test_route_study_scores_every_strategy_and_a_blind_camera_leaves_the_response(tiny):
    cfg, names, recognise = tiny
    labels = np.repeat(np.arange(4), 5)
    camera = {"clean": _onehot(labels, 4, len(labels), 0.95), "ok/clean": np.ones(len(labels), bool),
              "blackout/5": _onehot(np.zeros(len(labels), int), 4, len(labels), 0.95),   # black: always "asphalt"
              "ok/blackout/5": np.zeros(len(labels), bool)}                            # ... and the gate sees it
    currents = dict(zip(names, (0.05, 0.1, 0.2, 0.3)))
    weighting, clean, fit_rows = fr.fit(cfg, {k: camera[k] for k in ("clean", "ok/clean")}, labels, names, recognise,
                                        currents)
    assert len(fit_rows) == len(fr.candidates(cfg.fusion.fit)) == 2 and len(clean) == 1 and 0.25 < clean[0] <= 1.0
    assert max(r["criterion"] for r in fit_rows) == next(r["criterion"] for r in fit_rows
                                                         if r["trust_scale"] == weighting.trust_scale)
    rows = pd.DataFrame(fr.study(cfg, camera, labels, names, recognise, currents, weighting, clean))
    assert len(rows) == 2 * 2 * len(fr.STRATEGIES)
    oracle = rows[rows["strategy"] == "oracle"]
    assert (oracle["accuracy"] == 1.0).all()
    clean = rows[rows["camera"] == "clean"].set_index(["realisation", "strategy"])
    assert (clean.xs("camera", level="strategy")["accuracy"] > 0.8).all()   # the camera previews; the wheel lags it
    blind = rows[rows["camera"] == "blackout/5"].groupby("strategy")["accuracy_failing"].mean()
    assert blind["fused"] >= blind["response"] - 0.1 and blind["fused"] > blind["camera"] + 0.1   # gated: it holds
    for cond, g in rows.groupby("camera"):
        best = g.groupby("realisation")["objective"].min()
        np.testing.assert_allclose(g[g["strategy"] == "oracle"].set_index("realisation")["objective"], best, rtol=0.02)
    summary = summarise(rows, 0.95)
    assert set(summary["strategy"]) == set(fr.STRATEGIES)
    assert (summary.loc[summary["camera"] == "blackout/5", "better_branch"] == "response").all()


def test_a_second_view_that_stays_right_carries_the_fused_filter_where_the_first_is_fooled(tiny):
    """A veil the gate lets through: the frame as it comes reads "asphalt" for every photo (0.95), the mapped view
    reads each photo's road (0.8). The camera-only car, voting on the frame as it comes, is fooled; the fused filter
    with both views and the response follows the road, far above the camera and within 5 points of the (here
    perfect) response; the same study without the mapped view falls more than 10 points below that."""
    cfg, names, recognise = tiny
    labels = np.repeat(np.arange(4), 5)
    n = len(labels)
    right, fooled = _onehot(labels, 4, n, 0.95), _onehot(np.zeros(n, int), 4, n, 0.95)
    ok = np.ones(n, bool)
    camera = {"clean": right, "ok/clean": ok, "mapped/clean": _onehot(labels, 4, n, 0.8),
              "fog/5": fooled, "ok/fog/5": ok, "mapped/fog/5": _onehot(labels, 4, n, 0.8)}
    currents = dict(zip(names, (0.05, 0.1, 0.2, 0.3)))
    val = {k: camera[k] for k in ("clean", "ok/clean", "mapped/clean")}
    weighting, clean, _ = fr.fit(cfg, val, labels, names, recognise, currents)
    assert len(clean) == 2 and fr.views(camera, "fog/5").shape == (n, 2, 4) and fr.conditions(camera) == ["clean", "fog/5"]
    rows = pd.DataFrame(fr.study(cfg, camera, labels, names, recognise, currents, weighting, clean))
    fog = rows[rows["camera"] == "fog/5"].groupby("strategy")["accuracy_failing"].mean()
    assert fog["fused"] > fog["camera"] + 0.5 and fog["fused"] >= fog["response"] - 0.05
    one = {k: v for k, v in camera.items() if not k.startswith("mapped/")}
    w1, clean1, _ = fr.fit(cfg, {k: one[k] for k in ("clean", "ok/clean")}, labels, names, recognise, currents)
    alone = pd.DataFrame(fr.study(cfg, one, labels, names, recognise, currents, w1, clean1))
    without = alone[(alone["camera"] == "fog/5") & (alone["strategy"] == "fused")]["accuracy_failing"].mean()
    assert without < fog["fused"] - 0.1, (without, fog["fused"])


def test_before_its_first_output_a_branch_commands_no_road_and_never_a_later_one():
    """The response's first window ends seconds into the scored route: until then the response-only car knows no
    road (it took its first output there, a look into the future) and runs at the roads' mean current."""
    prob = np.full((6, 3), np.nan)
    prob[3:] = _onehot(np.array([2, 2, 1]), 3, 3)
    pred = fr.voted(prob, 1)
    assert pred.tolist() == [fr.UNKNOWN] * 3 + [2, 2, 1]
    np.testing.assert_allclose(fr.commanded(pred, np.array([0.1, 0.2, 0.6])), [0.3, 0.3, 0.3, 0.6, 0.6, 0.2])
    gated = prob.copy()
    gated[4] = np.nan                                           # a frame without output keeps the last command
    assert fr.voted(gated, 1).tolist() == [fr.UNKNOWN] * 3 + [2, 2, 1]


def test_the_fused_filter_names_no_road_before_either_branch_says_one():
    """Before the camera's first ungated frame and the response's first window the posterior is flat: the fused
    car knows no road (UNKNOWN, as voted()), not the first road that argmax of a flat row would give."""
    from types import SimpleNamespace

    cfg = config.load(["preset=tiny"])
    cam = _onehot(np.full(10, 2), 4, 10)
    cam[:3] = np.nan                                            # gated
    resp = np.full((10, 4), np.nan)
    d = SimpleNamespace(resp=resp, ref=resp)
    pred = fr.fused(cfg, trust.Weighting(0.25, None, 2.0), cam, d, np.arange(10), 0.6)
    assert pred.tolist() == [fr.UNKNOWN] * 3 + [2] * 7
