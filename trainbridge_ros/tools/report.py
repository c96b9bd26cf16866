"""`report`: regenerate every figure and number of docs/validation.md from scratch.

Runs the verification cases, the single-span study (§4.1), the two-span study (§4.2) and a sensitivity
study of the assumptions, writes docs/validation/*.png, docs/validation/numbers.json and docs/validation.md.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.signal import find_peaks  # noqa: E402

from .. import api  # noqa: E402
from ..atomic_files import write_atomic  # noqa: E402
from ..model.closed_form import moving_force_midspan  # noqa: E402
from ..model.partition import run_partitioned  # noqa: E402
from ..model.strain import GaugeLayout, StrainGauges  # noqa: E402
from ..model.structure import build_structure, coupled_deck_mode  # noqa: E402
from ..model.system import build_system  # noqa: E402
from ..model.vehicle import GRAVITY, loading_distances  # noqa: E402
from ..runner import STATUS_OK, Case  # noqa: E402
from ..runner.store import parse_cell  # noqa: E402
from ..study import analyse, cases, load_spec  # noqa: E402
from ..tables import write_csv  # noqa: E402
from .arguments import positive_int  # noqa: E402
from .exit_codes import ExitCode  # noqa: E402
from .plots import save  # noqa: E402
from .progress import Progress  # noqa: E402
from .validation_text import render  # noqa: E402

PAPER = {"f1_hz": 10.545, "v_cr_eq9_kmh": 300.0, "peak_if": 1.0, "peak_if_speed_kmh": 310.0, "peak_df": 1.56,
         "peak_df_speed_kmh": 310.0, "unloading_at_vcr": 0.864, "static_printed_m": 4.26e-3, "wavelength_m": 8.0,
         "two_span_peaks_per_span": 4}
HISTORY_SPEEDS = (80.0, 200.0, 310.0, 380.0)
SENSITIVITY = [
    ("abutment springs 80 MN/m (paper's pier value)", {"bridge.support_kinds": ["spring", "spring"],
                                                      "bridge.support_stiffness_n_per_m": [80e6, 80e6],
                                                      "bridge.support_damping_ns_per_m": [1e5, 1e5]}),
    ("rail-to-deck 100 MN/m", {"track.deck_connection_stiffness_n_per_m": 100e6}),
    ("rail-to-deck 400 MN/m", {"track.deck_connection_stiffness_n_per_m": 400e6}),
    ("track supports 100 MN/m", {"track.support_stiffness_n_per_m": 100e6}),
    ("deck damping 1 %", {"bridge.damping_ratio": 0.01}),
    ("deck damping 4 %", {"bridge.damping_ratio": 0.04}),
    ("linear contact, no tension", {"contact.model": "linear"}),
    ("wheel-beam link 200 MN/m, linear, no tension (paper §3.2 read literally)",
     {"contact.model": "linear", "contact.linear_stiffness_n_per_m": 200e6}),
    ("half car per girder (load_share 0.5, one rail, one wheel)",
     {"car.load_share": 0.5, "rail.count": 1, "contact.wheels_per_contact": 1}),
    ("half car per girder with 80 MN/m abutments (two changes at once)",
     {"car.load_share": 0.5, "rail.count": 1, "contact.wheels_per_contact": 1,
      "bridge.support_kinds": ["spring", "spring"], "bridge.support_stiffness_n_per_m": [80e6, 80e6],
      "bridge.support_damping_ns_per_m": [1e5, 1e5]}),
]
SENSITIVITY_SPEEDS = list(np.arange(250.0, 351.0, 10.0))
# Mesh and time-step convergence of the reported factors. Below 200 km/h the unloading is not saturated
# at 100 %, so 80 and 150 km/h test it; 290 and 310 km/h test the dynamic factor near resonance.
CONVERGENCE_SPEEDS = [80.0, 150.0, 290.0, 310.0]
CONVERGENCE = {"rail": ("track.rail_elements_per_segment", [1, 2, 4, 8]),
               "deck": ("bridge.elements_per_span", [10, 20, 40]),
               "dt": ("solver.time_step_s", [2e-4, 1e-4, 5e-5, 2.5e-5])}
CONVERGED = 0.02  # the default mesh and step must give every reported factor within 2 % of the finest
CONVERGED_METRICS = ("dynamic_factor", "unloading_rate", "impact_factor", "max_deck_accel_ms2")
# The vehicle's part in the resonance speed: primary springs this soft decouple bodies and bogies from the
# wheelsets (static loads unchanged), leaving constant axle loads plus the unsprung wheelset masses.
DECOUPLED_SUSPENSION = {"car.primary_stiffness_n_per_m": 1.0e3, "car.primary_damping_ns_per_m": 0.0}
DECOUPLED_SPEEDS = list(np.arange(270.0, 351.0, 5.0))
STUDY_DIR = "study_open_assumptions"  # docs/validation/<this>/: results.json and cases.csv written by `study`


def study_speeds() -> list[float]:
    """Crawl speed, 10 km/h steps to 400, 2 km/h steps around the resonance."""
    return sorted(set([5.0] + list(np.arange(10.0, 401.0, 10.0)) + list(np.arange(270.0, 331.0, 2.0))))


def dominant_wavelength(res: api.RunResult, speed_ms: float) -> tuple[float, float]:
    """Wavelength v/f of the midspan deflection oscillation while the train is on the span, and f."""
    mid = int(np.argmax(res.static_deck_envelope))
    w = res.deck_deflection[:, mid]
    on = np.flatnonzero(np.abs(w) > 0.05 * np.abs(w).max())
    seg = w[on[0]:on[-1]] - np.mean(w[on[0]:on[-1]])
    dt = res.t[1] - res.t[0]
    spec = np.abs(np.fft.rfft(seg * np.hanning(len(seg)), n=16 * len(seg)))
    freq = np.fft.rfftfreq(16 * len(seg), dt)
    band = (freq > 2.0) & (freq < 60.0)
    f = float(freq[band][np.argmax(spec[band])])
    return speed_ms / f, f


def count_peaks(w: np.ndarray, prominence: float = 0.25) -> int:
    """Peaks standing out by `prominence` of the largest deflection (one per bogie on a short span)."""
    return len(find_peaks(w, prominence=prominence * w.max())[0])


def verification(out: Path, numbers: dict[str, Any]) -> None:
    """Moving force against Frýba's series."""
    base = api.load("single_span")
    L, EI, mb = base["bridge.span_lengths_m"][0], base["bridge.youngs_modulus_pa"] * base["bridge.second_moment_m4"], \
        base["bridge.mass_per_length_kg_per_m"]
    P = 100e3
    f1 = np.pi / (2 * L**2) * np.sqrt(EI / mb)

    def run_force(alpha: float) -> tuple[api.RunResult, float]:
        v = alpha * 2 * f1 * L
        return api.run(base.with_overrides({
            "track.enabled": False, "train.n_cars": 1, "train.initial_gap_m": 0.0, "train.run_out_m": 0.0,
            "bridge.damping_model": "none", "train.vehicle": "moving_force", "moving_force.force_n": P,
            "train.speed_kmh": v * 3.6})), v

    def fryba_midspan(t: np.ndarray, v: float) -> np.ndarray:
        return moving_force_midspan(t, v, P, L, EI, mb)

    res, v = run_force(0.62)
    mid = int(np.argmin(abs(res.deck_x - L / 2)))
    static = P * L**3 / (48 * EI)
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    ax[0].plot(res.t, res.deck_deflection[:, mid] / static, label="FE, Newmark")
    ax[0].plot(res.t, fryba_midspan(res.t, v) / static, "--", label="Frýba modal series")
    ax[0].set(xlabel="time [s]", ylabel="midspan deflection / static", title="Moving force, alpha = 0.62")
    ax[0].legend()
    alphas = np.arange(0.1, 0.96, 0.05)  # alpha = 1 is 499 km/h on this span, the speed limit of the model
    fe, cf = [], []
    for a in alphas:
        r, vv = run_force(float(a))
        fe.append(r.deck_deflection[:, mid].max() / static)
        t = np.linspace(0, L / vv, 4000)
        cf.append(max(fryba_midspan(t, vv).max(), 0) / static)
    ax[1].plot(alphas, fe, "o-", label="FE (forced phase + free vibration)")
    ax[1].plot(alphas, cf, "--", label="Frýba, forced phase")
    ax[1].set(xlabel="speed parameter alpha = v / (2 f1 L)", ylabel="max midspan deflection / static",
              title="Dynamic amplification")
    ax[1].legend()
    save(fig, out / "verification_moving_force.png", 100)
    numbers["verification"] = {"daf_peak": float(max(fe)), "daf_peak_alpha": float(alphas[int(np.argmax(fe))]),
                               "f1_closed_form_hz": float(f1)}


def sweep_groups(groups: dict[str, api.Scenario], speeds: list[float], workers: int | None,
                 label: str) -> dict[str, list[dict[str, Any]]]:
    """A sweep of every scenario over the same speeds, all on one pool: rows per group in speed order."""
    names = list(groups)  # the store reads labels back as numbers where they look like one: label by index
    todo = [Case(values=c.values, labels={"group": i, **c.labels}, source=c.source)
            for i, sc in enumerate(groups.values()) for c in api.speed_cases(sc, speeds)]
    rows = api.run_many(todo, workers, Progress(label, len(todo)))
    return {name: [r for r in rows if r["group"] == i] for i, name in enumerate(names)}


def first_contact_loss(res: api.RunResult, bridge_start: float) -> dict[str, Any] | None:
    """Where a wheel first loses contact (load zero): its name and x from the bridge start [m], or None."""
    lost = np.flatnonzero((res.wheel_loads <= 0.0).any(axis=1))
    if not len(lost):
        return None
    k = int(lost[0])
    j = int(np.argmax(res.wheel_loads[k] <= 0.0))
    return {"wheel": res.wheel_names[j], "x_from_bridge_start_m": float(res.wheel_x[k, j] - bridge_start),
            "t_s": float(res.t[k])}


def convergence(out: Path, numbers: dict[str, Any], workers: int | None) -> None:
    """Every reported factor against rail mesh, deck mesh and time step, each refined alone from the default."""
    base = api.load("single_span")
    table: dict[str, Any] = {}
    for name, (key, values) in CONVERGENCE.items():
        runs = sweep_groups({str(v): base.with_overrides({key: v}) for v in values}, CONVERGENCE_SPEEDS, workers,
                            f"convergence, {name}")
        finest = runs[str(values[-1])]
        deviation = {label: max(abs(r[m] - f[m]) / f[m] for r, f in zip(rows, finest, strict=True)
                                for m in CONVERGED_METRICS)
                     for label, rows in runs.items()}
        table[name] = {"key": key, "default": base[key], "values": [str(v) for v in values],
                       "deviation_from_finest": deviation,
                       "runs": {label: [{k: r[k] for k in ("speed_kmh", *CONVERGED_METRICS)} for r in rows]
                                for label, rows in runs.items()}}
    key, values = CONVERGENCE["rail"]
    table["first_contact_loss_310"] = {str(v): first_contact_loss(api.run(base.with_overrides({key: v})),
                                                                  base["track.approach_length_m"]) for v in values}
    numbers["convergence"] = table
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    for ax, (name, (key, values)) in zip(axes, CONVERGENCE.items(), strict=True):
        runs = table[name]["runs"]
        for i, speed in enumerate(CONVERGENCE_SPEEDS):
            for metric, style in (("dynamic_factor", "o-"), ("unloading_rate", "s--")):
                ref = runs[str(values[-1])][i][metric]
                ax.plot(values, [100 * (runs[str(v)][i][metric] / ref - 1) for v in values], style, ms=4,
                        label=f"{metric.split('_')[0]}, {speed:g} km/h")
        ax.axhspan(-100 * CONVERGED, 100 * CONVERGED, color="g", alpha=0.1)
        ax.axvline(table[name]["default"], color="gray", ls=":")
        ax.set(xscale="log", xlabel=key, ylabel="difference from the finest [%]", title=f"{name}")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=6)
    save(fig, out / "convergence_wheel_load.png", 100)


def vehicle_and_modes(numbers: dict[str, Any], workers: int | None) -> None:
    """The coupled deck frequency (rail and pads included) and the resonance speed without the sprung masses."""
    sc = api.load("single_span")
    f, share = coupled_deck_mode(build_structure(sc))
    rows = api.sweep(sc.with_overrides(DECOUPLED_SUSPENSION), DECOUPLED_SPEEDS, workers=workers)
    d = loading_distances(sc)["adjacent_bogies"]
    numbers["modes"] = {"f1_coupled_hz": f, "deck_share": share, "eq9_with_coupled_f1_kmh": d * f * 3.6,
                        "decoupled_peak_deflection_speed_kmh": max(rows, key=lambda r: r["max_deflection_m"])[
                            "speed_kmh"], "decoupled_speeds": [DECOUPLED_SPEEDS[0], DECOUPLED_SPEEDS[-1]]}


def worked_example(fig_dir: Path, numbers: dict[str, Any]) -> None:
    """The committed worked-example study (run by `study`, too long for a report run), checked against its cases."""
    folder = fig_dir / STUDY_DIR
    results = json.loads((folder / "results.json").read_text())
    spec = load_spec(Path(__file__).resolve().parents[2] / "examples" / "study_open_assumptions.yaml")
    with open(folder / "cases.csv", newline="") as fh:
        stored = {r["case_id"]: {**{k: parse_cell(v) for k, v in r.items()}, "case_id": r["case_id"]}
                  for r in csv.DictReader(fh)}
    ran = [stored[c.id] for c in cases(spec) if c.id in stored]
    again = analyse(spec, [r for r in ran if r["status"] == STATUS_OK], [r for r in ran if r["status"] != STATUS_OK])
    if json.loads(json.dumps(again)) != results:
        raise RuntimeError(f"{folder}/results.json is not the analysis of its cases.csv under the current spec; "
                           "rerun the study (README, worked example)")
    numbers["study"] = {**results, "cases_in_spec": len(cases(spec)),
                        "spec": "examples/study_open_assumptions.yaml"}


def single_span(out: Path, numbers: dict[str, Any], workers: int | None) -> None:
    sc = api.load("single_span")
    speeds = study_speeds()
    rows = api.sweep(sc, speeds, workers=workers, progress=Progress("single-span sweep", len(speeds)))
    static = rows[0]["static_deflection_m"]
    for r in rows:
        r["impact_factor_paper_basis"] = r["max_deflection_m"] / PAPER["static_printed_m"] - 1
    write_csv(out / "single_span_sweep.csv", rows, ["speed_kmh", "impact_factor", "impact_factor_paper_basis",
                                                     "dynamic_factor", "unloading_rate", "max_deflection_m",
                                                     "static_deflection_m", "max_wheel_load_n", "min_wheel_load_n"],
              float_format=".6g")
    summary = api.sweep_summary(sc, rows)
    v = np.array(speeds)

    def curve(name: str, series: list[tuple[str, list[float]]], ylabel: str, limit: float | None = None) -> None:
        fig, ax = plt.subplots(figsize=(7, 4))
        for label, ys in series:
            ax.plot(v, ys, "o-", ms=2.5, label=label)
        if limit is not None:
            ax.axhline(limit, color="r", ls="--", label="RISSB limit 90 %")
        ax.axvline(summary["critical_speed_eq9_kmh"]["adjacent_bogies"], color="gray", ls=":",
                   label="Eq. 9, d = 7.91 m")
        ax.set(xlabel="train speed [km/h]", ylabel=ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        save(fig, out / name, 100)

    curve("fig7_impact_factor.png", [("static reference: this model", [r["impact_factor"] for r in rows]),
                                     ("static reference: paper's printed 4.26 mm",
                                      [r["impact_factor_paper_basis"] for r in rows])], "impact factor (Eq. 10)")
    curve("fig8a_dynamic_factor.png", [("dynamic factor", [r["dynamic_factor"] for r in rows])], "dynamic factor")
    curve("fig8b_unloading_rate.png", [("unloading rate", [100 * r["unloading_rate"] for r in rows])],
          "wheel unloading rate [%]", limit=90.0)
    peak = lambda key: max(rows, key=lambda r: r[key])  # noqa: E731
    at = {r["speed_kmh"]: r for r in rows}
    fig5, ax5 = plt.subplots(2, 2, figsize=(11, 7))
    fig6, ax6 = plt.subplots(2, 2, figsize=(11, 7))
    hist = {}
    for k, speed in enumerate(HISTORY_SPEEDS):
        res = api.run(sc.with_overrides({"train.speed_kmh": speed}))
        a5, a6 = ax5.flat[k], ax6.flat[k]
        for j in range(1, len(res.deck_x) - 1):
            a5.plot(res.t, 1e3 * res.deck_deflection[:, j], lw=0.7)
        for j, name in enumerate(res.wheel_names):
            a6.plot(res.t, res.wheel_loads[:, j] / 1e3, lw=0.7, label=name if k == 0 else None)
        a5.set(title=f"{speed:g} km/h", xlabel="time [s]", ylabel="deck deflection [mm, down +]")
        a6.set(title=f"{speed:g} km/h", xlabel="time [s]", ylabel="wheelset load [kN]")
        lam, f = dominant_wavelength(res, speed / 3.6)
        hist[str(speed)] = {"wavelength_m": lam, "frequency_hz": f, **{k2: res.metrics[k2] for k2 in (
            "impact_factor", "dynamic_factor", "unloading_rate")}}
    ax6.flat[0].legend(fontsize=6)
    for fig, name in ((fig5, "fig5_deflection_histories.png"), (fig6, "fig6_wheel_load_histories.png")):
        save(fig, out / name, 90)
    w_car = 57000.0 * GRAVITY
    L, EI = sc["bridge.span_lengths_m"][0], sc["bridge.youngs_modulus_pa"] * sc["bridge.second_moment_m4"]
    a = (L - sc["car.wheelbase_m"]) / 2
    numbers["single_span"] = {
        **api.bridge_summary(sc), "static_model_m": static,
        "static_paper_formula_m": 0.5 * w_car * L**3 / (192 * EI),
        "static_bare_span_bogie_m": (w_car / 4) * a * (3 * L**2 - 4 * a**2) / (24 * EI),
        **{key: summary[key] for key in ("peak_impact_factor", "peak_impact_factor_speed_kmh", "peak_dynamic_factor",
                                         "peak_dynamic_factor_speed_kmh")},
        "peak_impact_factor_paper_basis": peak("impact_factor")["impact_factor_paper_basis"],
        "peak_deflection_speed_kmh": summary["peak_max_deflection_m_speed_kmh"],
        "unloading_at_310": at[310.0]["unloading_rate"], "impact_factor_at_310": at[310.0]["impact_factor"],
        "dynamic_factor_at_310": at[310.0]["dynamic_factor"],
        "first_speed_over_limit_kmh": next((r["speed_kmh"] for r in rows if r["unloading_rate"] >= 0.9), None),
        "histories": hist, "n_speeds": len(speeds)}


def two_span(out: Path, numbers: dict[str, Any]) -> None:
    sc = api.load("two_span")
    system = build_system(sc)
    deck = run_partitioned(system, 40)["deck"]  # w, slope, velocity at every node and step
    t = system.dt * (1 + np.arange(len(deck)))
    st = system.structure
    x_rel = st.deck_x - st.bridge_start
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for j in range(1, len(x_rel) - 1):
        ax.plot(t, 1e3 * deck[:, j, 0], lw=0.8, label=f"x = {x_rel[j]:.2f} m")
    ax.set(xlabel="time [s]", ylabel="deck deflection [mm, down +]", title="Two spans at 160 km/h (Fig. 10)")
    ax.legend(fontsize=6, ncol=2)
    save(fig, out / "fig10_two_span_deflections.png", 100)
    spans = sc["bridge.span_lengths_m"]
    mids = [int(np.argmin(abs(x_rel - (sum(spans[:i]) + spans[i] / 2)))) for i in range(len(spans))]
    peaks = [count_peaks(deck[:, j, 0]) for j in mids]
    x_gauge = spans[0] - 0.5
    layout = GaugeLayout(("gauge",), np.array([x_gauge]), np.array([0.25]))
    methods = {m: StrainGauges(layout, st.deck_x, m, sc["gauges.stencil_step_m"]) for m in ("five_point", "element")}
    eps = {m: np.array([g.strain(deck[k, :, 0], deck[k, :, 1])[0] for k in range(len(deck))])
           for m, g in methods.items()}
    from ..model.strain import deflection_at

    w_gauge = np.array([deflection_at(st.deck_x, deck[k, :, 0], deck[k, :, 1], st.bridge_start + x_gauge)
                        for k in range(len(deck))])
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    ax[0].plot(t, 1e3 * w_gauge)
    ax[0].set(xlabel="time [s]", ylabel="deflection [mm, down +]", title=f"Deflection at x = {x_gauge:g} m (Fig. 11b)")
    for m, e in eps.items():
        ax[1].plot(t, 1e6 * e, label=m)
    ax[1].set(xlabel="time [s]", ylabel="strain [microstrain], z = 0.25 m",
              title="Strain 0.5 m from the pier, Eq. 11 (Fig. 12)")
    ax[1].legend()
    save(fig, out / "fig11_12_two_span_gauge.png", 100)
    numbers["two_span"] = {
        "f1_fe_hz": float(st.deck_frequencies_hz[0]), "peaks_per_span": peaks,
        "max_deflection_m": float(deck[:, :, 0].max()), "gauge_x_m": x_gauge,
        "gauge_deflection_max_m": float(w_gauge.max()),
        **{f"strain_{m}_min": float(e.min()) for m, e in eps.items()},
        **{f"strain_{m}_max": float(e.max()) for m, e in eps.items()},
        "strain_methods_max_abs_difference": float(np.max(np.abs(eps["five_point"] - eps["element"])))}


def sensitivity(numbers: dict[str, Any], workers: int | None) -> None:
    sc = api.load("single_span")
    cases_by_label = {"baseline (config/single_span.yaml)": sc,
                      **{label: sc.with_overrides(over) for label, over in SENSITIVITY}}
    table = list(sweep_groups(cases_by_label, SENSITIVITY_SPEEDS, workers, "sensitivity").items())
    numbers["sensitivity"] = [
        {"case": label, "peak_impact_factor": max(r["impact_factor"] for r in rows),
         "peak_if_speed_kmh": max(rows, key=lambda r: r["impact_factor"])["speed_kmh"],
         "peak_dynamic_factor": max(r["dynamic_factor"] for r in rows),
         "unloading_at_310": next(r["unloading_rate"] for r in rows if r["speed_kmh"] == 310.0),
         "dynamic_factor_at_310": next(r["dynamic_factor"] for r in rows if r["speed_kmh"] == 310.0),
         "peak_unloading": max(r["unloading_rate"] for r in rows),
         "static_deflection_m": rows[0]["static_deflection_m"]} for label, rows in table]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="report", description=__doc__)
    ap.add_argument("--out", default="docs", help="folder for validation.md (figures go to OUT/validation/)")
    ap.add_argument("--workers", type=positive_int, default=None, help="local processes (default: one per core)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    fig_dir = out / "validation"
    fig_dir.mkdir(parents=True, exist_ok=True)
    numbers: dict[str, Any] = {"paper": PAPER}
    for name, step in (("verification", lambda: verification(fig_dir, numbers)),
                       ("convergence", lambda: convergence(fig_dir, numbers, args.workers)),
                       ("modes and vehicle", lambda: vehicle_and_modes(numbers, args.workers)),
                       ("worked example", lambda: worked_example(fig_dir, numbers)),
                       ("single span", lambda: single_span(fig_dir, numbers, args.workers)),
                       ("two span", lambda: two_span(fig_dir, numbers)),
                       ("sensitivity", lambda: sensitivity(numbers, args.workers))):
        print(f"report: {name} ...", file=sys.stderr, flush=True)
        step()
    write_atomic(fig_dir / "numbers.json", json.dumps(numbers, indent=2, default=float))
    write_atomic(out / "validation.md", render(numbers))
    print(f"report: wrote {out / 'validation.md'} and {fig_dir}/", file=sys.stderr)
    return ExitCode.OK


if __name__ == "__main__":
    sys.exit(main())
