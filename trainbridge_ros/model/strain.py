"""Virtual strain gauges on the deck: eps = -z d2w/dx2 (paper Eq. 11) from the deflection field.

w is positive downward and z is measured downward from the neutral axis, so a gauge below the
axis reads tension (positive) under sagging. The curvature comes either from the paper's centred
five-point stencil on deflections interpolated at x +- h, x +- 2h, or from the Hermite element
curvature at the gauge. Optional seeded Gaussian noise and a causal Butterworth low-pass (the paper's
measurement was low-passed at 20 Hz) make the output look like a data-acquisition channel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal as sig

from .beam import hermite, hermite_curvature
from .errors import ConfigError


@dataclass(frozen=True)
class GaugeLayout:
    """Gauge names, positions along the deck [m from the first span start] and z [m]."""

    names: tuple[str, ...]
    x: np.ndarray
    z: np.ndarray


def _element(deck_x: np.ndarray, x: float) -> tuple[int, float, float]:
    e = int(np.clip(np.searchsorted(deck_x, x) - 1, 0, len(deck_x) - 2))
    length = deck_x[e + 1] - deck_x[e]
    return e, (x - deck_x[e]) / length, length


def deflection_at(deck_x: np.ndarray, w: np.ndarray, slope: np.ndarray, x: float) -> float:
    """Hermite interpolation of the deck deflection at x."""
    e, xi, length = _element(deck_x, x)
    return float(hermite(xi, length) @ np.array([w[e], slope[e], w[e + 1], slope[e + 1]]))


FIVE_POINT = (-1.0, 16.0, -30.0, 16.0, -1.0)  # weights of f(x + k h), k = -2..2, times 1 / (12 h^2)


class StrainGauges:
    """Strain of every gauge from one deflection field (nodal w and slope of the deck).

    Both curvature methods are linear in the nodal values, so they are built once as one matrix: a gauge
    reading is then a small matrix product, cheap enough for every coupling step of a live graph.
    """

    def __init__(self, layout: GaugeLayout, deck_x: np.ndarray, method: str, stencil_step: float) -> None:
        span = (float(deck_x[0]), float(deck_x[-1]))
        for name, x in zip(layout.names, layout.x, strict=True):
            x_abs = span[0] + x
            reach = 2 * stencil_step if method == "five_point" else 0.0
            if not span[0] + reach <= x_abs <= span[1] - reach:
                raise ConfigError("gauges.positions_m", float(x), f"gauge {name} (and its stencil +-{reach:g} m) "
                                  f"inside the deck 0..{span[1] - span[0]:g} m")
        if method not in ("five_point", "element"):
            raise ConfigError("gauges.method", method, "five_point or element")
        self.layout, self.deck_x, self.method, self.h = layout, deck_x, method, stencil_step
        self.curvature_operator = self._operator()

    def _operator(self) -> np.ndarray:
        """(n_gauges, 2, n_nodes): d2w/dx2 at gauge g = sum of [g, 0] * w + [g, 1] * slope."""
        out = np.zeros((len(self.layout.x), 2, len(self.deck_x)))
        for g, x in enumerate(self.layout.x + self.deck_x[0]):
            if self.method == "element":
                e, xi, length = _element(self.deck_x, x)
                terms = [(e, hermite_curvature(xi, length))]
            else:
                terms = []
                for k, weight in zip((-2, -1, 0, 1, 2), FIVE_POINT, strict=True):
                    e, xi, length = _element(self.deck_x, x + k * self.h)
                    terms.append((e, weight / (12 * self.h * self.h) * hermite(xi, length)))
            for e, n in terms:  # n: the element's (w_e, slope_e, w_e+1, slope_e+1) coefficients
                out[g, :, e] += n[:2]
                out[g, :, e + 1] += n[2:]
        return out

    def curvature(self, w: np.ndarray, slope: np.ndarray) -> np.ndarray:
        """d2w/dx2 at every gauge [1/m]."""
        return self.curvature_operator[:, 0] @ w + self.curvature_operator[:, 1] @ slope

    def strain(self, w: np.ndarray, slope: np.ndarray) -> np.ndarray:
        """eps = -z w'' for every gauge [-]."""
        return -self.layout.z * self.curvature(w, slope)


class SignalConditioner:
    """Seeded Gaussian noise, then a causal Butterworth low-pass, sample by sample (streaming)."""

    def __init__(self, n_channels: int, sample_rate: float, cutoff_hz: float, noise_std: float, seed: int,
                 order: int = 2) -> None:
        if cutoff_hz and cutoff_hz >= sample_rate / 2:
            raise ConfigError("gauges.lowpass_hz", cutoff_hz,
                              f"0 (off) or below the Nyquist rate {sample_rate / 2:g} Hz")
        self.noise_std = noise_std
        self.rng = np.random.default_rng(seed)
        self.sos = sig.butter(order, cutoff_hz, fs=sample_rate, output="sos") if cutoff_hz else None
        self.state = None
        self.n = n_channels

    def __call__(self, x: np.ndarray) -> np.ndarray:
        y = x + (self.rng.normal(0.0, self.noise_std, self.n) if self.noise_std else 0.0)
        if self.sos is None:
            return y
        if self.state is None:  # start settled on the first sample: no filter start-up transient
            self.state = sig.sosfilt_zi(self.sos)[:, :, None] * y[None, None, :]
        return sos_sample(self.sos, self.state, y)


def sos_sample(sos: np.ndarray, state: np.ndarray, x: np.ndarray) -> np.ndarray:
    """One sample of every channel x (n,) through the second-order sections sos (n_sections, 6), in place on
    state (n_sections, 2, n): scipy.signal.sosfilt's transposed direct form II, without its per-call set-up
    (which costs more than the filter for one sample).

    Per section: y = b0 x + z0;  z0 <- b1 x - a1 y + z1;  z1 <- b2 x - a2 y;  the next section filters y.
    """
    for (b0, b1, b2, _, a1, a2), z in zip(sos, state, strict=True):
        y = b0 * x + z[0]
        z[0] = b1 * x - a1 * y + z[1]
        z[1] = b2 * x - a2 * y
        x = y
    return x
