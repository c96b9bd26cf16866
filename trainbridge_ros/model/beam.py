"""Euler–Bernoulli Hermite beam elements (paper Eq. 7) and their shape functions."""

from __future__ import annotations

import numpy as np


def element_mass(mass_per_length: float, length: float) -> np.ndarray:
    """Consistent mass matrix of one element, DOFs (w1, theta1, w2, theta2)."""
    ll = length
    return mass_per_length * ll / 420.0 * np.array([
        [156.0, 22 * ll, 54.0, -13 * ll],
        [22 * ll, 4 * ll**2, 13 * ll, -3 * ll**2],
        [54.0, 13 * ll, 156.0, -22 * ll],
        [-13 * ll, -3 * ll**2, -22 * ll, 4 * ll**2],
    ])


def element_stiffness(ei: float, length: float) -> np.ndarray:
    """Bending stiffness matrix of one element, DOFs (w1, theta1, w2, theta2)."""
    ll = length
    return ei / ll**3 * np.array([
        [12.0, 6 * ll, -12.0, 6 * ll],
        [6 * ll, 4 * ll**2, -6 * ll, 2 * ll**2],
        [-12.0, -6 * ll, 12.0, -6 * ll],
        [6 * ll, 2 * ll**2, -6 * ll, 4 * ll**2],
    ])


def hermite(xi: float, length: float) -> np.ndarray:
    """Cubic Hermite shape functions at local coordinate xi in [0, 1]."""
    return np.array([
        1 - 3 * xi**2 + 2 * xi**3,
        length * (xi - 2 * xi**2 + xi**3),
        3 * xi**2 - 2 * xi**3,
        length * (-(xi**2) + xi**3),
    ])


def hermite_curvature(xi: float, length: float) -> np.ndarray:
    """Second x-derivatives of the Hermite shape functions (element curvature)."""
    return np.array([
        (-6 + 12 * xi) / length**2,
        (-4 + 6 * xi) / length,
        (6 - 12 * xi) / length**2,
        (-2 + 6 * xi) / length,
    ])


def simply_supported_frequency(mode: int, length: float, ei: float, mass_per_length: float) -> float:
    """Closed-form natural frequency [Hz] of a simply supported beam (paper Eq. 8 for mode 1)."""
    return (mode * np.pi / length) ** 2 * np.sqrt(ei / mass_per_length) / (2 * np.pi)
