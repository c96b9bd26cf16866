"""Closed-form reference solutions used to verify the FE model (tests and the validation report)."""

from __future__ import annotations

import numpy as np


def moving_force_midspan(t: np.ndarray, v: float, force: float, length: float, ei: float, mass_per_length: float,
                         n_modes: int = 60) -> np.ndarray:
    """Undamped midspan deflection of a simply supported beam under a constant moving force
    (Frýba 1972, modal series), valid while the force is on the span (0 <= t <= L/v)."""
    w = np.zeros_like(np.asarray(t, dtype=float))
    for n in range(1, n_modes + 1):
        wn = (n * np.pi / length) ** 2 * np.sqrt(ei / mass_per_length)
        om = n * np.pi * v / length
        static = 2 * force * length**3 / (n**4 * np.pi**4 * ei)
        w += static / (1 - (om / wn) ** 2) * (np.sin(om * t) - om / wn * np.sin(wn * t)) * np.sin(n * np.pi / 2)
    return w
