import numpy as np
import pytest

from roadsense.io import InputError
from roadsense.roads import iso8608, measured, profile


@pytest.mark.parametrize("gd", [1.6e-5, 2.56e-4])
def test_welch_psd_of_synthesised_profile_matches_iso_target(gd):
    dx = 0.05
    _, elev = iso8608.synthesize(2000.0, dx, gd, (0.011, 2.83), seed=5)
    n, g = iso8608.welch_psd(elev, dx, segment_m=200.0)
    sel = (n > 0.05) & (n < 2.0)
    ratio = g[sel] / iso8608.psd(n[sel], gd)
    # each Welch bin scatters; the band average and the fitted level must hit the target
    assert np.exp(np.mean(np.log(ratio))) == pytest.approx(1.0, rel=0.15)
    assert iso8608.fitted_gd_n0(elev, dx, (0.05, 2.0), segment_m=200.0) == pytest.approx(gd, rel=0.15)
    # variance equals the PSD summed over the harmonic grid n_k = k / L in the band (Parseval)
    nk = np.arange(1, 10000) / 2000.0
    nk = nk[(nk >= 0.011) & (nk <= 2.83)]
    assert elev.var() == pytest.approx(np.sum(iso8608.psd(nk, gd)) / 2000.0, rel=1e-6)


def test_synthesis_is_deterministic_and_seeded():
    a = iso8608.synthesize(50.0, 0.01, 6.4e-5, (0.011, 2.83), seed=1)[1]
    b = iso8608.synthesize(50.0, 0.01, 6.4e-5, (0.011, 2.83), seed=1)[1]
    c = iso8608.synthesize(50.0, 0.01, 6.4e-5, (0.011, 2.83), seed=2)[1]
    assert np.array_equal(a, b) and not np.allclose(a, c)


def test_time_signal_samples_every_half_step():
    dist = np.arange(0, 10.001, 0.01)
    elev = np.sin(dist)
    half = profile.time_signal(dist, elev, speed_m_s=20.0, dt_s=1e-3)
    assert len(half) % 2 == 1
    np.testing.assert_allclose(half, np.sin(np.arange(len(half)) * 0.01), atol=1e-12)


def _csv(tmp_path, text):
    p = tmp_path / "road.csv"
    p.write_text(text)
    return p


def test_measured_profile_round_trip(tmp_path):
    p = _csv(tmp_path, "distance_m,elevation_m\n0,0\n1,0.01\n2,-0.01\n")
    d, e = measured.read_profile(p)
    assert d.tolist() == [0, 1, 2] and e.tolist() == [0, 0.01, -0.01]
    np.testing.assert_allclose(measured.resample(d, e, 0.5, 2.0), [0, 0.005, 0.01, 0.0])


@pytest.mark.parametrize("text, expect", [
    ("distance_m,height\n0,0\n1,1\n", "missing column(s) elevation_m"),
    ("distance_m,elevation_m\n0,0\n1,\n", "missing or non-numeric value at data row 2"),
    ("distance_m,elevation_m\n0,0\n1,nan\n", "elevation_m has a missing"),
    ("distance_m,elevation_m\n0,0\n1,0\n1,0\n", "strictly increasing; it is not at data row 3"),
    ("distance_m,elevation_m\n0,0\n", "at least 2 points"),
    ("", "not a readable CSV"),
])
def test_bad_profile_csv_is_one_line_error_naming_the_file(tmp_path, text, expect):
    p = _csv(tmp_path, text)
    with pytest.raises(InputError) as err:
        measured.read_profile(p)
    msg = str(err.value)
    assert str(p) in msg and expect in msg and "\n" not in msg


@pytest.mark.parametrize("make, expect", [(lambda p: p.mkdir(), "a folder"), (lambda p: None, "no such file")])
def test_profile_path_that_is_no_file_says_what_it_is(tmp_path, make, expect):
    p = tmp_path / "road.csv"
    make(p)
    with pytest.raises(InputError, match=f"road.csv: {expect} \\(expected a road profile CSV\\)$"):
        measured.read_profile(p)


def test_profile_too_short_for_the_road(tmp_path):
    with pytest.raises(InputError, match="covers 1.00 m but the road needs"):
        measured.resample(np.array([0.0, 1.0]), np.zeros(2), 0.01, 50.0, "x.csv")


def test_fitted_gd_n0_is_unbiased_over_realisations():
    gd, dx, band = 2.56e-4, 0.05, (0.011, 2.83)
    fits, logs = [], []
    for seed in range(200):
        _, elev = iso8608.synthesize(200.0, dx, gd, band, seed=seed)
        fits.append(iso8608.fitted_gd_n0(elev, dx, band) / gd)
        n, g = iso8608.welch_psd(elev, dx, 50.0)
        sel = (n >= band[0]) & (n <= band[1]) & (g > 0)
        logs.append(np.exp(np.mean(np.log(g[sel] * (n[sel] / 0.1) ** 2))) / gd)
    assert np.mean(fits) == pytest.approx(1.0, abs=0.005)      # standard error over 200 seeds ~0.0014
    assert np.mean(logs) < 0.99                                  # the mean-of-logs estimator it replaced: biased low


@pytest.mark.parametrize("n, nperseg", [(4000, 400), (4001, 333), (1000, 1000), (300, 500), (1024, 256)])
def test_numpy_welch_equals_scipy_welch_and_the_t_quantile_equals_scipy_stats(n, nperseg):
    """roadsense.welch stands in for scipy.signal.welch (its import alone costs a stage 2.5 s): equal to it on
    odd and even segments, a segment longer than the signal, a ragged tail. Same for stdtrit and stats.t.ppf."""
    from scipy import signal, stats

    from roadsense.suspension.intervals import interval
    from roadsense.welch import welch

    x = np.random.default_rng(n).normal(size=n).cumsum() + 3.0
    f, p = welch(x, fs=50.0, nperseg=nperseg)
    f_ref, p_ref = signal.welch(x, fs=50.0, nperseg=min(n, nperseg))
    np.testing.assert_allclose(f, f_ref, rtol=1e-12)
    np.testing.assert_allclose(p, p_ref, rtol=1e-10, atol=1e-14 * p_ref.max())
    v = x[:7]
    h = stats.t.ppf(0.975, 6) * v.std(ddof=1) / np.sqrt(7)
    assert interval(v, 0.95) == pytest.approx((v.mean(), v.mean() - h, v.mean() + h), rel=1e-12)


def test_a_repeated_section_runs_on_without_a_step_or_kink_and_keeps_its_roughness():
    """A 10 m scan tiled to 200 m: no slope or curvature beyond the section's own at the seams (a plain copy jumps),
    the roughness kept, the first copy the detrended section itself."""
    from roadsense.roads import measured

    rng = np.random.default_rng(1)
    kernel = np.hanning(41) / np.hanning(41).sum()
    for _ in range(3):
        section = np.convolve(rng.normal(0, 1e-3, 1200), kernel, mode="valid")[:1001] + np.linspace(0, 0.05, 1001)
        tiled = measured.tile(section, 20000)
        x = np.arange(section.size, dtype=float)
        flat = section - np.polyval(np.polyfit(x, section, 1), x)
        assert tiled.shape == (20000,) and np.allclose(tiled[:900], flat[:900])
        for order in (1, 2):
            own = np.abs(np.diff(flat, order)).max()
            assert np.abs(np.diff(tiled, order)).max() <= 1.05 * own
        assert 0.85 < tiled.std() / flat.std() < 1.15
    assert np.abs(np.diff(np.tile(flat, 20), 2)).max() > 2 * np.abs(np.diff(flat, 2)).max()  # what the seams avoid


def test_a_measured_profile_is_detrended_and_refused_where_too_coarse_or_too_few():
    """A grade does not move a quarter car but dominates a PSD: ISO 8608's analysis removes it, and so does the
    road stage. Two points per shortest wavelength of the band at least (a coarser survey lost the roughness)."""
    band = (0.011, 2.83)
    d, z = iso8608.synthesize(200.0, 0.05, 2.56e-4, band, seed=4)
    flat = measured.prepared(d, z, "road.csv", band)
    graded = measured.prepared(d, z + 0.05 * d + 3.0, "road.csv", band)
    assert graded[1] == pytest.approx(flat[1] + 0.05, abs=1e-12)
    np.testing.assert_allclose(graded[0], flat[0], atol=1e-9)
    assert iso8608.fitted_gd_n0(graded[0], 0.05, band) == pytest.approx(iso8608.fitted_gd_n0(flat[0], 0.05, band))
    with pytest.raises(InputError, match=r"road.csv: points every 0.2 m \(median\); the ISO 8608 band up to 2.83 "):
        measured.prepared(d[::4], z[::4], "road.csv", band)
    with pytest.raises(InputError, match="road.csv: 21 points; a road needs at least 22"):
        measured.prepared(d[:21], z[:21], "road.csv", band)
    measured.check_roughness(iso8608.fitted_gd_n0(z, 0.05, band), "road.csv")              # class C: a road
    with pytest.raises(InputError, match="is elevation_m in m"):
        measured.check_roughness(iso8608.fitted_gd_n0(1000 * z, 0.05, band), "road.csv")   # the same in mm
