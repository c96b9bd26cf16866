"""`compare`: a measured strain bag against a simulated one (or a scenario simulated now): JSON + PNG."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .. import api  # noqa: E402
from ..measured.bags import read_strain  # noqa: E402
from ..measured.compare import Signal, compare, estimate_speed, load_peaks, lowpass, uniform  # noqa: E402
from ..measured.recording import MeasuredDataError  # noqa: E402
from ..measured.simulate import simulate_strain  # noqa: E402
from ..model.errors import ConfigError  # noqa: E402
from .sweep import parse_overrides  # noqa: E402


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="compare", description=__doc__)
    ap.add_argument("--measured", required=True, help="measured strain bag")
    ap.add_argument("--measured-topic", help="topic in the measured bag (default: its only strain-like topic)")
    ap.add_argument("--field", default="position", help="JointState field or PointCloud2 field name")
    ap.add_argument("--channel", help="measured channel (default: the first)")
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--simulated", help="simulated bag (e.g. a sim_node bag, topic /bridge/strain)")
    src.add_argument("--scenario", help="scenario to simulate now (name or path)")
    ap.add_argument("--sim-topic", default=None, help="topic in the simulated bag (default /bridge/strain)")
    ap.add_argument("--sim-channel", help="simulated gauge (default: same name as the measured channel, else first)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override")
    ap.add_argument("--lowpass", type=float, default=20.0, help="low-pass cut-off for both signals [Hz]; 0 = off")
    ap.add_argument("--offset", type=float, help="time shift of the simulation [s] (default: cross-correlation)")
    ap.add_argument("--out", default="results/compare", help="output folder")
    return ap.parse_args(argv)


def pick(rec, name: str | None, fallback: str | None = None) -> tuple[str, object]:
    if name is None:
        name = fallback if fallback in rec.names else rec.names[0]
    return name, rec.channel(name)


def main(argv: list[str] | None = None) -> int:
    a = parse_args(argv)
    try:
        meas = read_strain(a.measured, a.measured_topic, a.field)
        m_name, m_x = pick(meas, a.channel)
        if a.scenario:
            sc = api.load(a.scenario, parse_overrides(a.set))
            sim = simulate_strain(sc)
        else:
            sc = None
            sim = read_strain(a.simulated, a.sim_topic or "/bridge/strain")
        s_name, s_x = pick(sim, a.sim_channel, m_name)
        result, m_sig, s_sig = compare(Signal(meas.t, m_x, f"measured {m_name}"), Signal(sim.t, s_x,
                                       f"simulated {s_name}"), a.lowpass, a.offset)
        geometry = sc or api.load("single_span")
        rate = result["rate_hz"]
        m_filtered = lowpass(uniform(Signal(meas.t, m_x, ""), rate), rate, a.lowpass)
        result["speed_estimate"] = estimate_speed(load_peaks(m_filtered), geometry["car.bogie_centres_m"],
                                                  geometry["car.length_m"])
        result["speed_estimate"]["train_geometry_from"] = geometry.source
    except (MeasuredDataError, ConfigError, FileNotFoundError, ValueError) as exc:
        print(f"compare: error: {exc}", file=sys.stderr)
        return 2
    result.update(measured=str(a.measured), measured_channel=m_name, simulated=a.simulated or a.scenario,
                  simulated_channel=s_name)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "compare.json").write_text(json.dumps(result, indent=2))
    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.plot(m_sig.t, 1e6 * m_sig.x, label=m_sig.label)
    ax.plot(s_sig.t, 1e6 * s_sig.x, label=f"{s_sig.label} (shifted {result['offset_s']:+.3f} s)")
    for tp in result["peak_times_measured_s"]:
        ax.axvline(tp, color="gray", lw=0.5, ls=":")
    ax.set(xlabel="time [s]", ylabel="strain [microstrain]",
           title=f"low-pass {a.lowpass:g} Hz; correlation {result['correlation']:.3f}, peak ratio "
                 f"{result['peak_ratio_sim_over_measured']:.2f}")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "compare.png", dpi=110)
    plt.close(fig)
    est = result["speed_estimate"]
    speed = f"{est['speed_kmh']:.0f} km/h ({est['method']})" if est["speed_kmh"] else est["method"]
    print(f"compare: peak measured {1e6 * result['peak_measured']:.1f}, simulated {1e6 * result['peak_simulated']:.1f}"
          f" microstrain (ratio {result['peak_ratio_sim_over_measured']:.2f}); RMS difference "
          f"{1e6 * result['rms_difference']:.2f} microstrain; correlation {result['correlation']:.3f}; peaks "
          f"{result['peaks_measured']} / {result['peaks_simulated']}; estimated speed {speed}; wrote {out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
