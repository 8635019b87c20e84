"""Integrator validation: the passive car against the frequency domain, step convergence of the MR
car, and agreement with scipy's adaptive solver."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from roadsense.roads import iso8608, profile
from roadsense.suspension import metrics, mr_damper
from roadsense.suspension import quarter_car as qc

CAR = qc.Car(410.0, 40.0, 20000.0, 185000.0)
SPEED, DT = 20.0, 1e-3
XS = 1e-5  # params.yaml mr_damper.sign_smoothing_m


def periodic_road(length_m, periods, gd=6.4e-5, seed=3, dt=DT):
    """ISO road of one period `length_m`, repeated; road_half for `periods` periods."""
    dx = profile.spacing_m(SPEED, dt)
    _, elev = iso8608.synthesize(length_m, dx, gd, (0.011, 2.83), seed)
    tiled = np.concatenate([np.tile(elev, periods), elev[:1]])
    return tiled, elev


def test_passive_rms_matches_frequency_domain():
    length = 100.0  # 5 s period; the first period settles, the second is measured
    road_half, elev = periodic_road(length, 2)
    period_s = length / SPEED
    sim = qc.rms(road_half, DT, CAR, qc.Damper.passive(1700.0), skip_s=period_s)[0]
    # the same harmonics in the frequency domain: sum |H(f_k)|^2 A_k^2 / 2
    dx = profile.spacing_m(SPEED, DT)
    spectrum = np.fft.rfft(elev) / len(elev)
    amp = 2 * np.abs(spectrum)
    f = np.fft.rfftfreq(len(elev), dx) * SPEED
    h = metrics.passive_response(f, CAR, 1700.0)
    for j, key in enumerate(metrics.METRICS):
        expected = np.sqrt(np.sum(np.abs(h[key]) ** 2 * amp**2 / 2))
        assert sim[j] == pytest.approx(expected, rel=0.02), key
    # and against the continuous ISO target: integral of |H|^2 Gd(n)/v over the band
    n = np.linspace(0.011, 2.83, 200001)
    hh = metrics.passive_response(n * SPEED, CAR, 1700.0)
    gd = iso8608.psd(n, 6.4e-5)
    target = np.sqrt(np.trapezoid(np.abs(hh["body_accel"]) ** 2 * gd, n))
    assert sim[0] == pytest.approx(target, rel=0.02)


@pytest.mark.parametrize("gd", [1.6e-5, 1.024e-3])
def test_halving_the_step_moves_every_rms_less_than_half_a_percent(gd):
    currents = np.array([0.0, 0.05, 0.3, 0.7, 1.0, 1.5, 2.0])
    coarse_road, _ = periodic_road(60.0, 1, gd=gd, dt=DT)
    fine_road, _ = periodic_road(60.0, 1, gd=gd, dt=DT / 2)
    coarse = qc.rms(coarse_road, DT, CAR, qc.Damper.mr(currents, XS), skip_s=0.5)
    fine = qc.rms(fine_road, DT / 2, CAR, qc.Damper.mr(currents, XS), skip_s=0.5)
    assert np.all(np.abs(coarse / fine - 1) < 0.005), coarse / fine - 1


def test_rk4_kernel_matches_scipy_on_the_mr_car():
    road_half, _ = periodic_road(20.0, 1, gd=2.56e-4)
    t_half = np.arange(len(road_half)) * DT / 2
    i = 0.8
    p = mr_damper.coefficients(i)
    tr = qc.trace(road_half, DT, CAR, qc.Damper.mr([i], XS))

    def rhs(t, y):
        xb, vb, xw, vw = y
        r = np.interp(t, t_half, road_half)
        fd = mr_damper.force(xb - xw, vb - vw, i, include_f0=False, sign_smoothing_m=XS) + CAR.spring_n_per_m * (xb - xw)
        return [vb, -fd / CAR.body_mass_kg, vw, (fd - CAR.tyre_n_per_m * (xw - r)) / CAR.wheel_mass_kg]

    ref = solve_ivp(rhs, (0, tr["time_s"][-1]), [road_half[0], 0, road_half[0], 0], t_eval=tr["time_s"],
                    rtol=1e-9, atol=1e-12, max_step=DT / 4)
    susp_ref = ref.y[0] - ref.y[2]
    err = np.sqrt(np.mean((tr["suspension_deflection_m"] - susp_ref) ** 2)) / np.sqrt(np.mean(susp_ref**2))
    assert err < 0.01
    assert p["c"] > 0


def test_batched_rms_equals_one_at_a_time():
    road_half, _ = periodic_road(20.0, 1)
    currents = np.linspace(0, 2, 70)  # > 2 thread blocks
    batch = qc.rms(road_half, DT, CAR, qc.Damper.mr(currents))
    single = np.vstack([qc.rms(road_half, DT, CAR, qc.Damper.mr([c]))[0] for c in currents[::17]])
    np.testing.assert_allclose(batch[::17], single, rtol=1e-12)
    tr = qc.trace(road_half, DT, CAR, qc.Damper.mr([currents[17]]))
    assert np.sqrt(np.mean(tr["body_accel_m_s2"] ** 2)) == pytest.approx(batch[17, 0], rel=1e-9)


def test_tanh_approximation():
    import numba

    f = numba.njit(lambda u: qc._tanh(u))
    u = np.linspace(-30, 30, 20001)
    assert max(abs(f(x) - np.tanh(x)) for x in u) < 3e-7


def test_hard_sign_chatters_and_smoothing_removes_it():
    """Backs the params.yaml/README claim: with the hard sgn(x) the relay term chatters near x = 0 on a
    smooth road at high current (RMS body accel ~+28 %, still there at dt/8); 10 um smoothing does not."""
    road, _ = periodic_road(60.0, 1, gd=1.6e-5)
    fine_road, _ = periodic_road(60.0, 1, gd=1.6e-5, dt=DT / 8)
    hard = qc.rms(road, DT, CAR, qc.Damper.mr([2.0], 0.0), 0.5)[0, 0]
    hard_fine = qc.rms(fine_road, DT / 8, CAR, qc.Damper.mr([2.0], 0.0), 0.5)[0, 0]
    smooth = qc.rms(road, DT, CAR, qc.Damper.mr([2.0], XS), 0.5)[0, 0]
    smooth_fine = qc.rms(fine_road, DT / 8, CAR, qc.Damper.mr([2.0], XS), 0.5)[0, 0]
    assert 1.2 < hard / smooth_fine < 1.4 and 1.2 < hard_fine / smooth_fine < 1.4
    assert abs(smooth / smooth_fine - 1) < 0.005


def test_preload_static_deflection_by_hand_and_rest_stays_at_rest():
    from roadsense.suspension import quarter_car as qc

    # 0 A, spring 20 000 N/m, k x on: (20000 + 5100) x + 32 tanh(0.58 sgn(x)) - 257 = 0, x > 0, sgn = 1
    x_eq = qc.static_deflection(0.0, 20000.0, 1.0, 1e5)
    assert x_eq == pytest.approx((257.0 - 32.0 * np.tanh(0.58)) / 25100.0, rel=1e-6)
    # 2 A: the relay (892 tanh(1.18) N) outweighs the preload: the car rests in the sgn(x) switch (|x| ~ smoothing)
    assert abs(qc.static_deflection(2.0, 20000.0, 1.0, 1e5)) < 1e-4
    car = qc.Car(410.0, 40.0, 20000.0, 185000.0)
    flat = np.zeros(2 * 2000 + 1)
    for i in (0.0, 0.5, 2.0):   # on a flat road the static equilibrium is a rest state
        assert qc.rms(flat, 0.001, car, qc.Damper.mr([i], 1e-5, True, 20000.0))[0, 0] < 1e-6


def test_preload_off_is_the_plain_law_and_on_moves_the_response():
    from roadsense.suspension import quarter_car as qc

    car = qc.Car(410.0, 40.0, 20000.0, 185000.0)
    t = np.arange(2 * 10000 + 1) * 0.0005
    road = 0.004 * np.sin(2 * np.pi * 1.3 * t) + 0.001 * np.sin(2 * np.pi * 7.0 * t)
    plain = qc.rms(road, 0.001, car, qc.Damper.mr([0.3], 1e-5, True), 1.0)
    kept = qc.rms(road, 0.001, car, qc.Damper.mr([0.3], 1e-5, True, 20000.0), 1.0)
    assert not np.allclose(plain, kept, rtol=0.01)


def test_preload_kept_a_current_switch_moves_the_car_smoothly_to_the_new_rest_state():
    """With f0, positions are in one fixed frame: switching 0 A -> 1 A at rest changes the force, not the position,
    and the car then settles at 1 A's rest deflection (9.6 mm less extended: 1 A's relay outweighs its preload)."""
    car = qc.Car(410.0, 40.0, 20000.0, 185000.0)
    n = 6000
    flat = np.zeros(2 * n + 1)
    currents = np.where(np.arange(n) < 1000, 0.0, 1.0)
    tr = qc.trace(flat, 0.001, car, qc.Damper.mr(currents, 1e-5, True, 20000.0))
    x0 = qc.static_deflection(0.0, 20000.0, 1.0, 1e5)
    x1 = qc.static_deflection(1.0, 20000.0, 1.0, 1e5)
    assert x0 == pytest.approx(0.0096, abs=2e-4) and abs(x1) < 1e-4
    defl, body = tr["suspension_deflection_m"], tr["body_displacement_m"]
    assert np.abs(defl[:1001]).max() < 1e-9                       # at rest until the switch
    assert np.abs(np.diff(body)).max() < 1e-4 and np.abs(np.diff(tr["wheel_displacement_m"])).max() < 1e-4
    assert defl[-1] == pytest.approx(x1 - x0, abs=2e-4)           # ... then at 1 A's rest state
    assert np.abs(defl[1001:1011]).max() < 1e-4                    # moving, not jumping


def test_preload_constant_current_equals_the_deviation_frame_solution():
    """A constant current with f0 is the old deviation-from-equilibrium model: y = x - x_eq, force
    (ks + k) y + alpha tanh(beta v + delta sgn(y + x_eq)) - alpha tanh(delta sgn(x_eq)), solved by scipy."""
    car = qc.Car(410.0, 40.0, 20000.0, 185000.0)
    road_half, _ = periodic_road(20.0, 1, gd=2.56e-4)
    t_half = np.arange(len(road_half)) * DT / 2
    i = 0.3
    p = mr_damper.coefficients(i)
    x_eq = qc.static_deflection(i, 20000.0, 1.0, 1.0 / XS)
    relay0 = p["alpha"] * np.tanh(p["delta"] * np.tanh(x_eq / XS))
    tr = qc.trace(road_half, DT, car, qc.Damper.mr([i], XS, True, 20000.0))

    def rhs(t, y):
        xb, vb, xw, vw = y
        r = np.interp(t, t_half, road_half)
        yd, v = xb - xw, vb - vw
        fd = ((car.spring_n_per_m + p["k"]) * yd + p["c"] * v
              + p["alpha"] * np.tanh(p["beta"] * v + p["delta"] * np.tanh((yd + x_eq) / XS)) - relay0)
        return [vb, -fd / car.body_mass_kg, vw, (fd - car.tyre_n_per_m * (xw - r)) / car.wheel_mass_kg]

    ref = solve_ivp(rhs, (0, tr["time_s"][-1]), [road_half[0], 0, road_half[0], 0], t_eval=tr["time_s"],
                    rtol=1e-9, atol=1e-12, max_step=DT / 4)
    susp_ref = ref.y[0] - ref.y[2]
    err = np.sqrt(np.mean((tr["suspension_deflection_m"] - susp_ref) ** 2)) / np.sqrt(np.mean(susp_ref**2))
    assert err < 0.01


def test_unilateral_tyre_never_pulls_and_the_tension_share_is_counted():
    car = qc.Car(410.0, 40.0, 20000.0, 185000.0)
    lifted = qc.Car(410.0, 40.0, 20000.0, 185000.0, lift_off=True)
    t = np.arange(2 * 6000 + 1) * 0.0005
    road = 0.03 * np.sin(2 * np.pi * 10.0 * t)    # wheel hop, 30 mm: more than the 23.9 mm static tyre deflection
    lin = qc.ride(road, 0.001, car, qc.Damper.passive(1700.0), 1.0)
    uni = qc.ride(road, 0.001, lifted, qc.Damper.passive(1700.0), 1.0)
    tr = qc.trace(road, 0.001, car, qc.Damper.passive(1700.0))
    keep = tr["time_s"] >= 1.0
    static = car.static_tyre_load_n / car.tyre_n_per_m
    assert static == pytest.approx(0.0239, abs=1e-4)
    assert lin["tyre_tension_share"][0] == pytest.approx(np.mean(tr["tyre_deflection_m"][keep] > static), abs=1e-9)
    assert lin["tyre_tension_share"][0] > 0.05
    assert not np.allclose(lin["rms"], uni["rms"], rtol=0.01)   # capping the tyre force changes the ride
    smooth = qc.ride(0.001 * np.sin(2 * np.pi * 1.0 * t), 0.001, car, qc.Damper.passive(1700.0), 1.0)
    assert smooth["tyre_tension_share"][0] == 0.0


def test_the_population_kernel_is_vectorised():
    """The GA's cost is this kernel's step loop over a block of individuals; it must compile to packed (SIMD)
    arithmetic. An array expression inside its prange once made it scalar and 3.8x slower with identical results,
    which no accuracy test sees. Compiled afresh (numba does not disassemble cached code)."""
    import platform
    import re

    import numba as nb

    opts = {k: v for k, v in qc._rms_kernel.targetoptions.items() if k not in ("cache", "nopython")}
    kernel = nb.njit(**opts)(qc._rms_kernel.py_func)
    road = np.zeros(201)
    d = qc.Damper.mr(np.linspace(0.0, 2.0, 40))
    kernel(road, 1e-3, 0, *qc._car_args(CAR), *qc._damper_args(d), np.zeros((len(d), 4)))
    asm = "".join(kernel.inspect_asm().values())
    packed = {"x86_64": r"\bv?divpd\b", "AMD64": r"\bv?divpd\b", "aarch64": r"\bfdiv\s+v\d+\.2d", "arm64": r"\bfdiv\s+v\d+\.2d"}
    assert platform.machine() in packed, f"no packed-divide pattern for {platform.machine()}"
    assert len(re.findall(packed[platform.machine()], asm)) >= 4, "the step loop over individuals is not vectorised"
