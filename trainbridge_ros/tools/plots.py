"""PNG figures in the style of the paper: Figs 5–6 (time histories) and 7–8 (factors against speed)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..model.solver import RunResult  # noqa: E402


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
        fig.tight_layout()
        paths.append(out / name)
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths


def time_histories(res: RunResult, out: Path, speed_kmh: float) -> list[Path]:
    """Deflection of every deck node (Fig. 5) and load of every wheelset (Fig. 6)."""
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for k, x in enumerate(res.deck_x):
        ax.plot(res.t, 1e3 * res.deck_deflection[:, k], lw=0.8, label=f"x = {x:.2f} m")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("deck deflection, down + [mm]")
    ax.set_title(f"Deck deflection of every segment node at {speed_kmh:g} km/h")
    ax.legend(fontsize=6, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    p1 = out / "deflection_history.png"
    fig.savefig(p1, dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for k, name in enumerate(res.wheel_names):
        ax.plot(res.t, res.wheel_loads[:, k] / 1e3, lw=0.8, label=name)
    ax.axhline(res.static_loads.mean() / 1e3, color="k", ls=":", label="static")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("wheelset load [kN]")
    ax.set_title(f"Wheelset loads at {speed_kmh:g} km/h")
    ax.legend(fontsize=6, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    p2 = out / "wheel_load_history.png"
    fig.savefig(p2, dpi=110)
    plt.close(fig)
    return [p1, p2]
