"""PNG figures in the style of the paper: Figs 5–6 (time histories) and 7–8 (factors against speed)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..atomic_files import save_figure_atomic  # noqa: E402
from ..model.solver import RunResult  # noqa: E402

MAX_PLOT_ROWS = 20000  # time-history rows drawn per line (a figure 8 in wide holds under 1000 pixels)


def speed_curves(rows: list[dict[str, Any]], out: Path, limit: float) -> list[Path]:
    """Impact factor, dynamic factor and unloading rate against speed."""
    speeds = [r["speed_kmh"] for r in rows]
    specs = [("impact_factor", "Impact factor (Eq. 10, deflection)", "impact_factor.png", None),
             ("dynamic_factor", "Dynamic factor (wheel load)", "dynamic_factor.png", None),
             ("unloading_rate", "Wheel unloading rate", "unloading_rate.png", limit)]
    paths = []
    for key, title, name, lim in specs:
        fig, ax = plt.subplots(figsize=(7, 4))
        values = [r[key] * (100 if key == "unloading_rate" else 1) for r in rows]
        ax.plot(speeds, values, "o-", ms=3)
        if lim is not None:
            ax.axhline(100 * lim, color="r", ls="--", label=f"RISSB limit {100 * lim:.0f} %")
            ax.legend()
        ax.set_xlabel("train speed [km/h]")
        ax.set_ylabel(title + (" [%]" if key == "unloading_rate" else ""))
        ax.set_title(title)
        ax.grid(alpha=0.3)
        paths.append(save(fig, out / name))
    return paths


def save(fig: plt.Figure, path: Path, dpi: int = 110) -> Path:
    """Lay out, write and close a figure."""
    fig.tight_layout()
    try:
        save_figure_atomic(fig, path, dpi=dpi)
    finally:
        plt.close(fig)
    return path


def _history(t, series, scale: float, labels, ylabel: str, title: str, path: Path,
             reference: float | None = None) -> Path:
    # every k-th row, at most MAX_PLOT_ROWS: a streamed 50-car history is never read whole into memory
    k = max(1, len(t) // MAX_PLOT_ROWS)
    t, series = np.asarray(t[::k]), scale * np.asarray(series[::k])
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for j, label in enumerate(labels):
        ax.plot(t, series[:, j], lw=0.8, label=label)
    if reference is not None:
        ax.axhline(reference, color="k", ls=":", label="static")
    ax.set(xlabel="time [s]", ylabel=ylabel, title=title + (f" (every {k}th row drawn)" if k > 1 else ""))
    ax.legend(fontsize=6, ncol=2)
    ax.grid(alpha=0.3)
    return save(fig, path)


def time_histories(res: RunResult, out: Path, speed_kmh: float) -> list[Path]:
    """Deflection of every deck node (Fig. 5) and load of every wheelset (Fig. 6)."""
    return [
        _history(res.t, res.deck_deflection, 1e3, [f"x = {x:.2f} m" for x in res.deck_x],
                 "deck deflection, down + [mm]", f"Deck deflection of every segment node at {speed_kmh:g} km/h",
                 out / "deflection_history.png"),
        _history(res.t, res.wheel_loads, 1e-3, res.wheel_names, "wheelset load [kN]",
                 f"Wheelset loads at {speed_kmh:g} km/h", out / "wheel_load_history.png",
                 reference=res.static_loads.mean() / 1e3)]


def strain_overlay(t: Any, series: dict[str, Any], names: tuple[str, ...], out: Path, title: str) -> Path:
    """One panel per gauge: each labelled strain history (n_t, n_gauges) [-] in microstrain against t [s]."""
    fig, axes = plt.subplots(len(names), 1, figsize=(9, 2.6 * len(names)), sharex=True, squeeze=False)
    for g, (ax, name) in enumerate(zip(axes[:, 0], names, strict=True)):
        for (label, values), style in zip(series.items(), ("-", "--", ":", "-."), strict=False):
            ax.plot(t, 1e6 * values[:, g], style, lw=1.2 if style == "-" else 1.6, label=label)
        ax.set_ylabel(f"{name}\n[microstrain]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[0, 0].set_title(title, fontsize=10)
    axes[-1, 0].set_xlabel("time [s]")
    return save(fig, out)


def load_bars(rows: list[dict[str, Any]], out: Path, title: str) -> Path:
    """Estimated loads with 95 % intervals beside their nominal values (rows: name, load_kn, ci95_kn, nominal_kn)."""
    fig, ax = plt.subplots(figsize=(max(6, 0.6 * len(rows)), 4))
    x = range(len(rows))
    ax.bar(x, [r["load_kn"] for r in rows], yerr=[r["ci95_kn"] for r in rows], capsize=3, label="identified (95 %)")
    ax.plot(x, [r["nominal_kn"] for r in rows], "k_", ms=18, mew=2, label="scenario nominal")
    ax.set_xticks(list(x), [r["name"] for r in rows], rotation=45, ha="right", fontsize=8)
    ax.set_ylabel("load [kN]")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    return save(fig, out)


def comparison_panels(panels: list[tuple[str, Any, Any, dict]], path: Path, max_points: int = 20000) -> Path:
    """One panel per gauge: measured (conditioned) and simulated (shifted) strain, axle-group peaks marked.

    panels: (title, measured Signal, simulated Signal or None, that channel's compare result); a long
    signal is drawn every k-th sample, at most max_points.
    """
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 1.2 + 3.0 * len(panels)), squeeze=False)
    for ax, (title, measured, simulated, result) in zip(axes[:, 0], panels, strict=True):
        for sig, label in ((measured, None), (simulated, f"(shifted {result.get('offset_s') or 0:+.3f} s)")):
            if sig is not None:
                k = max(1, len(sig.t) // max_points)
                ax.plot(sig.t[::k], 1e6 * sig.x[::k], lw=0.9, label=f"{sig.label} {label or ''}".strip())
        for tp in result["passage"]["axle_group_peak_times_s"]:
            ax.axvline(tp, color="gray", lw=0.5, ls=":")
        ax.set(xlabel="time [s]", ylabel="strain [microstrain]", title=title)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    return save(fig, path)
