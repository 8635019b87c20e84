"""What a car measures on a road: body and wheel acceleration, suspension deflection and speed, simulated on
the quarter car of eqs. 2.1/2.2 over fresh ISO 8608 realisations of each road's class (or, for a measured road,
over stretches of its profile), with the damper current the controller applies and the sensors' noise and bias.

A *drive* is one realisation of one road at one speed: `response.drive_s` seconds after the start-up transient
(simulation.settle_s), sampled at `response.sample_rate_hz`. Its current is piecewise constant: every
`response.current_switch_s` seconds a new one is drawn from the GA's per-road currents, as a semi-active car
following its (possibly wrong) recogniser applies them, so that a recogniser trained on these signals is not told
the road by the current. Realisation seeds are disjoint between the splits (train / val / test), and the test
split also drives at speeds never trained on (response.test_speeds_m_s). A measured road (source csv or crg) has
no fresh realisations: its profile is cut into one stretch per split (in proportion to the split's realisations,
train first), and each drive starts at a seeded offset inside its split's stretch (tiled as `repeat` tiles a short
section when the stretch is shorter than a drive), so that no test drive crosses road a training drive saw.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal as sps

from ..io import InputError
from ..roads import iso8608, measured, profile
from ..suspension import metrics
from ..suspension import quarter_car as qc

SIGNALS = ("body_accel", "wheel_accel", "deflection")   # the measured channels, in this order
SPLITS = ("train", "val", "test")


@dataclass(frozen=True)
class Drive:
    road: str
    split: str
    speed_m_s: float
    seed: int
    gd_n0_m3: float


def plan(cfg) -> list[Drive]:
    """Every drive of the study: per road, per split, per speed, `realisations[split]` realisations. Seeds are
    seed0 + a running index, so no two drives share a realisation; the roughness of each is its class's geometric
    mean (response.roughness: geomean) or drawn log-uniformly across the class (class: a factor 2 either side),
    stratified: the n drives of a road, split and speed draw one each from n equal parts of the class, so that
    every speed sees the class's whole range (an accuracy against speed compares like with like)."""
    r = cfg.response
    rng = np.random.default_rng(r.seed)
    out, k = [], r.seed0
    for split in SPLITS:
        speeds = r.speeds_m_s + (r.test_speeds_m_s if split == "test" else [])
        for name in r.roads or list(cfg.roads):
            gm = cfg.iso8608.gd_n0_m3[cfg.road(name).iso_class] if not cfg.road(name).measured_file else np.nan
            for speed in speeds:
                n = getattr(r.realisations, split)
                for i in rng.permutation(n):
                    gd = gm if r.roughness == "geomean" else gm * 2.0 ** (2.0 * (i + rng.uniform()) / n - 1.0)
                    out.append(Drive(name, split, float(speed), k, float(gd)))
                    k += 1
    return out


def current_schedule(n_steps: int, dt: float, switch_s: float, currents: np.ndarray, seed: int) -> np.ndarray:
    """Per step the damper current: a fresh draw from `currents` every switch_s seconds."""
    per = max(1, int(round(switch_s / dt)))
    draws = np.random.default_rng(seed).choice(currents, size=n_steps // per + 1)
    return np.repeat(draws, per)[:n_steps]


def decimate(x: np.ndarray, factor: int) -> np.ndarray:
    """Anti-aliased downsampling (an 8th-order Chebyshev low-pass run forwards and back, scipy's default)."""
    return x if factor == 1 else sps.decimate(x, factor, ftype="iir", zero_phase=True)


def stretches(cfg, name: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Measured road `name`'s profile cut into one stretch per split, in proportion to the split's realisations."""
    d, z, _ = profile.measured_profile(cfg, name)
    share = np.array([getattr(cfg.response.realisations, s) for s in SPLITS], dtype=float)
    edges = d[0] + (d[-1] - d[0]) * np.r_[0.0, np.cumsum(share) / share.sum()]
    return {s: (d[(d >= lo) & (d <= hi)], z[(d >= lo) & (d <= hi)]) for s, lo, hi in zip(SPLITS, edges[:-1], edges[1:])}


def measured_drive(stretch: tuple[np.ndarray, np.ndarray], length_m: float, dx_m: float, seed: int,
                   where: str) -> tuple[np.ndarray, np.ndarray]:
    """length_m of a measured stretch every dx_m from a seeded offset: distances along the profile and elevations
    (tiled when the stretch is shorter: distances from the stretch's start then run on past its end)."""
    d, z = stretch
    if len(d) < 2:
        raise InputError(f"{where}: its stretch of the profile has fewer than 2 points")
    room = d[-1] - d[0] - length_m
    if room >= 0:
        x = d[0] + np.random.default_rng([seed, 2]).uniform(0.0, room) + np.arange(int(round(length_m / dx_m))) * dx_m
        return x, np.interp(x, d, z)
    out = measured.resample(d, z, dx_m, length_m, where, repeat=True)
    return d[0] + np.arange(len(out)) * dx_m, out


def simulate(cfg, drive: Drive, currents: np.ndarray, stretch=None) -> dict[str, np.ndarray]:
    """One drive's sensor signals (SIGNALS, each at response.sample_rate_hz over drive_s) and its speed reading.
    stretch: for a measured road, its split's stretch of the profile (`stretches`)."""
    r, dt, iso = cfg.response, cfg.simulation.dt_s, cfg.iso8608
    length, dx = drive_length_m(cfg, drive.speed_m_s), profile.spacing_m(drive.speed_m_s, dt)
    if stretch is not None:
        d, z = measured_drive(stretch, length, dx, drive.seed, f"roads.{drive.road} ({drive.split} drives)")
    else:
        d, z = iso8608.synthesize(length, dx, drive.gd_n0_m3, iso.band_cycles_per_m,
                                  iso8608.realisation_seed(drive.seed, drive.road), iso.n0_cycles_per_m, iso.waviness)
    road_half = profile.time_signal(d, z, drive.speed_m_s, dt)
    schedule = current_schedule((len(road_half) - 1) // 2, dt, r.current_switch_s, currents, drive.seed)
    return sense(cfg, road_half, drive.speed_m_s, schedule, drive.seed, r.drive_s)


def sense(cfg, road_half: np.ndarray, speed_m_s, schedule: np.ndarray, seed: int,
          duration_s: float | None = None) -> dict[str, np.ndarray]:
    """The sensors on the car driven over road_half (profile.time_signal) with this current per step: SIGNALS at
    response.sample_rate_hz, with noise and a bias (seeded), from the end of simulation.settle_s for duration_s
    (default: to the end), and the speed reading (speed_m_s: one speed, or one per step, as on a route)."""
    r, dt = cfg.response, cfg.simulation.dt_s
    tr = qc.trace(road_half, dt, metrics.car_from(cfg), metrics.mr_damper_from(cfg, schedule))
    wheel_v = np.gradient(tr["wheel_displacement_m"], dt)
    raw = {"body_accel": tr["body_accel_m_s2"], "wheel_accel": np.gradient(wheel_v, dt),
           "deflection": tr["suspension_deflection_m"]}
    factor = int(round(1.0 / (dt * r.sample_rate_hz)))
    first = int(round(cfg.simulation.settle_s * r.sample_rate_hz))
    keep = slice(first, None if duration_s is None else first + int(round(duration_s * r.sample_rate_hz)))
    rng = np.random.default_rng([seed, 1])
    out = {}
    for name in SIGNALS:
        clean = decimate(raw[name], factor)[keep]
        noise, bias = getattr(r.noise, name), getattr(r.bias, name)
        out[name] = clean + rng.normal(0.0, noise, clean.size) + rng.normal(0.0, bias)
    speed = np.broadcast_to(np.asarray(speed_m_s, dtype=float), schedule.shape)[::factor][keep]
    out["speed"] = speed * (1.0 + rng.normal(0.0, r.speed_noise))
    return out


def drive_length_m(cfg, speed_m_s: float) -> float:
    """The road a drive covers: its settling and its recorded time at its speed, and a metre to spare."""
    return speed_m_s * (cfg.simulation.settle_s + cfg.response.drive_s) + 1.0


def repeated_stretches(cfg, drives: list[Drive], cut: dict) -> list[str]:
    """Per measured road and split whose drives cover more road than the split's stretch of the profile (each drive
    starts at a seeded offset inside it, tiled from its start where the stretch is shorter than the drive): a line
    saying that the drives cover the same road more than once, so their windows are not independent samples of the
    road and intervals over drives are narrower than the road's."""
    out = []
    for (road, split), group in _by_road_split(drives).items():
        if road not in cut:
            continue
        d = cut[road][split][0]
        span = float(d[-1] - d[0]) if len(d) > 1 else 0.0
        total = sum(drive_length_m(cfg, x.speed_m_s) for x in group)
        if total > span:
            times = f"{total / span:.1f} times over" if span > 0 else "over and over"
            out.append(f"roads.{road}: its {len(group)} {split} drives cover {total:.0f} m of road on a {span:.0f} m "
                       f"stretch of the profile, the same road {times}: their windows are not independent samples "
                       "of the road and intervals over them are narrower than the road's (a longer profile, or fewer "
                       "response.realisations, keeps them apart)")
    return out


def _by_road_split(drives: list[Drive]) -> dict[tuple[str, str], list[Drive]]:
    groups: dict[tuple[str, str], list[Drive]] = {}
    for x in drives:
        groups.setdefault((x.road, x.split), []).append(x)
    return groups


def simulate_all(cfg, currents: np.ndarray, progress=None) -> tuple[list[Drive], np.ndarray]:
    """Every planned drive: the drives and their signals, shape (drives, len(SIGNALS) + 1, samples) (the last
    channel is the speed reading)."""
    drives = plan(cfg)
    cut = {name: stretches(cfg, name) for name in dict.fromkeys(d.road for d in drives) if cfg.road(name).measured_file}
    for line in repeated_stretches(cfg, drives, cut):
        print(f"response_data: warning: {line}", flush=True)
    rows = []
    for drive in drives:
        s = simulate(cfg, drive, currents, cut[drive.road][drive.split] if drive.road in cut else None)
        rows.append(np.stack([s[n] for n in (*SIGNALS, "speed")]))
        if progress:
            progress()
    return drives, np.stack(rows).astype(np.float32)
