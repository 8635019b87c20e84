"""The field's semi-active controllers on the same MR damper, in closed loop with the quarter car.

Each controller sees only what a car can measure: body and wheel absolute velocities (integrated
accelerometers), the suspension deflection x and its rate v = vb - vw, and the body acceleration of the
previous step (an accelerometer reading). It commands a current in [i_lo, i_hi] (the RD-8041's 0-2 A),
which reaches the damper through the actuator (actuator.py: pure delay or first-order lag).

Sign convention (quarter_car.py): the damper force f_d acts as -f_d on the body and +f_d on the wheel,
and a passive damper gives f_d = c v. So a desired body force -F (skyhook: F = g vb) is a damper
force F, which a semi-active damper can only give when F has the sign of v.

  law        gain [unit]      commanded current
  constant   current [A]      the gain, always (the Table 4 strategy; the consistency check against qc.rms)
  sky_onoff  on-current [A]   gain if vb v > 0 else i_lo                                  (Karnopp 1974)
  skyhook    c_sky [N s/m]    the current whose force is nearest F = c_sky vb, if vb v > 0, else i_lo
  groundhook c_gnd [N s/m]    the current whose force is nearest F = -c_gnd vw, if -vw v > 0, else i_lo
  hybrid     c [N s/m]        F = c (mix s_sky + (1 - mix) s_gnd), s_sky = vb if vb v > 0 else 0,
                              s_gnd = -vw if -vw v > 0 else 0                         (Ahmadian 2004)
  add        on-current [A]   gain if ab v > 0 else i_lo        (acceleration-driven damping, Savaresi 2005)

With the preload f0 kept (include_f0), positions stay in quarter_car's fixed frame and f0(i) is part of the
force; the force-to-current inversion targets the damper's dynamic force (eq. 2.2 without f0, which the
spring's offset balances).

"Nearest force" is exact: the damper law is not monotone in the current everywhere (k falls, alpha peaks
near 1.9 A), so FORCE_GRID currents across [i_lo, i_hi] bracket the roots of F(i) - target; the lowest
bracketed root is found by bisection (the least current that gives the force), and where no node pair
brackets one, a golden-section search around the nearest node finds the closest force (<= 1 N from the
best of a 200 001-point scan: tests/suspension/test_semi_active.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from . import actuator as act
from . import metrics, mr_damper
from . import quarter_car as qc

LAWS = ("constant", "sky_onoff", "skyhook", "groundhook", "hybrid", "add")
GAIN_UNIT = {"constant": "A", "sky_onoff": "A", "skyhook": "N s/m", "groundhook": "N s/m", "hybrid": "N s/m",
             "add": "A"}
FORCE_GRID = 41


@dataclass(frozen=True)
class Settings:
    """One controller setting per entry (arrays of equal length): law index into LAWS and gain."""

    law: np.ndarray
    gain: np.ndarray

    @staticmethod
    def of(law: str, gains) -> "Settings":
        if law not in LAWS:
            raise ValueError(f"unknown semi-active law '{law}' (one of {list(LAWS)})")
        g = np.atleast_1d(np.asarray(gains, dtype=float))
        return Settings(np.full(len(g), LAWS.index(law), dtype=np.int64), g)

    @staticmethod
    def concat(parts: list["Settings"]) -> "Settings":
        return Settings(np.concatenate([p.law for p in parts]), np.concatenate([p.gain for p in parts]))

    def __len__(self) -> int:
        return len(self.gain)


@nb.njit(inline="always", fastmath=True)
def _coeffs(i, stiffness):
    c, k, a, beta, delta = mr_damper.coefficients_scalar(i)
    return c, k * stiffness, a, beta, delta


@nb.njit(inline="always", fastmath=True)
def _force(i, x, v, stiffness, inv_xs):
    c, k, a, beta, delta = _coeffs(i, stiffness)
    return c * v + k * x + a * qc._tanh(beta * v + delta * qc._tanh(x * inv_xs))


@nb.njit(inline="always", fastmath=True)
def _nearest(target, x, v, i_lo, i_hi, stiffness, inv_xs):
    step = (i_hi - i_lo) / (FORCE_GRID - 1)
    e_prev = _force(i_lo, x, v, stiffness, inv_xs) - target
    best_i, best_e = i_lo, abs(e_prev)
    for n in range(1, FORCE_GRID):
        i = i_lo + step * n
        e = _force(i, x, v, stiffness, inv_xs) - target
        if e_prev * e <= 0.0:        # a root in [i - step, i]: bisect it
            lo, hi, e_lo = i - step, i, e_prev
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                e_mid = _force(mid, x, v, stiffness, inv_xs) - target
                if e_lo * e_mid <= 0.0:
                    hi = mid
                else:
                    lo, e_lo = mid, e_mid
            return 0.5 * (lo + hi)
        if abs(e) < best_e:
            best_i, best_e = i, abs(e)
        e_prev = e
    # no root: the nearest force lies within a step of the nearest node (golden section on |F - target|)
    lo, hi = max(i_lo, best_i - step), min(i_hi, best_i + step)
    g = 0.6180339887498949
    a, b = hi - g * (hi - lo), lo + g * (hi - lo)
    fa, fb = abs(_force(a, x, v, stiffness, inv_xs) - target), abs(_force(b, x, v, stiffness, inv_xs) - target)
    for _ in range(40):
        if fa < fb:
            hi, b, fb = b, a, fa
            a = hi - g * (hi - lo)
            fa = abs(_force(a, x, v, stiffness, inv_xs) - target)
        else:
            lo, a, fa = a, b, fb
            b = lo + g * (hi - lo)
            fb = abs(_force(b, x, v, stiffness, inv_xs) - target)
    mid = 0.5 * (lo + hi)
    return mid if abs(_force(mid, x, v, stiffness, inv_xs) - target) < best_e else best_i


@nb.njit(fastmath=True)
def command(law, gain, mix, x, v, vb, vw, ab, i_lo, i_hi, stiffness, inv_xs):
    """The current a controller asks for, from measured signals (see the module docstring)."""
    if law == 0:
        return min(max(gain, i_lo), i_hi)
    if law == 1:
        return min(max(gain, i_lo), i_hi) if vb * v > 0.0 else i_lo
    if law == 5:
        return min(max(gain, i_lo), i_hi) if ab * v > 0.0 else i_lo
    s_sky = vb if vb * v > 0.0 else 0.0
    s_gnd = -vw if -vw * v > 0.0 else 0.0
    if law == 2:
        target = gain * s_sky
    elif law == 3:
        target = gain * s_gnd
    else:
        target = gain * (mix * s_sky + (1.0 - mix) * s_gnd)
    if target == 0.0:
        return i_lo
    return _nearest(target, x, v, i_lo, i_hi, stiffness, inv_xs)


@nb.njit(parallel=True, fastmath=True, cache=True)
def _closed_loop_kernel(road, h, n_skip, mb, mw, ks, kt, cap, laws, gains, mix, i_lo, i_hi, delay, lag, stiffness,
                        inv_xs, f0, out, currents):
    """out[j] = sums over steps n >= n_skip of (body accel^2, susp. deflection^2, tyre deflection^2, current,
    steps with the linear tyre in tension); currents[j, n] = current applied at step n when currents has a row
    per setting (else it is (0, 0)). gains has one column (a fixed gain) or one per step (a gain schedule: the
    road-scheduled tuning on a route). Each run starts at rest at its first current's rest state."""
    n_set = laws.shape[0]
    n_steps = (road.shape[0] - 1) // 2
    keep_trace = currents.shape[1] == n_steps
    lift = (mb + mw) * qc.GRAVITY / kt
    per_step = gains.shape[1] > 1
    for j in nb.prange(n_set):
        buf = np.empty(delay + 1)
        # at rest every law but `constant` asks for i_lo (no velocity yet), whatever the deflection
        i = command(laws[j], gains[j, 0], mix, 0.0, 0.0, 0.0, 0.0, 0.0, i_lo, i_hi, stiffness, inv_xs)
        x0 = qc.static_deflection(i, ks, stiffness, inv_xs) if f0 else 0.0
        xb, vb, xw, vw, ab = road[0] + x0, 0.0, road[0], 0.0, 0.0
        s0 = s1 = s2 = s3 = s4 = 0.0
        for n in range(n_steps):
            x, v = xb - xw, vb - vw
            cmd = command(laws[j], gains[j, n] if per_step else gains[j, 0], mix, x, v, vb, vw, ab, i_lo, i_hi,
                          stiffness, inv_xs)
            i = act.respond(buf, n, cmd, delay, lag, i)
            c, k, a, beta, delta = _coeffs(i, stiffness)
            r0, rh, r1 = road[2 * n], road[2 * n + 1], road[2 * n + 2]
            nxb, nvb, nxw, nvw, ab = qc._rk4(xb, vb, xw, vw, r0, rh, r1, h, mb, mw, ks, kt, cap, c, k, a, beta, delta,
                                             inv_xs, (-18.0 * i - 257.0) if f0 else 0.0)
            if n >= n_skip:
                s0 += ab * ab
                s1 += (x - x0) * (x - x0)
                s2 += (xw - r0) * (xw - r0)
                s3 += i
                s4 += 1.0 if xw - r0 > lift else 0.0
            if keep_trace:
                currents[j, n] = i
            xb, vb, xw, vw = nxb, nvb, nxw, nvw
        out[j, 0], out[j, 1], out[j, 2], out[j, 3], out[j, 4] = s0, s1, s2, s3, s4


def configured(cfg, road_half: np.ndarray, settings: Settings, *, car: qc.Car | None = None,
               actuator: act.Actuator | None = None, stiffness: bool | None = None, **kw) -> dict[str, np.ndarray]:
    """simulate() with params.yaml's car, damper, current bounds, hybrid mix and actuator; a study may set the car,
    the actuator and eq. 2.2's k x term other than params.yaml's."""
    m = cfg.mr_damper
    return simulate(road_half, cfg.simulation.dt_s, car or metrics.car_from(cfg), settings, mix=cfg.semi_active.hybrid_mix,
                    current_bounds_a=cfg.ga.current_bounds_a, actuator=actuator or act.Actuator.of(cfg),
                    sign_smoothing_m=m.sign_smoothing_m, stiffness=m.stiffness_term if stiffness is None else stiffness,
                    include_f0=m.include_f0, **kw)


def simulate(road_half: np.ndarray, dt: float, car: qc.Car, settings: Settings, *, mix: float = 0.5,
             current_bounds_a=(0.0, mr_damper.I_MAX_A), actuator: act.Actuator = act.Actuator(),
             sign_smoothing_m: float = 0.0, stiffness: bool = True, include_f0: bool = False, skip_s: float = 0.0,
             keep_currents: bool = False, gain_schedule: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Closed-loop RMS (body accel, suspension deflection, tyre deflection) per setting, shape (P, 3), the mean
    current (P,), the share of steps with the linear tyre in tension (P,), and with keep_currents the applied
    current per step (P, N). gain_schedule (P, N): each setting's gain per step instead of settings.gain."""
    road_half, n_steps, n_skip = qc.steps(road_half, dt, skip_s)
    gains = settings.gain[:, None] if gain_schedule is None else np.asarray(gain_schedule, dtype=float)
    if gains.shape not in ((len(settings), 1), (len(settings), n_steps)):
        raise ValueError(f"gain_schedule has shape {gains.shape}, expected ({len(settings)}, {n_steps})")
    out = np.zeros((len(settings), 5))
    currents = np.zeros((len(settings), n_steps) if keep_currents else (0, 0))
    inv_xs = 1.0 / sign_smoothing_m if sign_smoothing_m > 0 else 1e12   # as qc.Damper.mr
    _closed_loop_kernel(road_half, float(dt), n_skip, *qc._car_args(car), np.ascontiguousarray(settings.law),
                        np.ascontiguousarray(gains), float(mix), float(current_bounds_a[0]),
                        float(current_bounds_a[1]), *actuator.kernel_args(dt), 1.0 if stiffness else 0.0, inv_xs,
                        bool(include_f0), out, currents)
    kept = n_steps - n_skip
    res = {"rms": np.sqrt(out[:, :3] / kept), "mean_current_a": out[:, 3] / kept, "tyre_tension_share": out[:, 4] / kept}
    if keep_currents:
        res["currents_a"] = currents
    return res
