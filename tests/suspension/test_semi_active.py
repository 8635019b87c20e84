"""The semi-active controllers: each law's command against cases worked by hand, the closed loop against
the open-loop integrator, the response delay, and the textbook behaviour of skyhook and groundhook."""

import numpy as np
import pytest

from roadsense.suspension import actuator as act
from roadsense.suspension import mr_damper
from roadsense.suspension import quarter_car as qc
from roadsense.suspension import semi_active as sa

CAR = qc.Car(body_mass_kg=410.0, wheel_mass_kg=40.0, spring_n_per_m=20000.0, tyre_n_per_m=185000.0)  # Table 3
LAW = {name: i for i, name in enumerate(sa.LAWS)}
SMOOTH = 1e-5


def cmd(law, gain, x=0.01, v=0.2, vb=0.1, vw=-0.1, ab=0.0, mix=0.5, lo=0.0, hi=2.0):
    return sa.command(LAW[law], gain, mix, x, v, vb, vw, ab, lo, hi, 1.0, 1.0 / SMOOTH)


def test_on_off_laws_by_hand():
    # skyhook on-off: on when the body moves the way the damper is stretching (vb * v > 0)
    assert cmd("sky_onoff", 1.5, v=0.2, vb=0.1) == 1.5
    assert cmd("sky_onoff", 1.5, v=-0.2, vb=0.1) == 0.0
    assert cmd("sky_onoff", 3.0, v=0.2, vb=0.1) == 2.0          # clipped to the damper's 2 A
    assert cmd("sky_onoff", 1.5, v=0.2, vb=0.1, lo=0.2) == 1.5
    assert cmd("sky_onoff", 1.5, v=-0.2, vb=0.1, lo=0.2) == 0.2  # off = the lower current bound
    # acceleration-driven damping: on when ab * v > 0
    assert cmd("add", 1.0, v=0.2, ab=3.0) == 1.0
    assert cmd("add", 1.0, v=0.2, ab=-3.0) == 0.0
    assert cmd("constant", 0.7, v=-5.0) == 0.7


def test_continuous_skyhook_asks_for_the_current_whose_force_it_wants():
    # at x = 0.01 m, v = 0.2 m/s the damper at 1 A gives (eq. 2.2, coefficients of section 2.2)
    # c v + k x + alpha tanh(beta v + delta) = 3161*0.2 + 3400*0.01 + 706*tanh(20 + 0.88) = 1372.2 N
    f_1a = 3161 * 0.2 + 3400 * 0.01 + 706 * np.tanh(20.88)
    assert f_1a == pytest.approx(1372.2, abs=0.05)
    # skyhook wants F = c_sky * vb: with vb = 0.1 m/s, c_sky = 13 722 N s/m asks for 1372.2 N -> 1 A
    assert cmd("skyhook", f_1a / 0.1, x=0.01, v=0.2, vb=0.1) == pytest.approx(1.0)
    # the body moving against the stretch (vb * v < 0) cannot be helped: minimum current
    assert cmd("skyhook", f_1a / 0.1, x=0.01, v=0.2, vb=-0.1) == 0.0
    # more force than 2 A can give: 2 A
    assert cmd("skyhook", 1e6, x=0.01, v=0.2, vb=0.1) == 2.0


def test_groundhook_and_hybrid_by_hand():
    f_1a = 3161 * 0.2 + 3400 * 0.01 + 706 * np.tanh(20.88)
    # groundhook wants F = -c_gnd * vw, possible when -vw * v > 0: vw = -0.1, v = 0.2
    assert cmd("groundhook", f_1a / 0.1, vw=-0.1, vb=-5.0) == pytest.approx(1.0)
    assert cmd("groundhook", f_1a / 0.1, vw=0.1) == 0.0
    # hybrid, mix 0.5, both terms active (vb = 0.1, vw = -0.1): F = c (0.5 * 0.1 + 0.5 * 0.1) = 0.1 c
    assert cmd("hybrid", f_1a / 0.1, vb=0.1, vw=-0.1) == pytest.approx(1.0)
    # only the skyhook half active (vw = +0.1): F = c * 0.5 * 0.1, half the force -> a current below 1 A
    assert 0.0 < cmd("hybrid", f_1a / 0.1, vb=0.1, vw=0.1) < 1.0
    # mix 1 is skyhook, mix 0 groundhook
    assert cmd("hybrid", 9000.0, vb=0.1, vw=0.3, v=0.2, mix=1.0) == cmd("skyhook", 9000.0, vb=0.1, vw=0.3, v=0.2)
    assert cmd("hybrid", 9000.0, vb=0.5, vw=-0.1, v=0.2, mix=0.0) == cmd("groundhook", 9000.0, vb=0.5, vw=-0.1, v=0.2)


def _road(freq_hz, seconds=20.0, dt=0.001, amp=0.01):
    t = np.arange(2 * int(seconds / dt) + 1) * dt / 2
    return amp * np.sin(2 * np.pi * freq_hz * t)


def test_constant_law_is_the_open_loop_integrator():
    road = _road(1.3) + 0.002 * np.sin(2 * np.pi * 9.0 * np.arange(40001) * 0.0005)
    currents = [0.0, 0.3, 2.0]
    ref = qc.rms(road, 0.001, CAR, qc.Damper.mr(currents, SMOOTH), 2.0)
    got = sa.simulate(road, 0.001, CAR, sa.Settings.of("constant", currents), actuator=act.Actuator("delay", 0.02), sign_smoothing_m=SMOOTH,
                      skip_s=2.0)
    np.testing.assert_allclose(got["rms"], ref, rtol=1e-12)
    np.testing.assert_allclose(got["mean_current_a"], currents, rtol=1e-12)


def test_applied_currents_replay_through_the_open_loop_integrator():
    road = _road(1.3)
    res = sa.simulate(road, 0.001, CAR, sa.Settings.of("skyhook", [5000.0]), actuator=act.Actuator("delay", 0.02), sign_smoothing_m=SMOOTH,
                      keep_currents=True)
    tr = qc.trace(road, 0.001, CAR, qc.Damper.mr(res["currents_a"][0], SMOOTH))
    assert res["currents_a"][0].std() > 0.1    # it does switch
    assert np.sqrt(np.mean(tr["body_accel_m_s2"] ** 2)) == pytest.approx(res["rms"][0, 0], rel=1e-9)
    assert np.sqrt(np.mean(tr["tyre_deflection_m"] ** 2)) == pytest.approx(res["rms"][0, 2], rel=1e-9)


def test_the_current_reaches_the_damper_delay_steps_later():
    # flat road, then a bump at 0.5 s: the car is at rest (vb * v = 0, current off) until the bump
    dt = 0.001
    t = np.arange(2 * 2000 + 1) * dt / 2
    road = np.where(t > 0.5, 0.02 * np.sin(2 * np.pi * 2.0 * (t - 0.5)), 0.0)
    first_on = {}
    for delay in (0, 20):
        cur = sa.simulate(road, dt, CAR, sa.Settings.of("sky_onoff", [2.0]), actuator=act.Actuator("delay", delay * dt),
                          sign_smoothing_m=SMOOTH, keep_currents=True)["currents_a"][0]
        first_on[delay] = int(np.argmax(cur > 0))
    assert first_on[0] > 500
    assert first_on[20] == first_on[0] + 20


def test_skyhook_beats_every_constant_current_at_body_resonance_and_groundhook_holds_the_wheel():
    body = _road(1.3)   # just above the body mode (1.1 Hz on the spring, 1.25 Hz with eq. 2.2's k x at 0 A)
    const = sa.simulate(body, 0.001, CAR, sa.Settings.of("constant", np.linspace(0, 2, 41)), sign_smoothing_m=SMOOTH,
                        skip_s=5.0)["rms"]
    sky = sa.simulate(body, 0.001, CAR, sa.Settings.of("skyhook", [10000.0]), sign_smoothing_m=SMOOTH, skip_s=5.0)["rms"]
    assert sky[0, 0] < const[:, 0].min()          # body acceleration
    wheel = _road(10.0)
    res = sa.simulate(wheel, 0.001, CAR, sa.Settings.concat([sa.Settings.of("groundhook", [5000.0]),
                                                             sa.Settings.of("skyhook", [5000.0])]),
                      sign_smoothing_m=SMOOTH, skip_s=5.0)["rms"]
    assert res[0, 2] < 0.8 * res[1, 2]            # tyre deflection near wheel hop: groundhook holds the wheel


def test_unknown_law_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown semi-active law 'sky'"):
        sa.Settings.of("sky", [1.0])


def test_numpy_coefficients_match_the_scalar_law():
    i = np.linspace(0, 2, 9)
    p = mr_damper.coefficients(i)
    for j, x in enumerate(i):
        assert (p["c"][j], p["k"][j], p["alpha"][j], p["beta"][j], p["delta"][j]) == mr_damper.coefficients_scalar(x)


def test_force_to_current_is_within_a_newton_of_the_best_current():
    """The inversion against a 200 001-point scan of the law, over deflections, rates and targets a car meets."""
    rng = np.random.default_rng(0)
    grid = np.linspace(0.0, 2.0, 200001)
    worst = 0.0
    for _ in range(300):
        x, v = rng.uniform(-0.05, 0.05), rng.uniform(-1.0, 1.0) * 10 ** rng.uniform(-3, 0)
        f = mr_damper.force(x, v, grid, include_f0=False, sign_smoothing_m=SMOOTH)
        target = rng.uniform(f.min() - 50.0, f.max() + 50.0)
        best = np.abs(f - target).min()
        i = sa._nearest(target, x, v, 0.0, 2.0, 1.0, 1.0 / SMOOTH)
        got = abs(float(mr_damper.force(x, v, i, include_f0=False, sign_smoothing_m=SMOOTH)) - target)
        worst = max(worst, got - best)
    assert worst <= 1.0, worst


def test_lag_actuator_reaches_63_percent_after_one_time_constant():
    dt, tau = 0.001, 0.02
    cmd = np.where(np.arange(200) >= 50, 2.0, 0.0)
    lag = act.apply(cmd, dt, act.Actuator("lag", tau))
    delay = act.apply(cmd, dt, act.Actuator("delay", tau))
    assert lag[49] == 0.0 and lag[50] == pytest.approx(2.0 * (1 - np.exp(-dt / tau)))
    assert lag[49 + 20] == pytest.approx(2.0 * (1 - np.exp(-1.0)), rel=1e-9)
    assert delay[69] == 0.0 and delay[70] == 2.0
    np.testing.assert_array_equal(act.apply(cmd, dt, act.Actuator("lag", 0.0)), cmd)
    with pytest.raises(ValueError, match="control.actuator 'ramp'"):
        act.Actuator("ramp", 0.01)


def test_closed_loop_lag_is_the_open_loop_lag_of_its_commands():
    """In the closed loop the lag smooths the on-off law's switching: no step jumps by more than one lag step."""
    road = _road(1.3)
    res = sa.simulate(road, 0.001, CAR, sa.Settings.of("sky_onoff", [1.0]), actuator=act.Actuator("lag", 0.01),
                      sign_smoothing_m=SMOOTH, keep_currents=True)
    cur = res["currents_a"][0]
    # a lag never jumps: every step moves the current by at most (1 - e^{-dt/tau}) of the 1 A swing
    assert np.abs(np.diff(cur)).max() <= 1.0 * (1 - np.exp(-0.1)) + 1e-12
    assert 0.05 < cur.mean() < 0.95


def test_with_the_preload_the_closed_loop_and_the_open_loop_share_one_frame():
    road = _road(1.3)
    kw = dict(actuator=act.Actuator("delay", 0.02), sign_smoothing_m=SMOOTH, include_f0=True, keep_currents=True)
    res = sa.simulate(road, 0.001, CAR, sa.Settings.of("sky_onoff", [1.5]), **kw)
    tr = qc.trace(road, 0.001, CAR, qc.Damper.mr(res["currents_a"][0], SMOOTH, True, CAR.spring_n_per_m))
    assert np.sqrt(np.mean(tr["body_accel_m_s2"] ** 2)) == pytest.approx(res["rms"][0, 0], rel=1e-9)
    assert np.sqrt(np.mean(tr["suspension_deflection_m"] ** 2)) == pytest.approx(res["rms"][0, 1], rel=1e-9)
