"""Rung 2: a constant force crossing a simply supported beam against Frýba's modal series (1972)."""

import numpy as np
import pytest
from conftest import bare_beam

from trainbridge_ros import api
from trainbridge_ros.model.closed_form import moving_force_midspan

EI = 200e9 * 7.25e-4
L = 6.57
M_PER_L = 1726.8
P = 100e3
F1 = np.pi / (2 * L**2) * np.sqrt(EI / M_PER_L)


def fryba_midspan(t: np.ndarray, v: float) -> np.ndarray:
    return moving_force_midspan(t, v, P, L, EI, M_PER_L)


def run_force(alpha: float, n_el: int = 10):
    v = alpha * 2 * F1 * L
    sc = bare_beam(**{"train.vehicle": "moving_force", "moving_force.force_n": P, "train.speed_kmh": v * 3.6,
                      "bridge.elements_per_span": n_el})
    return api.run(sc), v


# alpha = 1 is a removable singularity of the series (mode 1 forced exactly at resonance), so 0.9
@pytest.mark.parametrize("alpha", [0.1, 0.3, 0.5, 0.62, 0.9])
def test_midspan_history_within_1_percent_of_static_peak(alpha):
    res, v = run_force(alpha)
    mid = int(np.argmin(abs(res.deck_x - L / 2)))
    exact = fryba_midspan(res.t, v)
    static_peak = P * L**3 / (48 * EI)
    err = np.max(np.abs(res.deck_deflection[:, mid] - exact))
    assert err < 0.01 * static_peak, f"alpha={alpha}: max error {err / static_peak:.3%} of static peak"


def test_amplification_peaks_near_alpha_0p62():
    alphas = np.arange(0.40, 0.86, 0.04)
    static_peak = P * L**3 / (48 * EI)
    daf = []
    for a in alphas:
        res, _ = run_force(float(a))
        daf.append(res.deck_deflection.max() / static_peak)
    best = alphas[int(np.argmax(daf))]
    assert 0.55 <= best <= 0.70, f"peak at alpha={best:.2f}"
    assert max(daf) == pytest.approx(1.74, abs=0.03)  # Frýba: max dynamic coefficient about 1.74
