"""MR damper: the Kwok et al. (2006) hysteretic model, eq. (2.2), with the current-dependent
coefficients identified in section 2.2 of the paper (RD-8041-1, 0-2 A).

    f_d = c*xdot + k*x + alpha*z + f0,    z = tanh(beta*xdot + delta*sgn(x))

f0 (gas preload) is a constant force for a constant current, balanced by the static equilibrium the car
settles to. Dropping it (mr_damper.include_f0: false) is exact only if that equilibrium is at the sgn(x)
switch, i.e. x is measured from the loaded ride height; kept, the equilibrium moves off the switch
(quarter_car.static_deflection).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numba as nb
import numpy as np

if TYPE_CHECKING:   # pandas is imported where the loops are built: the simulation stages never load it
    import pandas

I_MAX_A = 2.0  # the RD-8041-1 accepts at most 2 A


@nb.njit(inline="always")
def coefficients_scalar(i):
    """(c, k, alpha, beta, delta) at one current: the identified law, written once for numpy and numba."""
    return 1929.0 * i + 1232.0, -1700.0 * i + 5100.0, -244.0 * i * i + 918.0 * i + 32.0, 100.0, 0.3 * i + 0.58


def coefficients(current_a) -> dict[str, np.ndarray]:
    """c [N s/m], k [N/m], alpha [N], beta [s/m], delta [-], f0 [N] at current(s) i [A]."""
    i = np.asarray(current_a, dtype=float)
    c, k, alpha, beta, delta = coefficients_scalar.py_func(i)
    return {"c": c, "k": k, "alpha": alpha, "beta": np.full_like(i, beta), "delta": delta, "f0": -18.0 * i - 257.0}


def sign(x, smoothing_m: float = 0.0):
    """sgn(x) of eq. 2.2, or tanh(x / smoothing_m) when smoothing_m > 0.

    With the hard sign the delta*sgn(x) term is a relay that chatters at the integrator's step
    whenever the deflection hovers near zero (smooth roads, high current), inflating RMS body
    acceleration by ~30 % at 2 A on class A and not converging with the step. A 10 um smoothing
    converges to the sliding (Filippov) solution and changes nothing visible at test-rig amplitudes.
    """
    return np.tanh(np.asarray(x) / smoothing_m) if smoothing_m > 0 else np.sign(x)


def force(x, xdot, current_a, include_f0: bool = True, sign_smoothing_m: float = 0.0) -> np.ndarray:
    """Damper force [N] for relative displacement x [m] and velocity xdot [m/s] (broadcasting)."""
    p = coefficients(current_a)
    z = np.tanh(p["beta"] * xdot + p["delta"] * sign(x, sign_smoothing_m))
    f = p["c"] * xdot + p["k"] * x + p["alpha"] * z
    return f + p["f0"] if include_f0 else f


def sinusoid_loops(currents, frequencies_hz, amplitude_m: float, sign_smoothing_m: float = 0.0,
                   n_points: int = 400) -> pandas.DataFrame:
    """Test-rig loops of Fig. 3: x = A sin(2 pi f t) over one period, for every current and frequency."""
    import pandas as pd

    rows = []
    for f_hz in frequencies_hz:
        t = np.linspace(0.0, 1.0 / f_hz, n_points)
        w = 2 * np.pi * f_hz
        x, v = amplitude_m * np.sin(w * t), amplitude_m * w * np.cos(w * t)
        for i in currents:
            rows.append(pd.DataFrame({"current_a": i, "frequency_hz": f_hz, "time_s": t,
                                      "displacement_m": x, "velocity_m_s": v,
                                      "force_n": force(x, v, i, sign_smoothing_m=sign_smoothing_m)}))
    return pd.concat(rows, ignore_index=True)
