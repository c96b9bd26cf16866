#!/usr/bin/env python3
"""Speed and verification of the EN 1991-2 assessment; writes docs/validation_en1991.md.

- The full HSLM-A1..A10 assessment of config/hslm_20m.yaml (20 m simply supported span), 140-420 km/h
  in 5 km/h steps (570 passages), through the `assess` tool on all cores: median wall time over REPEATS,
  target <= 300 s. Baseline measured in the same run: one passage of the full FE core (Newmark, every
  deck mode) on the same bare deck, against one passage of the modal model.
- The verification numbers of docs/validation_en1991.md: the modal model against the independent
  sine-series reference (model/closed_form.py) and against the FE core (deflection, acceleration, end
  rotation), the FE core's end rotation against the static closed form, LM71 against its closed form, the
  resonance speed check, and the assessment's sign-off table. Nothing on that page is typed by hand.
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from targets import state  # benchmarks/targets.py: the script's folder is on sys.path

from trainbridge_ros import api
from trainbridge_ros.model import en1991, lm71, modal
from trainbridge_ros.model.closed_form import (
    lm71_midspan_deflection,
    moving_loads_midspan_series,
    simply_supported_end_slope,
)
from trainbridge_ros.model.consist import axle_loads, load_catalogue
from trainbridge_ros.model.system import build_system
from trainbridge_ros.tools import assess

REPEATS = 3
ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
FIG = DOCS / "validation" / "en1991_envelope_deck_acceleration.png"
LM71_FIG = DOCS / "validation" / "en1991_lm71_deflection.png"
SLOW_SPEED_PARAMETER = 0.004  # v / (2 f1 L) of the quasi-static end-rotation check
KMH = 1 / 3.6
FULL = ["--config", "hslm_20m", "--trains", "hslm_a", "--max-line-speed-kmh", "350", "--step-kmh", "5",
        "--fine-step-kmh", "0"]


def deck() -> tuple[api.Scenario, modal.DeckModes]:
    sc = api.load("hslm_20m")
    f = modal.deck_modes(sc, np.inf).frequencies_hz
    return sc, modal.deck_modes(sc, en1991.acceleration_cutoff_hz(f[0], f[2]))


def verify_against_series(sc: api.Scenario, dm: modal.DeckModes) -> dict[str, float]:
    """HSLM-A1 at n0 D: modal model against the sine-series reference, midspan histories."""
    off, loads = axle_loads([load_catalogue().vehicles["hslm_a1"]])
    v = dm.omega[0] / (2 * np.pi) * 18.0
    p = modal.passage(dm, off, loads, v, 5.0)
    every = 10
    ei = sc["bridge.youngs_modulus_pa"] * sc["bridge.second_moment_m4"]
    defl, acc = moving_loads_midspan_series(p.t[::every], off, loads, v, sc["bridge.span_lengths_m"][0], ei,
                                            sc["bridge.mass_per_length_kg_per_m"], sc["bridge.damping_ratio"],
                                            len(dm.omega))
    mid = len(dm.structure.deck_x) // 2
    return {"speed_kmh": v / KMH, "peak_deflection_m": float(np.abs(defl).max()),
            "peak_acceleration_ms2": float(np.abs(acc).max()),
            "deflection_error": float(np.abs(p.deflection[::every, mid] - defl).max() / np.abs(defl).max()),
            "acceleration_error": float(np.abs(p.acceleration[::every, mid] - acc).max() / np.abs(acc).max())}


def verify_against_fe(sc: api.Scenario, dm: modal.DeckModes) -> dict[str, float]:
    """HSLM-A1 at n0 D: modal model against the FE core (all modes) on the same bare deck, and the timing."""
    dt = 2e-4
    run = sc.with_overrides({"train.speed_kmh": float(dm.omega[0] / (2 * np.pi) * 18.0 / KMH),
                             "solver.time_step_s": dt})
    system = build_system(run)
    t0 = time.perf_counter()
    res = api.run(run)
    fe_wall = time.perf_counter() - t0
    walls = []
    for _ in range(5):
        t0 = time.perf_counter()
        p = modal.passage(dm, system.vehicle.wheel_offsets, system.vehicle.static_loads, system.speed,
                          run["train.run_out_m"])
        walls.append(time.perf_counter() - t0)
    fe_acc_modes = float(np.abs(modal.retained_part(dm, res.deck_acceleration)).max())
    fe_acc_all = float(np.abs(res.deck_acceleration).max())
    return {"dt_s": dt, "fe_wall_s": fe_wall, "modal_wall_s": statistics.median(walls),
            "fe_max_deflection_m": float(np.abs(res.deck_deflection).max()),
            "modal_max_deflection_m": p.max_deflection_m,
            "fe_acc_retained_modes_ms2": fe_acc_modes, "fe_acc_all_modes_ms2": fe_acc_all,
            "modal_acc_ms2": p.max_acceleration_ms2, "fe_end_rotation_rad": float(res.metrics["max_end_rotation_rad"]),
            "modal_end_rotation_rad": p.max_end_rotation_rad}


def end_rotation_check() -> dict[str, float]:
    """A slow 100 kN force over the paper's bare 6.57 m span: the FE core's running-extreme end rotation
    against the static closed form at its worst position."""
    force = 100e3
    sc = api.load("single_span", {"track.enabled": False, "train.n_cars": 1, "train.initial_gap_m": 0.0,
                                  "train.run_out_m": 0.0, "bridge.damping_model": "none",
                                  "train.vehicle": "moving_force", "moving_force.force_n": force})
    length = sc["bridge.span_lengths_m"][0]
    ei = sc["bridge.youngs_modulus_pa"] * sc["bridge.second_moment_m4"]
    f1 = np.pi / (2 * length**2) * np.sqrt(ei / sc["bridge.mass_per_length_kg_per_m"])
    speed = SLOW_SPEED_PARAMETER * 2 * f1 * length
    res = api.run(sc.with_overrides({"train.speed_kmh": speed / KMH, "solver.time_step_s": 1e-3}))
    exact = float(simply_supported_end_slope(force, np.linspace(0, length, 20001), length, ei).max())
    return {"length_m": length, "speed_kmh": speed / KMH, "exact_rad": exact,
            "fe_rad": float(res.metrics["max_end_rotation_rad"])}


def lm71_check(sc: api.Scenario) -> dict[str, float]:
    """LM71 on the example's 20 m span: model/lm71.py against the closed form with LM71 centred."""
    d = lm71.lm71_deflection(lm71.bare_deck(sc))
    exact = lm71_midspan_deflection(sc["bridge.span_lengths_m"][0],
                                    sc["bridge.youngs_modulus_pa"] * sc["bridge.second_moment_m4"])
    return {"model_m": d.max_deflection_m, "exact_m": exact, "x_m": d.x_m}


def resonance_check(dm: modal.DeckModes) -> dict[str, float]:
    off, loads = axle_loads([load_catalogue().vehicles["hslm_a1"]])
    speeds = np.arange(290.0, 360.01, 5.0)
    peaks = [modal.passage(dm, off, loads, s * KMH, 5.0).max_acceleration_ms2 for s in speeds]
    return {"n0_d_kmh": float(dm.omega[0] / (2 * np.pi) * 18.0 / KMH),
            "peak_speed_kmh": float(speeds[int(np.argmax(peaks))]), "step_kmh": 5.0}


def full_assessment() -> tuple[list[float], dict]:
    walls, doc = [], {}
    for i in range(REPEATS):
        out = Path(tempfile.mkdtemp(prefix="bench_assess_"))
        t0 = time.perf_counter()
        code = assess.main([*FULL, "--out", str(out)])
        walls.append(time.perf_counter() - t0)
        if code != 0:
            sys.exit(f"bench_assess: assess exited {code}")
        doc = json.loads((out / "assessment.json").read_text())
        if i == REPEATS - 1:
            shutil.copy(out / "envelope_deck_acceleration.png", FIG)
            shutil.copy(out / "lm71_deflection.png", LM71_FIG)
        shutil.rmtree(out)
    return walls, doc


def page(series: dict, fe: dict, res: dict, walls: list[float], doc: dict, rot: dict, lm: dict) -> str:
    b = doc["bridge"]
    n_pass = len(doc["passages"])
    wall = statistics.median(walls)
    lines = [
        "# EN 1991-2 dynamic assessment: verification and speed", "",
        "Written by `benchmarks/bench_assess.py` (do not edit by hand). Scenario `config/hslm_20m.yaml`: a 20 m "
        f"simply supported steel-composite deck chosen for the example (n0 = {b['n0_hz']:.3f} Hz, 20 t/m, "
        f"{100 * b['damping_ratios'][0]:.1f} % damping), not a real bridge.", "",
        "## What is checked and how", "",
        "- Code formulas (`test/test_en1991.py`): Φ2/Φ3 (EN 1991-2 Eq. 6.4/6.5 and their bounds), the "
        "determinant length (Table 6.2), the Fig. 6.10 n0 limits and the Fig. 6.9 decision, resonance speeds "
        "n0·D/i, the speed series of §6.4.6.2, the acceleration cut-off max(30 Hz, 1.5 f1, f3) and limits "
        "(EN 1990 A2.4.4.2.1), Table 6.6 damping, the comfort levels of Table A2.9.",
        "- HSLM-A (`test/test_consist.py`): for each of A1..A10 the axle count 2N + 14, the loads P, the total "
        "load, the power-car spacings 3 / 11 / 3 m, the articulated bogie spacing d and the regular spacing D "
        "against Table E.1. The Table E.1 values and the Fig. E.1 end-car geometry were entered from the "
        "standard as recalled, not from a copy found with the search tools: check them against the printed "
        "annex before a sign-off (notes in `config/trains/hslm_a.yaml`).",
        "- Deck end rotation (`test/test_en1991_rotation.py`, `test/test_en1991_modal.py`): the FE core takes "
        "the largest |slope| of the first and last deck node on every time step (a running extreme, like the "
        "deflection peak), so trains of multibody cars get the check too; see the two tables below.",
        "- LM71 deflection (`test/test_en1991_lm71.py`): the static LM71 envelope of `model/lm71.py` against "
        "the closed form of a simply supported span, and on a two-span deck against a direct solve with the "
        "80 kN/m left off the span it would lift.",
        "- Published HSLM benchmark for a simply supported beam: none was found. Searched (the search tools "
        "of this project, corpora docs, pages and code) for ERRI D214 RP9 examples, HSLM-A peak acceleration "
        "against speed for a simply supported span, and the Goicolea/Domínguez (UPM) and Arvidsson/Andersson "
        "(KTH report 165, 2017) studies; the stored texts found give abstracts and introductions only, no "
        "span, n0, ζ, mass and peak acceleration that could be rerun here. So no comparison is made; the "
        "modal model stands on the independent sine-series reference and the FE core below.", "",
        "## The modal model against an independent reference", "",
        f"HSLM-A1 at v = n0·D = {series['speed_kmh']:.1f} km/h (resonance), midspan: the modal model of "
        "`model/modal.py` (FE deck modes up to the cut-off, exact step integration, higher modes "
        "quasi-static) against closed-form sine modes integrated by adaptive RK45 plus the quasi-static "
        "series of modes up to 199 (`model/closed_form.py`).", "",
        "| quantity | reference peak | largest difference over the passage |", "|---|---|---|",
        f"| deflection | {1e3 * series['peak_deflection_m']:.3f} mm | "
        f"{100 * series['deflection_error']:.3f} % of peak |",
        f"| acceleration (modes ≤ {b['cutoff_hz']:.1f} Hz) | {series['peak_acceleration_ms2']:.3f} m/s² | "
        f"{100 * series['acceleration_error']:.3f} % of peak |", "",
        "## The modal model against the full FE core", "",
        f"Same passage, the FE core (Newmark average acceleration, dt = {fe['dt_s']:g} s, every deck mode, no "
        "rail) on the same deck mesh:", "",
        "| quantity | FE core | modal model | difference |", "|---|---|---|---|",
        f"| max deck deflection | {1e3 * fe['fe_max_deflection_m']:.3f} mm | "
        f"{1e3 * fe['modal_max_deflection_m']:.3f} mm | "
        f"{100 * (fe['modal_max_deflection_m'] / fe['fe_max_deflection_m'] - 1):+.3f} % |",
        f"| peak deck acceleration, retained modes | {fe['fe_acc_retained_modes_ms2']:.3f} m/s² | "
        f"{fe['modal_acc_ms2']:.3f} m/s² | "
        f"{100 * (fe['modal_acc_ms2'] / fe['fe_acc_retained_modes_ms2'] - 1):+.3f} % |",
        f"| peak deck acceleration, all modes (unfiltered) | {fe['fe_acc_all_modes_ms2']:.3f} m/s² | – | – |", "",
        "The FE acceleration is restricted to the retained modes by a least-squares fit of their shapes at the "
        "deck nodes; the unfiltered FE peak shows what the higher modes add (EN 1990 A2.4.4.2.1 excludes them).",
        "",
        "Deck end rotation of the same passage: FE core (running extreme over every step) "
        f"{1e3 * fe['fe_end_rotation_rad']:.4f} mrad, modal model {1e3 * fe['modal_end_rotation_rad']:.4f} mrad "
        f"({100 * (fe['modal_end_rotation_rad'] / fe['fe_end_rotation_rad'] - 1):+.3f} %).", "",
        "## Static checks against closed forms", "",
        "| quantity | closed form | model | difference |", "|---|---|---|---|",
        f"| end rotation, 100 kN at {rot['speed_kmh']:.2f} km/h (v / 2 f1 L = {SLOW_SPEED_PARAMETER:g}) over the "
        f"bare {rot['length_m']:g} m span: P L² / (9√3 EI) | {1e3 * rot['exact_rad']:.4f} mrad | "
        f"{1e3 * rot['fe_rad']:.4f} mrad (FE core) | {100 * (rot['fe_rad'] / rot['exact_rad'] - 1):+.3f} % |",
        f"| LM71 deflection of the 20 m span, centred | {1e3 * lm['exact_m']:.4f} mm | {1e3 * lm['model_m']:.4f} "
        f"mm at x = {lm['x_m']:g} m | {100 * (lm['model_m'] / lm['exact_m'] - 1):+.5f} % |", "",
        "The end-rotation difference is the small dynamic part left at that speed (it grows with the speed "
        "parameter); the LM71 difference is the 0.02 m placement grid.", "",
        f"Resonance: over 290–360 km/h in 5 km/h steps the HSLM-A1 acceleration peak is at "
        f"{res['peak_speed_kmh']:g} km/h, n0·D = {res['n0_d_kmh']:.1f} km/h (`test/test_en1991_modal.py`).", "",
        "## Speed", "",
        f"Full assessment, HSLM-A1..A10, {n_pass} passages (140–420 km/h in 5 km/h steps), `assess` on "
        f"{os.cpu_count()} processes: median {wall:.1f} s over {len(walls)} runs (min {min(walls):.1f}, max "
        f"{max(walls):.1f}); target ≤ 300 s. One passage: modal model {1e3 * fe['modal_wall_s']:.0f} ms, FE core "
        f"{fe['fe_wall_s']:.1f} s ({fe['fe_wall_s'] / fe['modal_wall_s']:.0f}× slower; the whole assessment "
        f"with it would take about {n_pass * fe['fe_wall_s'] / 60 / (os.cpu_count() or 1):.0f} min on these "
        "cores).", "",
        "## The example's sign-off table", "",
        f"Overall: **{doc['overall']}** (V = {doc['max_line_speed_kmh']:g} km/h).", "",
        "| Criterion | Limit | Worst value | Train | Speed [km/h] | Margin | Result |", "|---|---|---|---|---|---|---|"]
    for c in doc["checks"]:
        if c["status"] == "N/A":
            lines.append(f"| {c['criterion']} | – | – | – | – | – | N/A: {c['why']} |")
        else:
            speed = "–" if c["speed_kmh"] is None else f"{c['speed_kmh']:g}"
            lines.append(f"| {c['criterion']} | {c['limit']:.4g} | {c['value']:.4g} | {c['train']} | "
                         f"{speed} | {100 * c['margin']:.1f} % | {c['status']} |")
    lines += ["", f"![deck acceleration envelope](validation/{FIG.name})", "",
              f"![LM71 deflection along the deck](validation/{LM71_FIG.name})", ""]
    return "\n".join(lines)


def main() -> None:
    sc, dm = deck()
    series = verify_against_series(sc, dm)
    fe = verify_against_fe(sc, dm)
    res = resonance_check(dm)
    rot = end_rotation_check()
    lm = lm71_check(sc)
    walls, doc = full_assessment()
    print(f"assess HSLM-A1..A10, {len(doc['passages'])} passages: median {statistics.median(walls):.1f} s "
          f"(min {min(walls):.1f}, max {max(walls):.1f}) over {len(walls)} runs on {os.cpu_count()} processes "
          "(target <= 300 s)")
    state("assess: HSLM-A1..A10 full assessment <= 300 s", f"{statistics.median(walls):.1f} s",
          statistics.median(walls) <= 300)
    print(f"  one passage: modal {1e3 * fe['modal_wall_s']:.0f} ms, FE core {fe['fe_wall_s']:.1f} s "
          f"-> {fe['fe_wall_s'] / fe['modal_wall_s']:.0f}x")
    print(f"  modal vs sine series: deflection {100 * series['deflection_error']:.3f} %, acceleration "
          f"{100 * series['acceleration_error']:.3f} %; vs FE core: deflection "
          f"{100 * (fe['modal_max_deflection_m'] / fe['fe_max_deflection_m'] - 1):+.3f} %, acceleration "
          f"{100 * (fe['modal_acc_ms2'] / fe['fe_acc_retained_modes_ms2'] - 1):+.3f} %")
    print(f"  end rotation: FE {100 * (rot['fe_rad'] / rot['exact_rad'] - 1):+.3f} % against the closed form, "
          f"modal {100 * (fe['modal_end_rotation_rad'] / fe['fe_end_rotation_rad'] - 1):+.3f} % against FE; "
          f"LM71 {100 * (lm['model_m'] / lm['exact_m'] - 1):+.5f} % against the closed form")
    (DOCS / "validation_en1991.md").write_text(page(series, fe, res, walls, doc, rot, lm))
    print(f"  wrote {DOCS / 'validation_en1991.md'}")


if __name__ == "__main__":
    main()
