"""Deck acceleration as the live twin checks it (EN 1990 A2.4.4.2.1): cut-off, modes and limit of a scenario,
and the running check with its status.

"Frequencies (or associated mode shapes) up to max(30 Hz, 1.5 f1, f3)": as `assess` does for trains run through
the FE core, the deck acceleration is projected, sample by sample, on the bare deck's mode shapes up to the
cut-off (modal.retained_part). The projection has no memory, so it is exactly as causal and online as the
monitor needs, and the live number is the offline one. The graph's bridge side hands out the integrator's own
deck acceleration of every sub-step (partition.BridgeStep), the quantity the monolithic solver records. Sampling
once per coupling step instead (the rate of `bridge/deflection`) loses the peaks: docs/interfaces.md has the
measured errors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import en1991, modal
from .errors import ConfigError
from .scenario import Scenario

LIMIT_KEY = "en1991.deck_acceleration_limit_ms2"
TRACK_FORM_KEY = "en1991.track_form"
LEVEL_NAMES = ("OK", "WARN", "ERROR")  # diagnostic_msgs levels 0, 1, 2
TIME_TOLERANCE_S = 1e-9  # sub-step times travel as float64 seconds; one nanosecond is far above round-off


def cutoff_hz(sc: Scenario) -> float:
    """max(30 Hz, 1.5 f1, f3) of the scenario's bare deck [Hz], the frequencies `assess` uses."""
    return cutoff_of(modal.deck_modes(sc, np.inf).frequencies_hz, sc)


def cutoff_of(frequencies_hz: np.ndarray, sc: Scenario) -> float:
    """The cut-off from the deck's ascending natural frequencies; refuses a mesh with fewer than three modes."""
    if len(frequencies_hz) < 3:
        raise ConfigError("bridge.elements_per_span", sc["bridge.elements_per_span"],
                          "enough elements for three deck modes (f3 sets the acceleration cut-off)", sc.source)
    return en1991.acceleration_cutoff_hz(float(frequencies_hz[0]), float(frequencies_hz[2]))


def limit_of(sc: Scenario) -> tuple[float | None, str]:
    """(limit [m/s^2] or None, where it comes from): the explicit key, else the track form's EN 1990 value."""
    if sc.get(LIMIT_KEY) is not None:
        return float(sc[LIMIT_KEY]), LIMIT_KEY
    form = sc.get(TRACK_FORM_KEY)
    if form is None:
        return None, f"the scenario sets neither {TRACK_FORM_KEY} nor {LIMIT_KEY}"
    return en1991.acceleration_limit_ms2(en1991.Track[form.upper()]), f"EN 1990 A2.4.4.2.1, {form} track"


def retained_peak(modes: modal.DeckModes, acceleration: np.ndarray) -> float:
    """Largest |a| [m/s^2] of deck-node histories (n_t, n_deck) in the modes up to the cut-off (`assess`'s number)."""
    return float(np.abs(modal.retained_part(modes, acceleration)).max())


@dataclass(frozen=True)
class DeckAccelerationStatus:
    """What the check says now: diagnostic level (0 OK, 1 WARN, 2 ERROR) and message, with its numbers."""

    level: int
    message: str
    peak_ms2: float
    current_ms2: float
    peak_time_s: float
    peak_x_m: float | None  # from the first span start; None before any sample
    limit_ms2: float | None
    cutoff_hz: float
    samples: int

    @property
    def verdict(self) -> str:
        return LEVEL_NAMES[self.level]


class DeckAccelerationCheck:
    """The running EN 1990 deck acceleration check: modes up to the cut-off, peak, limit, status.

    A NaN sample, a gap or overlap in sample times, or no sample at all is an ERROR naming the reason, and
    stays one: a peak missing part of the signal is no verdict.
    """

    def __init__(self, dt: float, modes: modal.DeckModes, cut_hz: float, limit_ms2: float | None,
                 limit_source: str) -> None:
        self.dt, self.cutoff_hz = dt, cut_hz
        self.limit_ms2, self.limit_source = limit_ms2, limit_source
        st = modes.structure
        self.deck_x_m = st.deck_x - st.bridge_start
        # retained_part is linear: its matrix, once, is the projection of every later sample (symmetric)
        self.projector = modal.retained_part(modes, np.eye(len(self.deck_x_m)))
        self.t_last = 0.0
        self.samples = 0
        self.peak_ms2 = self.current_ms2 = 0.0
        self.peak_time_s: float = 0.0
        self.peak_x_m: float | None = None
        self.failure: str | None = None

    @classmethod
    def of_scenario(cls, sc: Scenario) -> DeckAccelerationCheck:
        """The check with the scenario's time step, deck modes up to the cut-off and limit."""
        cut = cutoff_hz(sc)
        return cls(sc["solver.time_step_s"], modal.deck_modes(sc, cut), cut, *limit_of(sc))

    def add(self, t: np.ndarray, acceleration: np.ndarray) -> None:
        """Samples at times t [s] (k,) of every deck node's acceleration (k, n_deck) [m/s^2]."""
        if self.failure:
            return
        t, a = np.asarray(t, dtype=float), np.asarray(acceleration, dtype=float)
        expected = self.t_last + self.dt * (1 + np.arange(len(t)))
        if len(t) == 0:
            self.failure = "an empty batch of deck acceleration samples"
            return
        if np.max(np.abs(t - expected)) > TIME_TOLERANCE_S:
            self.failure = (f"deck acceleration samples from t = {t[0]:.6f} s where {expected[0]:.6f} s was next, "
                            f"every {self.dt:g} s: samples lost or repeated")
            return
        if a.shape != (len(t), len(self.deck_x_m)):
            self.failure = f"deck acceleration of shape {a.shape} where ({len(t)}, {len(self.deck_x_m)}) was expected"
            return
        if not np.isfinite(a).all():
            row, node = np.argwhere(~np.isfinite(a))[0]
            self.failure = (f"deck acceleration is {a[row, node]!r} at t = {t[row]:.4f} s, "
                            f"x = {self.deck_x_m[node]:.3f} m")
            return
        y = np.abs(a @ self.projector)
        row, node = np.unravel_index(int(np.argmax(y)), y.shape)
        if y[row, node] > self.peak_ms2:
            self.peak_ms2 = float(y[row, node])
            self.peak_time_s, self.peak_x_m = float(t[row]), float(self.deck_x_m[node])
        self.t_last, self.samples, self.current_ms2 = float(t[-1]), self.samples + len(t), float(y[-1].max())

    def status(self) -> DeckAccelerationStatus:
        """The check's level and message now."""
        peak = self.peak_ms2
        if self.failure:
            level, message = 2, f"no verdict: {self.failure}"
        elif self.samples == 0:
            level, message = 2, "no verdict: no deck acceleration received yet"
        elif self.limit_ms2 is None:
            level, message = 2, f"no verdict: no limit ({self.limit_source}); peak {peak:.3f} m/s^2"
        else:
            level, message = en1991.deck_acceleration_status(peak, self.limit_ms2)
        return DeckAccelerationStatus(level, message, peak, self.current_ms2, self.peak_time_s, self.peak_x_m,
                                      self.limit_ms2, self.cutoff_hz, self.samples)
