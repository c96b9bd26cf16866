"""Vertical track irregularity r(x), positive downward (a dip): random PSD profile and local dip."""

from __future__ import annotations

import numpy as np

from .scenario import Scenario

# German track spectra, vertical: S(W) = A W_c^2 / ((W^2 + W_r^2)(W^2 + W_c^2)) [m^2/(rad/m)], one-sided
GERMAN_PSD = {
    "german_low": {"A": 4.032e-7, "Wc": 0.8246, "Wr": 0.0206},
    "german_high": {"A": 1.080e-6, "Wc": 0.8246, "Wr": 0.0206},
}
N_HARMONICS = 1500


def german_psd(omega: np.ndarray, name: str) -> np.ndarray:
    """One-sided vertical irregularity PSD of the named German spectrum."""
    p = GERMAN_PSD[name]
    return p["A"] * p["Wc"] ** 2 / ((omega**2 + p["Wr"] ** 2) * (omega**2 + p["Wc"] ** 2))


def random_profile(x: np.ndarray, name: str, seed: int, lam_min: float, lam_max: float) -> np.ndarray:
    """Sum of harmonics with seeded random phases whose variance matches the PSD band."""
    omega = np.linspace(2 * np.pi / lam_max, 2 * np.pi / lam_min, N_HARMONICS)
    d_omega = omega[1] - omega[0]
    amp = np.sqrt(2.0 * german_psd(omega, name) * d_omega)
    phase = np.random.default_rng(seed).uniform(0.0, 2 * np.pi, N_HARMONICS)
    return (amp[None, :] * np.cos(np.outer(x, omega) + phase[None, :])).sum(axis=1)


def cosine_dip(x: np.ndarray, start: float, length: float, depth: float) -> np.ndarray:
    """A smooth local dip of the given depth over [start, start + length]."""
    inside = (x >= start) & (x <= start + length)
    return np.where(inside, 0.5 * depth * (1.0 - np.cos(2 * np.pi * (x - start) / length)), 0.0)


def build_profile(sc: Scenario, x_start: float, x_end: float, bridge_start: float) -> tuple[np.ndarray, np.ndarray]:
    """Irregularity sampled on a grid fine enough for linear interpolation."""
    if not sc["irregularity.random"] and sc["irregularity.dip_depth_m"] == 0.0:
        return np.array([x_start, x_end]), np.zeros(2)
    step = min(sc["irregularity.wavelength_min_m"], sc["irregularity.dip_length_m"]) / 40.0
    x = np.arange(x_start, x_end + step, step)
    r = np.zeros_like(x)
    if sc["irregularity.random"]:
        r += random_profile(x, sc["irregularity.psd"], sc["irregularity.seed"],
                            sc["irregularity.wavelength_min_m"], sc["irregularity.wavelength_max_m"])
    if sc["irregularity.dip_depth_m"] > 0.0:
        r += cosine_dip(x, bridge_start + sc["irregularity.dip_position_m"], sc["irregularity.dip_length_m"],
                        sc["irregularity.dip_depth_m"])
    return x, r
