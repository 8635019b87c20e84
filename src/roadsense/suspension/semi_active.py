"""The field's semi-active controllers on the same MR damper, in closed loop with the quarter car.

Each controller sees only what a car can measure: body and wheel absolute velocities (integrated
accelerometers), the suspension deflection x and its rate v = vb - vw, and the body acceleration of the
previous step (an accelerometer reading). It commands a current in [i_lo, i_hi] (the RD-8041's 0-2 A),
which reaches the damper `delay_steps` steps later (pure delay, as in control/route.py's schedule).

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

With the preload f0 kept (include_f0), each step's current sets its own static equilibrium (quarter_car.py).
The continuous laws' force-to-current inversion still uses the f0-free law (an approximation only then).

"Nearest force" scans FORCE_GRID currents across [i_lo, i_hi] with the damper law at the measured (x, v):
the damper law is not monotone in the current everywhere (k falls, alpha peaks near 1.9 A), so no closed-form
inverse is assumed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from . import mr_damper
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
    best_i, best_e = i_lo, 1e300
    for n in range(FORCE_GRID):
        i = i_lo + (i_hi - i_lo) * n / (FORCE_GRID - 1)
        e = abs(_force(i, x, v, stiffness, inv_xs) - target)
        if e < best_e:
            best_i, best_e = i, e
    return best_i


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
def _closed_loop_kernel(road, h, n_skip, mb, mw, ks, kt, laws, gains, mix, i_lo, i_hi, delay, stiffness, inv_xs,
                        f0, out, currents):
    """out[j] = sums over steps n >= n_skip of (body accel^2, susp. deflection^2, tyre deflection^2, current);
    currents[j, n] = current applied at step n when currents has a row per setting (else it is (0, 0))."""
    n_set = laws.shape[0]
    n_steps = (road.shape[0] - 1) // 2
    keep_trace = currents.shape[1] == n_steps
    for j in nb.prange(n_set):
        xb, vb, xw, vw, ab = road[0], 0.0, road[0], 0.0, 0.0
        buf = np.empty(delay + 1)
        s0 = s1 = s2 = s3 = 0.0
        for n in range(n_steps):
            x, v = xb - xw, vb - vw
            cmd = command(laws[j], gains[j], mix, x, v, vb, vw, ab, i_lo, i_hi, stiffness, inv_xs)
            if n == 0:
                buf[:] = cmd          # the damper starts at the first command (no 0 A transient)
            buf[n % (delay + 1)] = cmd
            i = buf[(n + 1) % (delay + 1)] if delay > 0 else cmd   # the command of `delay` steps ago
            c, k, a, beta, delta = _coeffs(i, stiffness)
            x_eq, relay0 = qc.static_deflection(i, ks, stiffness, inv_xs) if f0 else (0.0, 0.0)
            r0, rh, r1 = road[2 * n], road[2 * n + 1], road[2 * n + 2]
            nxb, nvb, nxw, nvw, ab = qc._rk4(xb, vb, xw, vw, r0, rh, r1, h, mb, mw, ks, kt, c, k, a, beta, delta,
                                             inv_xs, x_eq, relay0)
            if n >= n_skip:
                s0 += ab * ab
                s1 += x * x
                s2 += (xw - r0) * (xw - r0)
                s3 += i
            if keep_trace:
                currents[j, n] = i
            xb, vb, xw, vw = nxb, nvb, nxw, nvw
        out[j, 0], out[j, 1], out[j, 2], out[j, 3] = s0, s1, s2, s3


def simulate(road_half: np.ndarray, dt: float, car: qc.Car, settings: Settings, *, mix: float = 0.5,
             current_bounds_a=(0.0, mr_damper.I_MAX_A), delay_s: float = 0.0, sign_smoothing_m: float = 0.0,
             stiffness: bool = True, include_f0: bool = False, skip_s: float = 0.0,
             keep_currents: bool = False) -> dict[str, np.ndarray]:
    """Closed-loop RMS (body accel, suspension deflection, tyre deflection) per setting, shape (P, 3), the mean
    current (P,), and with keep_currents the applied current per step (P, N)."""
    road_half, n_steps, n_skip = qc.steps(road_half, dt, skip_s)
    out = np.zeros((len(settings), 4))
    currents = np.zeros((len(settings), n_steps) if keep_currents else (0, 0))
    inv_xs = 1.0 / sign_smoothing_m if sign_smoothing_m > 0 else 1e12   # as qc.Damper.mr
    _closed_loop_kernel(road_half, float(dt), n_skip, *qc._car_args(car), np.ascontiguousarray(settings.law),
                        np.ascontiguousarray(settings.gain), float(mix), float(current_bounds_a[0]),
                        float(current_bounds_a[1]), int(round(delay_s / dt)), 1.0 if stiffness else 0.0, inv_xs,
                        bool(include_f0), out, currents)
    kept = n_steps - n_skip
    res = {"rms": np.sqrt(out[:, :3] / kept), "mean_current_a": out[:, 3] / kept}
    if keep_currents:
        res["currents_a"] = currents
    return res
