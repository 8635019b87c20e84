"""ISO 8608 road profiles: harmonic-superposition synthesis and the PSD check.

Gd(n) = Gd(n0) (n / n0)^-w  [m^3], n in cycles/m. The synthesised profile is a sum of cosines on
the grid n_k = k / L inside the band, amplitude sqrt(2 Gd(n_k) dn), random phase: it is exactly
periodic over its length L, so a response RMS over one period equals the frequency-domain
integral of |H|^2 Gd on the same grid (the passive-car validation test relies on this).
"""

from __future__ import annotations

import zlib

import numpy as np

from ..welch import welch


def realisation_seed(seed: int, road: str) -> int:
    """The synthesis seed of realisation `seed` of a named road: seeded by (seed, the road's name), so two roads
    of one study never share phases (same phases with the same length and spacing would make one road's
    profile a multiple of the other's)."""
    return int(np.random.SeedSequence([seed, zlib.crc32(road.encode())]).generate_state(1)[0])


def psd(n, gd_n0: float, n0: float = 0.1, waviness: float = 2.0) -> np.ndarray:
    """ISO 8608 displacement PSD Gd(n) [m^3] at spatial frequencies n [cycles/m]."""
    return gd_n0 * (np.asarray(n, dtype=float) / n0) ** (-waviness)


def synthesize(length_m: float, dx_m: float, gd_n0: float, band: tuple[float, float], seed: int,
               n0: float = 0.1, waviness: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """Distance [m] and elevation [m] samples every dx_m over [0, length_m)."""
    n_samples = int(round(length_m / dx_m))
    if n_samples < 4:
        raise ValueError(f"road length {length_m} m at {dx_m} m spacing gives fewer than 4 samples")
    dn = 1.0 / (n_samples * dx_m)
    k = np.arange(n_samples // 2 + 1)
    n = k * dn
    in_band = (n >= band[0]) & (n <= band[1])
    amp = np.zeros_like(n)
    amp[in_band] = np.sqrt(2.0 * psd(n[in_band], gd_n0, n0, waviness) * dn)
    phase = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi, n.size)
    # irfft(X)[m] = (1/N) sum X_k e^{2 pi i k m / N} (Hermitian): X_k = N/2 * amp_k e^{i phase_k}
    spectrum = 0.5 * n_samples * amp * np.exp(1j * phase)
    elevation = np.fft.irfft(spectrum, n=n_samples)
    return np.arange(n_samples) * dx_m, elevation


def welch_psd(elevation: np.ndarray, dx_m: float, segment_m: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided spatial PSD estimate (n [cycles/m], Gd [m^3])."""
    return welch(elevation, fs=1.0 / dx_m, nperseg=int(round(segment_m / dx_m)))


def fitted_gd_n0(elevation: np.ndarray, dx_m: float, band: tuple[float, float], n0: float = 0.1,
                 waviness: float = 2.0, segment_m: float | None = None) -> float:
    """Gd(n0) estimated from a profile: mean of Welch PSD x (n/n0)^w inside the band.

    The arithmetic mean: each Welch bin is an unbiased estimate of Gd(n), so their mean is unbiased; a mean of
    logs (geometric mean) is biased low by E[log chi2] (~4 % at these segment counts)."""
    seg = segment_m or len(elevation) * dx_m / 4
    n, g = welch_psd(elevation, dx_m, seg)
    sel = (n >= band[0]) & (n <= band[1]) & (g > 0)
    if sel.sum() < 3:
        raise ValueError("profile too short to estimate its PSD inside the band")
    return float(np.mean(g[sel] * (n[sel] / n0) ** waviness))
