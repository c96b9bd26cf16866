"""Measured against simulated strain: same low-pass, time alignment, peaks, agreement figures, speed."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal as sig


@dataclass(frozen=True)
class Signal:
    t: np.ndarray  # [s]
    x: np.ndarray  # strain [-]
    label: str


def uniform(s: Signal, rate: float) -> Signal:
    """Linear resampling onto a uniform grid."""
    t = np.arange(s.t[0], s.t[-1], 1.0 / rate)
    return Signal(t, np.interp(t, s.t, s.x), s.label)


def lowpass(s: Signal, rate: float, cutoff_hz: float) -> Signal:
    """Zero-phase 4th-order Butterworth (offline: no lag, the same filter on both signals)."""
    if not cutoff_hz:
        return s
    sos = sig.butter(4, min(cutoff_hz, 0.45 * rate), fs=rate, output="sos")
    return Signal(s.t, sig.sosfiltfilt(sos, s.x), s.label)


def lag_by_correlation(a: Signal, b: Signal, rate: float) -> float:
    """Shift [s] to add to b's time so that it lines up with a (maximum cross-correlation)."""
    xa, xb = a.x - a.x.mean(), b.x - b.x.mean()
    c = sig.correlate(xa, xb, mode="full")
    k = int(np.argmax(c)) - (len(xb) - 1)
    return float(a.t[0] - b.t[0] + k / rate)


def load_peaks(s: Signal, prominence: float = 0.25) -> np.ndarray:
    """Times of the load peaks (prominence relative to the largest excursion)."""
    span = np.ptp(s.x)
    idx, _ = sig.find_peaks(s.x, prominence=prominence * span) if span > 0 else (np.array([], dtype=int), None)
    return s.t[idx]


def estimate_speed(peak_times: np.ndarray, bogie_centres: float, car_length: float) -> dict:
    """Train speed from the spacing of bogie peaks: within a car they are bogie_centres apart, between
    cars car_length - bogie_centres; spacings are split into those two groups at their largest gap."""
    if len(peak_times) < 2:
        return {"speed_kmh": None, "method": "fewer than two peaks"}
    dts = np.diff(np.sort(peak_times))
    d_short = car_length - bogie_centres
    srt = np.sort(dts)
    if len(srt) >= 2 and srt[-1] / srt[0] > 1.3:
        cut = srt[int(np.argmax(np.diff(srt))) + 1]
        long_dt, short_dt = dts[dts >= cut], dts[dts < cut]
        v = 0.5 * (bogie_centres / np.median(long_dt) + d_short / np.median(short_dt))
        method = (f"{len(long_dt)} intra-car spacings ({bogie_centres:g} m) and {len(short_dt)} inter-car "
                  f"({d_short:g} m)")
    else:
        v = bogie_centres / np.median(dts)
        method = f"{len(dts)} spacings taken as intra-car ({bogie_centres:g} m)"
    return {"speed_kmh": float(3.6 * v), "method": method, "n_peaks": int(len(peak_times)),
            "cars_inferred": int(round(len(peak_times) / 2))}


def compare(measured: Signal, simulated: Signal, cutoff_hz: float = 20.0, offset_s: float | None = None,
            rate: float | None = None) -> tuple[dict, Signal, Signal]:
    """Agreement figures of two strain signals after the same low-pass and time alignment."""
    rate = rate or float(1.0 / min(np.median(np.diff(measured.t)), np.median(np.diff(simulated.t))))
    m = lowpass(uniform(measured, rate), rate, cutoff_hz)
    s = lowpass(uniform(simulated, rate), rate, cutoff_hz)
    lag = lag_by_correlation(m, s, rate) if offset_s is None else offset_s
    s = Signal(s.t + lag, s.x, s.label)
    lo, hi = max(m.t[0], s.t[0]), min(m.t[-1], s.t[-1])
    grid = np.arange(lo, hi, 1.0 / rate)
    if len(grid) < 10:
        raise ValueError("the signals do not overlap after alignment; give --offset")
    xm, xs = np.interp(grid, m.t, m.x), np.interp(grid, s.t, s.x)
    pm, ps = load_peaks(Signal(grid, xm, "")), load_peaks(Signal(grid, xs, ""))
    result = {
        "lowpass_hz": cutoff_hz, "rate_hz": rate, "offset_s": lag, "offset_from": "given" if offset_s is not None
        else "cross-correlation", "overlap_s": float(hi - lo),
        "peak_measured": float(np.max(np.abs(xm))), "peak_simulated": float(np.max(np.abs(xs))),
        "peak_ratio_sim_over_measured": float(np.max(np.abs(xs)) / np.max(np.abs(xm))),
        "rms_difference": float(np.sqrt(np.mean((xs - xm) ** 2))),
        "correlation": float(np.corrcoef(xm, xs)[0, 1]),
        "peaks_measured": int(len(pm)), "peaks_simulated": int(len(ps)),
        "peak_times_measured_s": pm.tolist(), "peak_times_simulated_s": ps.tolist()}
    return result, Signal(grid, xm, measured.label), Signal(grid, xs, simulated.label)
