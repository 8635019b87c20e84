"""Recognition from the car's response: the drives' plan and signals, the speed-normalised features, the
recognisers, temperature scaling and the calibration error, and the config's checks."""

import numpy as np
import pytest

from roadsense import config
from roadsense.io import InputError
from roadsense.response import features as F
from roadsense import calibration as C
from roadsense.response import models as M
from roadsense.response import signals as S
from roadsense.response import study

CURRENTS = np.array([0.05, 0.1, 0.2, 0.3])


@pytest.fixture(scope="module")
def cfg():
    return config.load(["preset=tiny"])


def test_plan_keeps_splits_apart_and_tests_at_speeds_never_trained_on(cfg):
    drives = S.plan(cfg)
    seeds = [d.seed for d in drives]
    assert len(set(seeds)) == len(seeds)                      # no realisation in two drives
    r = cfg.response
    trained = {d.speed_m_s for d in drives if d.split == "train"}
    assert trained == set(r.speeds_m_s)
    assert set(r.test_speeds_m_s) <= {d.speed_m_s for d in drives if d.split == "test"}
    assert not set(r.test_speeds_m_s) & trained
    per = {(d.road, d.split, d.speed_m_s) for d in drives}
    assert len(drives) == sum(getattr(r.realisations, s) for _, s, _ in per)


def test_roughness_spans_each_class_in_strata(cfg):
    c = config.load(["preset=tiny", "response.roughness=class", "response.realisations.train=4"])
    for road in c.roads:
        gm = c.iso8608.gd_n0_m3[c.road(road).iso_class]
        for speed in c.response.speeds_m_s:
            g = sorted(d.gd_n0_m3 / gm for d in S.plan(c) if d.road == road and d.split == "train" and d.speed_m_s == speed)
            octave = np.log2(g)                                # in (-1, 1): inside the class
            assert np.all(np.abs(octave) < 1)
            assert np.all(np.floor((octave + 1) * 2) == np.arange(4))   # one in each quarter of the class
    geo = config.load(["preset=tiny", "response.roughness=geomean"])
    assert {d.gd_n0_m3 for d in S.plan(geo) if d.road == "asphalt"} == {geo.iso8608.gd_n0_m3["A"]}


def test_a_measured_road_is_driven_over_one_stretch_of_its_profile_per_split(tmp_path):
    """A measured profile (CSV) is cut train | val | test in proportion to the realisations; every drive is cut from
    its split's stretch (tiled when shorter than a drive), so no test drive crosses road a training drive saw."""
    x = np.arange(0.0, 400.0, 0.02)
    z = 0.004 * np.sin(2 * np.pi * x / 3.0) + 0.002 * np.sin(2 * np.pi * x / 0.7)
    csv = tmp_path / "gravel.csv"
    csv.write_text("distance_m,elevation_m\n" + "".join(f"{a:.2f},{b:.6f}\n" for a, b in zip(x, z)))
    c = config.load(["preset=tiny", "roads.gravel.source=csv", f"roads.gravel.csv={csv}"])
    cut = S.stretches(c, "gravel")
    r = c.response.realisations
    lengths = {s: d[-1] - d[0] for s, (d, _) in cut.items()}
    total = r.train + r.val + r.test
    for s in S.SPLITS:
        assert lengths[s] == pytest.approx(x[-1] * getattr(r, s) / total, abs=0.05)
    assert cut["train"][0][-1] <= cut["val"][0][0] and cut["val"][0][-1] <= cut["test"][0][0]
    d, h = S.measured_drive(cut["test"], 30.0, 0.01, seed=3, where="gravel")
    assert cut["test"][0][0] <= d[0] and d[-1] <= cut["test"][0][-1] and len(d) == 3000
    level = z - np.polyval(np.polyfit(x, z, 1), x)                                # detrended as the road stage does
    np.testing.assert_allclose(h, np.interp(d, x, level), atol=1e-6)              # a piece of the test stretch
    short = S.measured_drive((cut["test"][0][:200], cut["test"][1][:200]), 30.0, 0.01, seed=3, where="gravel")
    assert len(short[1]) == 3000 and np.isfinite(short[1]).all()                   # tiled
    drives, sig = S.simulate_all(c, CURRENTS)
    gravel = [j for j, dr in enumerate(drives) if dr.road == "gravel"]
    assert gravel and all(np.isnan(drives[j].gd_n0_m3) for j in gravel) and np.isfinite(sig[gravel]).all()
    # a split whose drives together cover more road than its stretch is named: they drive the same road again
    lines = S.repeated_stretches(c, drives, {"gravel": cut})
    covered = {s: sum(S.drive_length_m(c, dr.speed_m_s) for dr in drives if dr.road == "gravel" and dr.split == s)
               for s in S.SPLITS}
    named = [s for s in S.SPLITS if covered[s] > lengths[s]]
    assert named and [ln.split(" drives cover")[0] for ln in lines] == [
        f"roads.gravel: its {sum(dr.road == 'gravel' and dr.split == s for dr in drives)} {s}" for s in named]
    assert all("not independent" in ln for ln in lines)
    roomy = {s: (d * 100.0, h) for s, (d, h) in cut.items()}        # every split 100 times longer: room for all
    assert S.repeated_stretches(c, drives, {"gravel": roomy}) == []


def test_a_drive_is_reproducible_and_its_noise_and_bias_are_the_params(cfg):
    drive = S.plan(cfg)[0]
    a, b = S.simulate(cfg, drive, CURRENTS), S.simulate(cfg, drive, CURRENTS)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    n = int(cfg.response.drive_s * cfg.response.sample_rate_hz)
    assert all(len(v) == n for v in a.values())
    quiet = config.load(["preset=tiny", "response.noise.body_accel=0", "response.bias.body_accel=0"])
    loud = config.load(["preset=tiny", "response.noise.body_accel=0.5", "response.bias.body_accel=3.0"])
    diff = S.simulate(loud, drive, CURRENTS)["body_accel"] - S.simulate(quiet, drive, CURRENTS)["body_accel"]
    rng = np.random.default_rng([drive.seed, 1])              # the drive's sensor stream: white noise, then the bias
    np.testing.assert_allclose(diff, 0.5 * rng.normal(0, 1, n) + 3.0 * rng.normal(), atol=1e-4)


def test_features_are_speed_normalised_and_blind_to_a_bias():
    """Body and wheel band powers of one class at 10 and 20 m/s, minus log speed, agree (features.py's argument:
    the road's velocity input is white with a power proportional to the speed); the raw powers are ~2x apart."""
    c = config.load(["preset=tiny", "response.roughness=geomean", "response.drive_s=40", "response.noise.body_accel=0",
                     "response.noise.wheel_accel=0", "response.noise.deflection=0", "response.speed_noise=0",
                     "response.current_switch_s=100"])
    fs = c.response.sample_rate_hz
    bands = F.bands(fs)
    inside = [j for j, (lo, hi) in enumerate(bands) if lo >= 0.5 and hi <= 8.0]   # under 14 Hz: 2.83 c/m at 5 m/s
    feats = {}
    for speed in (10.0, 20.0):
        logs = []
        for seed in range(6):
            x = S.simulate(c, S.Drive("gravel", "train", speed, 100 + seed, c.iso8608.gd_n0_m3["C"]), np.array([0.2]))
            sig = np.stack([x[n] for n in (*S.SIGNALS, "speed")])
            f, _, _ = F.windows_of(sig, fs, 30.0, 30.0, [0, 1])
            logs.append(f[0, :-1].reshape(2, len(bands))[:, inside])
        feats[speed] = np.mean(logs, axis=0)
    gap = np.abs(feats[20.0] - feats[10.0])
    assert gap.max() < 0.35, gap                 # within 40 % in power after normalising (the raw powers: 2x)
    sig = np.stack([x[n] for n in (*S.SIGNALS, "speed")])
    biased = sig.copy()
    biased[0] += 2.0
    f0, _, _ = F.windows_of(sig, fs, 2.0, 2.0, [0, 1, 2])
    f1, _, _ = F.windows_of(biased, fs, 2.0, 2.0, [0, 1, 2])
    np.testing.assert_allclose(f0, f1, atol=1e-6)


def test_windows_need_the_warmup_then_a_whole_window():
    fs = 100.0
    assert list(F.window_starts(int(3 * fs), fs, 2.0, 1.0)) == [100]
    assert len(F.window_starts(int(2.5 * fs), fs, 2.0, 1.0)) == 0
    f, raw, starts = F.windows_of(np.zeros((4, 250)), fs, 2.0, 1.0, [0, 1, 2])
    assert f.shape[0] == raw.shape[0] == len(starts) == 0


def test_temperature_scaling_recovers_an_overconfident_models_temperature():
    rng = np.random.default_rng(0)
    true_logits = rng.normal(0, 1.5, (20000, 4))
    y = np.array([rng.choice(4, p=p) for p in C.softmax(true_logits)])
    over = 3.0 * true_logits                                 # an overconfident model: logits 3x too large
    t = C.temperature(over, y)
    assert t == pytest.approx(3.0, rel=0.05)
    ece_over, _ = C.reliability(C.softmax(over), y)
    ece_fixed, rows = C.reliability(C.softmax(over, t), y)
    assert ece_over > 0.1 and ece_fixed < 0.02
    assert sum(r["n"] for r in rows) == len(y)


def test_a_frame_without_evidence_is_a_guess_among_the_roads_not_a_vote_for_the_first():
    """Uniform probabilities (a frame the camera's gate refused) say 1/K and are right 1/K of the time, whatever the
    road: calibrated. Scored by argmax's tie-break they were right exactly on road 0 (ECE 0.75 on that road, 0.25
    on the others)."""
    uniform = np.full((8, 4), 0.25)
    for road in range(4):
        assert C.reliability(uniform, np.full(8, road))[0] == pytest.approx(0.0)
    two = np.array([[0.5, 0.5, 0.0], [0.5, 0.5, 0.0]])       # a tie between two roads: half right if one is true
    assert C.reliability(two, np.array([1, 2]))[1][0]["accuracy"] == pytest.approx(0.25)


def test_linear_model_learns_separable_classes_and_its_interval_stays_in_0_1():
    rng = np.random.default_rng(1)
    y = np.repeat(np.arange(3), 200)
    x = rng.normal(0, 0.3, (600, 2)) + np.stack([y, -y], axis=1)
    m = M.fit_linear(x, y, 3, 1e-4, 0)
    assert (M.logits(m, x).argmax(1) == y).mean() > 0.95
    assert study.interval([1.0, 1.0, 0.9, 1.0], 0.95)[2] == 1.0


def test_cnn_trains_deterministically(cfg):
    rng = np.random.default_rng(2)
    raw = rng.normal(0, 1, (64, 4, 100)).astype(np.float32)
    y = np.repeat(np.arange(2), 32)
    raw[y == 1, :3] *= 3.0                                   # class 1 is three times as loud
    raw[:, 3] = 10.0                                         # the speed channel
    a = M.fit_cnn(raw, y, 2, epochs=3, batch_size=16, lr=0.01, seed=0)
    b = M.fit_cnn(raw, y, 2, epochs=3, batch_size=16, lr=0.01, seed=0)
    np.testing.assert_array_equal(M.logits(a, raw), M.logits(b, raw))
    assert (M.logits(a, raw).argmax(1) == y).mean() > 0.9


@pytest.mark.parametrize("override, message", [
    (["response.sample_rate_hz=300"], "response.sample_rate_hz = 300 must divide"),
    (["response.drive_s=2.5"], "must be at least the longest window"),
    (["response.roads=[asphalt,tarmac]"], "response.roads: 'tarmac' is not a configured road"),
    (["response.test_speeds_m_s=[10.0,15.0]"], r"test_speeds_m_s \[10.0\] are also in speeds_m_s"),
    (["fusion.response_window_s=3.5"], "fusion.response_window_s = 3.5 must be at most response.drive_s - 1 s"),
])
def test_bad_response_params_get_one_line(override, message):
    with pytest.raises(InputError, match=message) as err:
        config.load(["preset=tiny", *override])
    assert "\n" not in str(err.value)


def test_temperature_never_sharpens_past_what_all_right_validation_supports():
    """Separable validation logits: the NLL falls without limit as T -> 0; the fit stops where the mean confidence
    reaches Laplace's 1 - 1/(N + 2) (a fit with errors stays at its NLL optimum: the test above)."""
    rng = np.random.default_rng(3)
    y = rng.integers(0, 4, 300)
    z = rng.normal(0, 0.3, (300, 4))
    z[np.arange(300), y] += 2.0                              # every sample right, by a margin
    t = C.temperature(z, y)
    conf = C.softmax(z, t).max(axis=1).mean()
    assert conf == pytest.approx(1 - 1 / 302, abs=1e-6) and t > 0.1
    def nll(t_):
        return -np.log(C.softmax(z, t_)[np.arange(300), y]).mean()
    assert nll(t / 2) < nll(t)                               # the NLL alone would have gone sharper
    # the same 300 rows as the windows of 12 drives: 12 independent samples support 1 - 1/14, no more
    t12 = C.temperature(z, y, independent=12)
    assert C.softmax(z, t12).max(axis=1).mean() == pytest.approx(1 - 1 / 14, abs=1e-6) and t12 > t
