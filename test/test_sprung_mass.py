"""Rung 3: a sprung mass on a wheel crossing the bare span against an independent integration.

The reference is written from scratch: the beam in its closed-form sine modes, the wheel and the
sprung mass as ODEs, linear contact spring, integrated by scipy's DOP853 at tight tolerance. It
shares nothing with the FE model, the Newmark scheme or the contact iteration.
"""

import numpy as np
from conftest import bare_beam
from scipy.integrate import solve_ivp

from trainbridge_ros import api

EI = 200e9 * 7.25e-4
L = 6.57
MB = 1726.8
MS, MW, KS, CS, KC = 20000.0, 1500.0, 3.0e6, 4.0e4, 2.0e9
G = 9.81
N_MODES = 12


def reference(v: float, t_eval: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = np.arange(1, N_MODES + 1)
    wn = (n * np.pi / L) ** 2 * np.sqrt(EI / MB)
    modal_mass = MB * L / 2

    def rhs(t, y):
        q, qd = y[:N_MODES], y[N_MODES:2 * N_MODES]
        zs, zw, zsd, zwd = y[2 * N_MODES:]
        x = v * t
        on = 0.0 <= x <= L
        phi = np.sin(n * np.pi * x / L) if on else np.zeros(N_MODES)
        w = phi @ q
        p = KC * (zw - w)
        fs = KS * (zs - zw) + CS * (zsd - zwd)
        qdd = (phi * p) / modal_mass - wn**2 * q
        return np.concatenate([qd, qdd, [zsd, zwd, (MS * G - fs) / MS, (MW * G + fs - p) / MW]])

    zw0 = (MS + MW) * G / KC
    y0 = np.zeros(2 * N_MODES + 4)
    y0[2 * N_MODES:2 * N_MODES + 2] = [zw0 + MS * G / KS, zw0]
    sol = solve_ivp(rhs, (0, t_eval[-1]), y0, method="DOP853", t_eval=t_eval, rtol=1e-10, atol=1e-13,
                    max_step=2e-5)
    q = sol.y[:N_MODES]
    mid = np.sin(n * np.pi / 2) @ q
    x = v * t_eval
    w_wheel = np.array([np.sin(n * np.pi * xi / L) @ q[:, k] for k, xi in enumerate(x)])
    return mid, KC * (sol.y[2 * N_MODES + 1] - w_wheel)


def test_sprung_mass_against_modal_reference():
    v = 40.0
    sc = bare_beam(**{"train.vehicle": "sprung_mass", "train.speed_kmh": v * 3.6,
                      "sprung_mass.mass_kg": MS, "sprung_mass.wheel_mass_kg": MW,
                      "sprung_mass.stiffness_n_per_m": KS, "sprung_mass.damping_ns_per_m": CS,
                      "contact.model": "linear", "contact.linear_stiffness_n_per_m": KC,
                      "contact.allow_tension": True, "contact.wheels_per_contact": 1,
                      "bridge.elements_per_span": 20, "solver.time_step_s": 5e-5})
    res = api.run(sc)
    mid = int(np.argmin(abs(res.deck_x - L / 2)))
    ref_mid, ref_p = reference(v, res.t)
    peak = np.abs(ref_mid).max()
    assert np.max(np.abs(res.deck_deflection[:, mid] - ref_mid)) < 0.01 * peak
    p_static = (MS + MW) * G
    assert np.max(np.abs(res.wheel_loads[:, 0] - ref_p)) < 0.02 * p_static
    # the sprung mass must make a difference against a constant force, or the test proves little
    assert np.ptp(res.wheel_loads[:, 0]) > 0.05 * p_static
