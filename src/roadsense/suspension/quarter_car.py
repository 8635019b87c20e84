"""Quarter car with an MR damper, eq. (2.1), integrated with fixed-step RK4, batched over many
damper settings at once (the GA evaluates a whole population per call).

    m_b xb'' + f_d + k_s (xb - xw) = 0
    m_w xw'' - f_d - k_s (xb - xw) + k_t (xw - xr) = 0

Gravity is balanced once, by the spring and tyre preloads at x = xb - xw = 0 (the damper's centre, where
eq. 2.2 measures x) and xw = road: positions are in that one fixed frame, whatever the current. The
suspension force is
    ks x + c v + k x + alpha tanh(beta v + delta sgn(x)) + f0,     v = xb' - xw',
with eq. 2.2's terms all explicit; a passive damper is the same law with k = alpha = f0 = 0. Without the
preload f0 (mr_damper.include_f0: false, the default) the car rests at x = 0 at every current. With it the
rest state is the deflection x_eq where spring, k x, the relay and f0 balance (static_deflection): a
current switch changes the force, never the position, and the car then moves smoothly to the new
current's rest state. Each run starts at rest at its first setting's x_eq, and deflections and body
displacement are reported from that start, so a constant current's results do not depend on the frame.

The tyre is linear, or unilateral (Car.lift_off): its force never pulls the wheel down, i.e. the deviation
kt (xw - road) is capped at the static load (mb + mw) g. Either way the kernels count the steps where the
linear tyre would be in tension (the wheel would leave the road).

Speed: the kernel is compiled with numba; the inner loop runs over individuals with straight-line
code (tanh is a rational approximation, no branches) so LLVM vectorises it, and blocks of
individuals run on separate threads. See benchmarks/ga_speed.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from . import mr_damper

BLOCK = 32  # individuals per thread block: wide enough for SIMD, small enough to split 200 over cores
GRAVITY = 9.81


@dataclass(frozen=True)
class Car:
    body_mass_kg: float
    wheel_mass_kg: float
    spring_n_per_m: float
    tyre_n_per_m: float
    lift_off: bool = False   # unilateral tyre: the wheel may leave the road

    @property
    def static_tyre_load_n(self) -> float:
        return (self.body_mass_kg + self.wheel_mass_kg) * GRAVITY


@dataclass(frozen=True)
class Damper:
    """Per-individual damper law coefficients (arrays of equal length)."""

    c: np.ndarray
    k: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    delta: np.ndarray
    inv_xs: np.ndarray  # 1 / sign_smoothing_m
    f0: np.ndarray      # eq. 2.2's preload (0 without it)
    x_eq: np.ndarray    # rest deflection with the preload (0 without it): where a run at this setting starts

    FIELDS = ("c", "k", "alpha", "beta", "delta", "inv_xs", "f0", "x_eq")

    @staticmethod
    def mr(currents_a, sign_smoothing_m: float = 0.0, stiffness: bool = True,
           f0_spring_n_per_m: float | None = None) -> "Damper":
        """MR damper at each current. sign_smoothing_m > 0 replaces sgn(x) by tanh(x / sign_smoothing_m);
        0 keeps the hard sign (numerically: tanh(x * 1e12)). stiffness=False drops eq. 2.2's k*x term.
        f0_spring_n_per_m: keep the preload f0, on a car with this suspension spring (None drops f0)."""
        i = np.atleast_1d(np.asarray(currents_a, dtype=float))
        p = mr_damper.coefficients(i)
        inv = np.full_like(p["c"], 1.0 / sign_smoothing_m if sign_smoothing_m > 0 else 1e12)
        k = p["k"] if stiffness else np.zeros_like(p["k"])
        f0, x_eq = np.zeros_like(i), np.zeros_like(i)
        if f0_spring_n_per_m is not None:
            f0 = p["f0"]
            for j, cur in enumerate(i):
                x_eq[j] = static_deflection(cur, float(f0_spring_n_per_m), 1.0 if stiffness else 0.0, inv[j])
        return Damper(p["c"], k, p["alpha"], p["beta"], p["delta"], inv, f0, x_eq)

    @staticmethod
    def passive(c_n_s_per_m: float, n: int = 1) -> "Damper":
        z = np.zeros(n)
        return Damper(np.full(n, float(c_n_s_per_m)), z, z, z, z, z, z, z)

    @staticmethod
    def concat(parts: list["Damper"]) -> "Damper":
        return Damper(*(np.concatenate([getattr(d, f) for d in parts]) for f in Damper.FIELDS))

    def __len__(self) -> int:
        return len(self.c)


@nb.njit(inline="always", fastmath=True)
def _tanh(u):
    # Rational minimax approximation (Eigen's ptanh coefficients), |error| < 3e-7 on the real line (tested).
    # np.tanh is a libm call that blocks vectorisation; this keeps the loop branch-free.
    u = min(max(u, -7.90531110763549805), 7.90531110763549805)
    u2 = u * u
    p = u2 * -2.76076847742355e-16 + 2.00018790482477e-13
    p = u2 * p + -8.60467152213735e-11
    p = u2 * p + 5.12229709037114e-08
    p = u2 * p + 1.48572235717979e-05
    p = u2 * p + 6.37261928875436e-04
    p = u2 * p + 4.89352455891786e-03
    q = u2 * 1.19825839466702e-06 + 1.18534705686654e-04
    q = u2 * q + 2.26843463243900e-03
    q = u2 * q + 4.89352518554385e-03
    return u * p / q


@nb.njit(fastmath=True)
def static_deflection(i, ks, stiffness, inv_xs):
    """Rest deflection with the preload: the root of (ks + k) x + alpha tanh(delta sgn(x)) + f0 = 0 (increasing
    in x, so bisection)."""
    c, k, a, beta, delta = mr_damper.coefficients_scalar(i)
    f0 = -18.0 * i - 257.0
    k = k * stiffness
    lo, hi = -1.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if (ks + k) * mid + a * _tanh(delta * _tanh(mid * inv_xs)) + f0 > 0.0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


@nb.njit(inline="always", fastmath=True)
def _accels(xb, vb, xw, vw, r, mb, mw, ks, kt, cap, c, k, a, beta, delta, inv_xs, f0):
    x = xb - xw
    v = vb - vw
    sgn = _tanh(x * inv_xs)  # sgn(x), smoothed over |x| ~ 1/inv_xs (see Damper.sign_smoothing_m)
    f = c * v + k * x + a * _tanh(beta * v + delta * sgn) + f0 + ks * x
    return -f / mb, (f - min(kt * (xw - r), cap)) / mw


@nb.njit(inline="always", fastmath=True)
def _rk4(xb, vb, xw, vw, r0, rh, r1, h, mb, mw, ks, kt, cap, c, k, a, beta, delta, inv_xs, f0):
    """One RK4 step; returns the new state and the body acceleration at the old state."""
    a1b, a1w = _accels(xb, vb, xw, vw, r0, mb, mw, ks, kt, cap, c, k, a, beta, delta, inv_xs, f0)
    h2 = 0.5 * h
    a2b, a2w = _accels(xb + h2 * vb, vb + h2 * a1b, xw + h2 * vw, vw + h2 * a1w, rh,
                       mb, mw, ks, kt, cap, c, k, a, beta, delta, inv_xs, f0)
    v2b, v2w = vb + h2 * a1b, vw + h2 * a1w
    a3b, a3w = _accels(xb + h2 * v2b, vb + h2 * a2b, xw + h2 * v2w, vw + h2 * a2w, rh,
                       mb, mw, ks, kt, cap, c, k, a, beta, delta, inv_xs, f0)
    v3b, v3w = vb + h2 * a2b, vw + h2 * a2w
    a4b, a4w = _accels(xb + h * v3b, vb + h * a3b, xw + h * v3w, vw + h * a3w, r1,
                       mb, mw, ks, kt, cap, c, k, a, beta, delta, inv_xs, f0)
    v4b, v4w = vb + h * a3b, vw + h * a3w
    h6 = h / 6.0
    nxb = xb + h6 * (vb + 2.0 * v2b + 2.0 * v3b + v4b)
    nvb = vb + h6 * (a1b + 2.0 * a2b + 2.0 * a3b + a4b)
    nxw = xw + h6 * (vw + 2.0 * v2w + 2.0 * v3w + v4w)
    nvw = vw + h6 * (a1w + 2.0 * a2w + 2.0 * a3w + a4w)
    return nxb, nvb, nxw, nvw, a1b


@nb.njit(parallel=True, fastmath=True, cache=True)
def _rms_kernel(road, h, n_skip, mb, mw, ks, kt, cap, c, k, a, beta, delta, inv_xs, f0, x_eq, out):
    """road: elevation at t = 0, h/2, h, ... (2N+1 samples). out[j] = sums over steps n >= n_skip of the
    squares of (body accel, suspension deflection from the start, tyre deflection) and the count of steps
    with the linear tyre in tension (kt (xw - road) above the static load)."""
    n_ind = c.shape[0]
    n_steps = (road.shape[0] - 1) // 2
    lift = (mb + mw) * GRAVITY / kt   # static tyre deflection: above it the linear tyre pulls
    n_blocks = (n_ind + BLOCK - 1) // BLOCK
    for blk in nb.prange(n_blocks):
        lo = blk * BLOCK
        hi = min(lo + BLOCK, n_ind)
        m = hi - lo
        # An explicit loop: the array expression road[0] + x_eq[lo:hi] here (a parfor nested in the prange)
        # kept LLVM from vectorising the step loop below, 3x slower (benchmarks/ga_speed.py).
        xb = np.full(m, road[0])
        for j in range(m):
            xb[j] += x_eq[lo + j]
        xw = np.full(m, road[0])
        vb = np.zeros(m)
        vw = np.zeros(m)
        s = np.zeros((4, m))
        for n in range(n_steps):
            r0 = road[2 * n]
            rh = road[2 * n + 1]
            r1 = road[2 * n + 2]
            w = 1.0 if n >= n_skip else 0.0
            for j in range(m):
                g = lo + j
                x0b, x0w = xb[j], xw[j]
                xb[j], vb[j], xw[j], vw[j], ab = _rk4(x0b, vb[j], x0w, vw[j], r0, rh, r1, h, mb, mw, ks, kt, cap,
                                                      c[g], k[g], a[g], beta[g], delta[g], inv_xs[g], f0[g])
                xd = x0b - x0w - x_eq[g]
                s[0, j] += w * ab * ab
                s[1, j] += w * xd * xd
                s[2, j] += w * (x0w - r0) * (x0w - r0)
                s[3, j] += w * (1.0 if x0w - r0 > lift else 0.0)
        for j in range(m):
            for q in range(4):
                out[lo + j, q] = s[q, j]


@nb.njit(fastmath=True, cache=True)
def _trace_kernel(road, h, mb, mw, ks, kt, cap, c, k, a, beta, delta, inv_xs, f0, x_eq, out):
    """One car's time series: out[n] = (xb, vb, xw, vw, body accel) at t = n*h, positions in the fixed frame.
    The damper coefficients are per step (arrays of length N, held over each step): a fixed current is a
    constant schedule, the closed loop of control/route.py a switching one. Starts at rest at x_eq[0]."""
    n_steps = (road.shape[0] - 1) // 2
    xb, vb, xw, vw = road[0] + x_eq[0], 0.0, road[0], 0.0
    for n in range(n_steps):
        out[n, 0], out[n, 1], out[n, 2], out[n, 3] = xb, vb, xw, vw
        xb, vb, xw, vw, ab = _rk4(xb, vb, xw, vw, road[2 * n], road[2 * n + 1], road[2 * n + 2], h,
                                  mb, mw, ks, kt, cap, c[n], k[n], a[n], beta[n], delta[n], inv_xs[n], f0[n])
        out[n, 4] = ab


def _car_args(car: Car):
    """(mb, mw, ks, kt, cap): cap is the largest tyre-force deviation, the static load for a unilateral tyre."""
    return (float(car.body_mass_kg), float(car.wheel_mass_kg), float(car.spring_n_per_m), float(car.tyre_n_per_m),
            car.static_tyre_load_n if car.lift_off else 1e300)


def _damper_args(d: Damper):
    return tuple(np.ascontiguousarray(getattr(d, f), dtype=np.float64) for f in Damper.FIELDS)


def steps(road_half: np.ndarray, dt: float, skip_s: float) -> tuple[np.ndarray, int, int]:
    """The road as the kernels take it, its step count and the steps skipped (an error if nothing is left)."""
    road_half = np.ascontiguousarray(road_half, dtype=np.float64)
    n_steps = (len(road_half) - 1) // 2
    n_skip = int(round(skip_s / dt))
    if n_steps - n_skip < 1:
        raise ValueError(f"road of {n_steps} steps is not longer than the {skip_s} s skipped")
    return road_half, n_steps, n_skip


def ride(road_half: np.ndarray, dt: float, car: Car, damper: Damper, skip_s: float = 0.0) -> dict[str, np.ndarray]:
    """Per individual: "rms" (body accel [m/s^2], suspension deflection [m], tyre deflection [m]), shape (P, 3),
    and "tyre_tension_share", the share of steps in which the linear tyre would pull the wheel down (P,).

    road_half holds the road elevation at t = 0, dt/2, dt, ... (odd length, 2N+1 for N steps).
    The first skip_s seconds (start-up transient) are excluded.
    """
    road_half, n_steps, n_skip = steps(road_half, dt, skip_s)
    out = np.zeros((len(damper), 4))
    _rms_kernel(road_half, float(dt), n_skip, *_car_args(car), *_damper_args(damper), out)
    kept = n_steps - n_skip
    return {"rms": np.sqrt(out[:, :3] / kept), "tyre_tension_share": out[:, 3] / kept}


def rms(road_half: np.ndarray, dt: float, car: Car, damper: Damper, skip_s: float = 0.0) -> np.ndarray:
    """ride()'s RMS alone, shape (P, 3)."""
    return ride(road_half, dt, car, damper, skip_s)["rms"]


def trace(road_half: np.ndarray, dt: float, car: Car, damper: Damper) -> dict[str, np.ndarray]:
    """Time series for one car: time, body accel, suspension and tyre deflection, ...

    damper holds one setting (used at every step) or one per step (a current schedule, N settings
    for the N steps of road_half)."""
    road_half = np.ascontiguousarray(road_half, dtype=np.float64)
    n_steps = (len(road_half) - 1) // 2
    if len(damper) not in (1, n_steps):
        raise ValueError(f"trace() takes 1 damper setting or one per step ({n_steps}), not {len(damper)}")
    coeffs = tuple(np.ascontiguousarray(np.broadcast_to(x, n_steps)) for x in _damper_args(damper))
    out = np.empty((n_steps, 5))
    _trace_kernel(road_half, float(dt), *_car_args(car), *coeffs, out)
    road = road_half[0:-1:2]
    start = coeffs[-1][0]   # the first setting's rest deflection: deflections are reported from the start
    return {
        "time_s": np.arange(n_steps) * dt,
        "road_m": road,
        "body_accel_m_s2": out[:, 4],
        "suspension_deflection_m": out[:, 0] - out[:, 2] - start,
        "tyre_deflection_m": out[:, 2] - road,
        "body_displacement_m": out[:, 0] - start,
        "wheel_displacement_m": out[:, 2],
    }
