"""Ride metrics: eq. (4.1) objective, the deflection constraint, PSDs, and the linear passive car's
frequency response (the reference the integrator is validated against)."""

from __future__ import annotations

import numpy as np

from ..welch import welch
from . import quarter_car as qc

METRICS = ("body_accel", "suspension_deflection", "tyre_deflection")


def car_from(cfg) -> qc.Car:
    c = cfg.car
    return qc.Car(c.body_mass_kg, c.wheel_mass_kg, c.spring_n_per_m, c.tyre_n_per_m)


def mr_damper_from(cfg, currents, stiffness: bool | None = None, spring_n_per_m: float | None = None) -> qc.Damper:
    """The MR damper as params.yaml configures it, at each current; a study may set eq. 2.2's k x term and the
    car's spring (which places the rest state when the preload is kept) other than params.yaml's."""
    m = cfg.mr_damper
    stiffness = m.stiffness_term if stiffness is None else stiffness
    spring = cfg.car.spring_n_per_m if spring_n_per_m is None else spring_n_per_m
    return qc.Damper.mr(currents, m.sign_smoothing_m, stiffness, spring if m.include_f0 else None)


class Objective:
    """eq. 4.1, w1 BA_semi/BA_pas + w2 DTD_semi/DTD_pas, plus a penalty when
    sigmas * RMS suspension deflection exceeds the travel limit. Batched over currents."""

    def __init__(self, road_half, cfg, weights, car: qc.Car | None = None):
        self.road_half, self.dt, self.skip = road_half, cfg.simulation.dt_s, cfg.simulation.settle_s
        self.car = car or car_from(cfg)
        self.w1, self.w2 = weights
        self.cfg = cfg
        self.passive = qc.rms(road_half, self.dt, self.car, qc.Damper.passive(cfg.car.passive_damping_n_s_per_m),
                              self.skip)[0]

    def rms(self, currents) -> np.ndarray:
        return qc.rms(self.road_half, self.dt, self.car, mr_damper_from(self.cfg, currents), self.skip)

    def terms(self, currents) -> dict[str, np.ndarray]:
        return self.score(self.rms(currents))

    def score(self, r: np.ndarray) -> dict[str, np.ndarray]:
        """The objective and its terms from RMS (body accel, suspension deflection, tyre deflection), shape (P, 3)."""
        return score(r, self.passive, (self.w1, self.w2), self.cfg.ga)

    def __call__(self, currents) -> np.ndarray:
        return self.terms(currents)["objective"]


def score(r: np.ndarray, passive: np.ndarray, weights, ga, travel_limit_m: float | None = None) -> dict[str, np.ndarray]:
    """eq. 4.1 against `passive` (RMS of the reference car) plus the travel penalty, per row of r (P, 3); the
    travel limit is ga's unless given."""
    ratio = r / passive
    limit = ga.travel_limit_m if travel_limit_m is None else travel_limit_m
    over = np.maximum(0.0, ga.deflection_sigmas * r[:, 1] / limit - 1.0)
    base = weights[0] * ratio[:, 0] + weights[1] * ratio[:, 2]
    return {"objective": base + ga.penalty * over, "eq41": base, "constraint_excess": over,
            "ratio_body_accel": ratio[:, 0], "ratio_suspension_deflection": ratio[:, 1],
            "ratio_tyre_deflection": ratio[:, 2], "rms": r}


def band_ratio(freq_hz, semi, passive, band: tuple[float, float]) -> float:
    """Mean semi-active PSD over mean passive PSD in a frequency band (the Fig. 12 claims)."""
    m = (np.asarray(freq_hz) >= band[0]) & (np.asarray(freq_hz) <= band[1])
    return float(np.mean(np.asarray(semi)[m]) / np.mean(np.asarray(passive)[m]))


def psd(x: np.ndarray, dt: float, segment_s: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch PSD (Hz, unit^2/Hz)."""
    return welch(x, fs=1.0 / dt, nperseg=int(round(segment_s / dt)))


def passive_response(freq_hz, car: qc.Car, c_passive: float) -> dict[str, np.ndarray]:
    """Complex transfer functions from road displacement to body accel, suspension and tyre deflection."""
    w = 2 * np.pi * np.asarray(freq_hz, dtype=float)
    mb, mw, ks, kt, c = car.body_mass_kg, car.wheel_mass_kg, car.spring_n_per_m, car.tyre_n_per_m, c_passive
    s = 1j * w
    # [mb s^2 + c s + ks, -(c s + ks); -(c s + ks), mw s^2 + c s + ks + kt] [Xb; Xw] = [0; kt] Xr
    a11, a12, a22 = mb * s**2 + c * s + ks, -(c * s + ks), mw * s**2 + c * s + ks + kt
    det = a11 * a22 - a12 * a12
    xb, xw = -a12 * kt / det, a11 * kt / det
    return {"body_accel": s**2 * xb, "suspension_deflection": xb - xw, "tyre_deflection": xw - 1.0}
