"""A road for a stage: synthesised or measured, and its time signal at a given speed."""

from __future__ import annotations

import numpy as np

from . import crg, iso8608, measured


def spacing_m(speed_m_s: float, dt_s: float) -> float:
    """Profile spacing that puts one sample on every RK4 half step at this speed."""
    return speed_m_s * dt_s / 2.0


def synthesise(cfg, name: str, seed: int, dx: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Distance and elevation of one ISO 8608 realisation of road `name`'s class at its length (synthesis seed
    `seed`; spacing dx, default: one sample per RK4 half step at the road's speed)."""
    road, iso = cfg.road(name), cfg.iso8608
    dx = spacing_m(road.speed_m_s, cfg.simulation.dt_s) if dx is None else dx
    return iso8608.synthesize(road.length_m, dx, iso.gd_n0_m3[road.iso_class], iso.band_cycles_per_m, seed,
                              iso.n0_cycles_per_m, iso.waviness)


def measured_profile(cfg, name: str) -> tuple[np.ndarray, np.ndarray, float]:
    """Distance and elevation of measured road `name` (source csv or crg), checked and detrended, and the grade
    removed (measured.prepared)."""
    road = cfg.road(name)
    if road.source == "csv":
        dist, elev = measured.read_profile(road.csv)
    else:
        dist, elev = crg.read_profile(road.crg, road.crg_lateral_m, f"roads.{name}.crg")
    return (dist, *measured.prepared(dist, elev, road.measured_file, cfg.iso8608.band_cycles_per_m))


def fitted_gd_n0(cfg, elevation: np.ndarray, dx: float) -> float:
    iso = cfg.iso8608
    return iso8608.fitted_gd_n0(elevation, dx, iso.band_cycles_per_m, iso.n0_cycles_per_m, iso.waviness)


def build(cfg, name: str) -> tuple[np.ndarray, np.ndarray, dict]:
    """Distance, elevation and metadata of road `name` (cfg: roadsense.config.Config)."""
    road = cfg.road(name)
    dx = spacing_m(road.speed_m_s, cfg.simulation.dt_s)
    iso = cfg.iso8608
    meta = {"road": name, "source": road.source, "iso_class": road.iso_class, "speed_m_s": road.speed_m_s,
            "length_m": road.length_m, "dx_m": dx}
    if road.measured_file:
        dist, elev, meta["grade_removed"] = measured_profile(cfg, name)
        if road.source == "crg":
            meta["crg_lateral_m"] = road.crg_lateral_m
        elevation = measured.resample(dist, elev, dx, road.length_m, road.measured_file, road.repeat)
        meta[road.source] = str(road.measured_file)
        meta["repeated"] = not measured.covers(dist, dx, road.length_m)
    else:
        _, elevation = synthesise(cfg, name, road.seed, dx)
        meta["gd_n0_target_m3"] = iso.gd_n0_m3[road.iso_class]
    distance = np.arange(len(elevation)) * dx
    meta["gd_n0_fitted_m3"] = fitted_gd_n0(cfg, elevation, dx)
    if road.measured_file:
        measured.check_roughness(meta["gd_n0_fitted_m3"], road.measured_file)
    meta["rms_elevation_m"] = float(np.sqrt(np.mean(elevation**2)))
    return distance, elevation, meta


def time_signal(distance: np.ndarray, elevation: np.ndarray, speed_m_s: float, dt_s: float) -> np.ndarray:
    """Road elevation under the wheel at t = 0, dt/2, dt, ... (2N+1 samples, N whole steps that fit)."""
    n_steps = int(np.floor((distance[-1] - distance[0]) / (speed_m_s * dt_s) + 1e-9))
    t_half = np.arange(2 * n_steps + 1) * (dt_s / 2.0)
    return np.interp(distance[0] + speed_m_s * t_half, distance, elevation)
