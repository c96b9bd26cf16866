"""Headline numbers of a run: impact factor (Eq. 10), dynamic factor, unloading rate, critical speed (Eq. 9)."""

from __future__ import annotations

import numpy as np

from .beam import simply_supported_frequency
from .scenario import Scenario
from .vehicle import loading_distances


def impact_factor(dynamic_max: float, static_max: float) -> float:
    """Eq. 10: (R_d - R_s) / R_s."""
    return (dynamic_max - static_max) / static_max


def wheel_window(wheel_x: np.ndarray, span_start: float, span_end: float, margin: float) -> np.ndarray:
    """Mask (n_t, n_wheels): the wheel is within `margin` of the bridge."""
    return (wheel_x >= span_start - margin) & (wheel_x <= span_end + margin)


def wheel_load_metrics(loads: np.ndarray, static: np.ndarray, window: np.ndarray) -> dict[str, float]:
    """Dynamic factor (Eq. 10 on wheel load) and unloading rate 1 - Pmin/Pstatic, worst wheel."""
    hi = np.where(window, loads, -np.inf).max(axis=0)
    lo = np.where(window, loads, np.inf).min(axis=0)
    seen = window.any(axis=0)
    df = np.where(seen, (hi - static) / static, np.nan)
    unload = np.where(seen, 1.0 - lo / static, np.nan)
    return {"dynamic_factor": float(np.nanmax(df)), "unloading_rate": float(np.nanmax(unload)),
            "max_wheel_load_n": float(hi[seen].max()), "min_wheel_load_n": float(lo[seen].min())}


def first_span_frequency(sc: Scenario) -> float:
    """Eq. 8 for the first span as a simply supported beam [Hz]."""
    return simply_supported_frequency(1, sc["bridge.span_lengths_m"][0],
                                      sc["bridge.youngs_modulus_pa"] * sc["bridge.second_moment_m4"],
                                      sc["bridge.mass_per_length_kg_per_m"])


def critical_speeds_kmh(sc: Scenario, f1: float) -> dict[str, float]:
    """Eq. 9, V = d f 3.6, for each candidate loading distance d of the train."""
    return {name: d * f1 * 3.6 for name, d in loading_distances(sc).items()}


def rissb_verdict(unloading: float, limit: float, warn_margin: float = 0.1) -> str:
    """OK below limit - margin, WARN within the margin, ERROR at or above the limit."""
    if unloading >= limit:
        return "ERROR"
    return "WARN" if unloading >= limit - warn_margin else "OK"
