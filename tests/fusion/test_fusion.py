"""Camera and response fused: the filter follows agreeing branches, lets a contradicted branch fade, reduces to the
filtered product without failure states, and uses one branch where the other saw nothing; the route study scores
every strategy on the same realisations, and the oracle's current is the best."""

import numpy as np
import pandas as pd
import pytest

from roadsense import calibration as C
from roadsense import config
from roadsense.fusion import route as fr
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


def test_without_failure_states_one_frame_is_the_normalised_product_and_nan_is_no_evidence():
    rng = np.random.default_rng(0)
    cam, resp = rng.dirichlet(np.ones(4), 1), rng.dirichlet(np.ones(4), 1)
    post, _ = forward(cam, resp, 0.1, 0.0, 0.1)
    np.testing.assert_allclose(post[0], cam[0] * resp[0] / (cam[0] * resp[0]).sum())
    post, _ = forward(cam, np.full((1, 4), np.nan), 0.1, 0.0, 0.1)
    np.testing.assert_allclose(post[0], cam[0])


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
    rows = pd.DataFrame(fr.study(cfg, camera, labels, names, recognise, currents))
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
