"""docs/validation.md from the numbers the report run produced (so text and numbers cannot drift)."""

from __future__ import annotations

from typing import Any


def pct(a: float, b: float) -> str:
    return f"{100 * (a - b) / b:+.0f} %"


def case(n: dict[str, Any], prefix: str) -> dict[str, Any]:
    """The sensitivity case whose label starts with prefix."""
    return next(c for c in n["sensitivity"] if c["case"].startswith(prefix))


def headline_rows(n: dict[str, Any]) -> list[tuple[str, str, str, str, str]]:
    """(quantity, paper, ours, difference, reason) for every number the paper states."""
    p, s, t, m = n["paper"], n["single_span"], n["two_span"], n["modes"]
    half, both = case(n, "half car per girder (load"), case(n, "half car per girder with")
    h310 = s["histories"]["310.0"]
    vcr = s["critical_speed_eq9_kmh"]
    return [
        ("f_n0, Eq. 8 [Hz]", f"{p['f1_hz']:.3f}", f"{s['f1_closed_form_hz']:.3f} (FE deck {s['f1_fe_hz']:.3f})",
         pct(s["f1_fe_hz"], p["f1_hz"]), "agrees"),
        ("V_cr by Eq. 9, d = 2 x 3.955 m [km/h]", f"{p['v_cr_eq9_kmh']:.0f}", f"{vcr['adjacent_bogies']:.1f}",
         pct(vcr["adjacent_bogies"], p["v_cr_eq9_kmh"]), "agrees (same formula; the paper rounds)"),
        ("V_cr by Eq. 9, d = wheelbase / car length [km/h]", "(discussed, not computed)",
         f"{vcr['wheelbase']:.1f} / {vcr['car_length']:.0f}", "", "neither is near the simulated peak: the paper's "
         "argument for d = adjacent bogies holds"),
        ("V_cr by simulation (peak deflection) [km/h]", f"{p['peak_if_speed_kmh']:.0f}",
         f"{s['peak_deflection_speed_kmh']:.0f}", pct(s["peak_deflection_speed_kmh"], p["peak_if_speed_kmh"]),
         f"Eq. 9 uses the bare span's f1. The rail and its pads *raise* the first deck mode to "
         f"{m['f1_coupled_hz']:.2f} Hz (whole structure, deck {100 * m['deck_share']:.0f} % of its modal mass; "
         f"Eq. 9 with it: {m['eq9_with_coupled_f1_kmh']:.0f} km/h). What pulls the peak below is the vehicle: "
         "with bodies and bogies decoupled (primary springs 1 kN/m) the peak moves to "
         f"{m['decoupled_peak_deflection_speed_kmh']:.0f} km/h; the rest is the unsprung wheelsets' mass"),
        ("peak impact factor (own static basis)", f"about {p['peak_if']:.1f} at {p['peak_if_speed_kmh']:.0f} km/h",
         f"{s['peak_impact_factor']:.2f} at {s['peak_impact_factor_speed_kmh']:.0f} km/h",
         pct(s["peak_impact_factor"], p["peak_if"]), "static reference of this model with rail (see below); "
         f"half a car per girder gives {half['peak_impact_factor']:.2f} (sensitivity)"),
        ("peak impact factor on the paper's printed 4.26 mm", f"about {p['peak_if']:.1f}",
         f"{s['peak_impact_factor_paper_basis']:.2f}", "", "full car on the girder deflects more than 4.26 mm even "
         "statically; only for laying the curve over Fig. 7"),
        ("peak dynamic factor", f"{p['peak_df']:.2f} at {p['peak_df_speed_kmh']:.0f} km/h",
         f"{s['peak_dynamic_factor']:.2f} at {s['peak_dynamic_factor_speed_kmh']:.0f} km/h",
         pct(s["peak_dynamic_factor"], p["peak_df"]), "same speed, far larger: wheels lose contact (below) and "
         "land again hard; single-point Hertz contact on a lumped rail, where Gensys has three-point contact "
         "with profiles, creep and its own track model"),
        ("unloading rate at V_cr", f"{100 * p['unloading_at_vcr']:.1f} %", f"{100 * s['unloading_at_310']:.1f} %",
         "", f"contact is lost at the bridge entry from {s['first_speed_over_limit_kmh']:g} km/h up (over the 90 % "
         "limit). Holds for each assumption of the sensitivity table changed alone, not for all together: half a "
         f"car per girder with 80 MN/m abutments gives dynamic factor {both['dynamic_factor_at_310']:.2f} and "
         f"{100 * both['unloading_at_310']:.0f} % unloading at 310 km/h; the worked example gives the probability"),
        ("static midspan deflection [mm]", f"{1e3 * p['static_printed_m']:.2f} printed; its formula gives "
         f"{1e3 * s['static_paper_formula_m']:.2f}", f"{1e3 * s['static_model_m']:.2f} (this model, full car); "
         f"bare span, one bogie: {1e3 * s['static_bare_span_bogie_m']:.2f}", "",
         "the paper's formula (fixed-fixed, half a car) and its printed value disagree by a factor "
         f"{p['static_printed_m'] / s['static_paper_formula_m']:.2f}; the printed value is closest to half a car "
         f"per girder ({1e3 * half['static_deflection_m']:.2f} mm in the sensitivity run)"),
        ("wavelength of the response at 310 km/h [m]", f"about {p['wavelength_m']:.0f}",
         f"{h310['wavelength_m']:.1f} (at {h310['frequency_hz']:.1f} Hz)", pct(h310["wavelength_m"], p["wavelength_m"]),
         "agrees: v / f1 near resonance"),
        ("two span: deflection peaks per span at 160 km/h", f"{p['two_span_peaks_per_span']}",
         " / ".join(str(k) for k in t["peaks_per_span"]), "", "one per bogie"),
        ("two span: strain 0.5 m from the pier, z = 0.25 m [microstrain]", "'equivalent' to the measured (no number)",
         f"{1e6 * t['strain_five_point_max']:.0f} (five-point), {1e6 * t['strain_element_max']:.0f} (element)", "",
         "no measured value is given; the two curvature methods differ by at most "
         f"{1e6 * t['strain_methods_max_abs_difference']:.1f} microstrain"),
    ]


def render(n: dict[str, Any]) -> str:
    s, t, v = n["single_span"], n["two_span"], n["verification"]
    out = ["# Validation report: trainbridge_ros against Sun, Cole, Spiryagin & Dhanasekar", "",
           "Generated by `python3 dev.py report` (tools/report.py); every number and figure below comes from that "
           "run, and `test/test_validation_report.py` recomputes the headline numbers and checks them against "
           "`docs/validation/numbers.json` and this page. Deflections positive downward.", "",
           "## Paper against this product", "",
           "| quantity | paper | this product | difference | reason |", "|---|---|---|---|---|"]
    out += [f"| {a} | {b} | {c} | {d} | {e} |" for a, b, c, d, e in headline_rows(n)]
    out += ["", "Impact factor (Eq. 10) uses the maximum static deck deflection **of this model** (rail, pads and "
            f"deck, train standing at the worst position: {1e3 * s['static_model_m']:.2f} mm) unless stated.", "",
            "## Single span (§4.1)", "",
            f"Sweep of {s['n_speeds']} speeds from 5 km/h to 400 km/h (10 km/h steps, 2 km/h between 270 and "
            "330 km/h); CSV: `docs/validation/single_span_sweep.csv`.", "",
            "![impact factor](validation/fig7_impact_factor.png)", "",
            "![dynamic factor](validation/fig8a_dynamic_factor.png) ![unloading](validation/fig8b_unloading_rate.png)",
            "", "Time histories at 80, 200, 310 and 380 km/h (Figs 5 and 6):", "",
            "![deflection histories](validation/fig5_deflection_histories.png)", "",
            "![wheel-load histories](validation/fig6_wheel_load_histories.png)", "",
            "| speed [km/h] | impact factor | dynamic factor | unloading | dominant f [Hz] | wavelength v/f [m] |",
            "|---|---|---|---|---|---|"]
    for speed, h in s["histories"].items():
        out.append(f"| {float(speed):g} | {h['impact_factor']:.3f} | {h['dynamic_factor']:.3f} | "
                   f"{100 * h['unloading_rate']:.1f} % | {h['frequency_hz']:.2f} | {h['wavelength_m']:.2f} |")
    out += ["", "The response wavelength is close to 8 m at every speed: below resonance the deck follows the "
            "passage of the bogie groups (v/d), at 310 km/h that rate meets f1.", "",
            "## Two span (§4.2)", "", "![two-span deflections](validation/fig10_two_span_deflections.png)", "",
            "![gauge](validation/fig11_12_two_span_gauge.png)", "",
            f"Peaks per span: {t['peaks_per_span']}; FE first frequency of the two-span deck on its 80 MN/m pier "
            f"{t['f1_fe_hz']:.2f} Hz. The soft pier moves with the deck (the pier node deflects as much as the "
            "spans), so every node shows the same four bogie peaks. Strain at x = "
            f"{t['gauge_x_m']:g} m: five-point stencil {1e6 * t['strain_five_point_min']:.1f} to "
            f"{1e6 * t['strain_five_point_max']:.1f} microstrain, element curvature "
            f"{1e6 * t['strain_element_min']:.1f} to {1e6 * t['strain_element_max']:.1f}.", "",
            "## Sensitivity to the assumptions the paper leaves open", "",
            "Sweep 250-350 km/h in 10 km/h steps for each case; one change at a time from config/single_span.yaml "
            "(the last row: two at once).",
            "", "| case | peak impact factor (speed) | peak dynamic factor | unloading at 310 km/h "
            "| static deflection [mm] |",
            "|---|---|---|---|---|"]
    for c in n["sensitivity"]:
        out.append(f"| {c['case']} | {c['peak_impact_factor']:.3f} ({c['peak_if_speed_kmh']:g}) | "
                   f"{c['peak_dynamic_factor']:.2f} | {100 * c['unloading_at_310']:.0f} % | "
                   f"{1e3 * c['static_deflection_m']:.2f} |")
    base, half, abut = n["sensitivity"][0], case(n, "half car per girder (load"), case(n, "abutment")
    both = case(n, "half car per girder with")
    alone = [c for c in n["sensitivity"] if c is not both]
    out += ["", "What moves the headline numbers most: how much of the car one girder carries (peak impact factor "
            f"{base['peak_impact_factor']:.2f} -> {half['peak_impact_factor']:.2f}), elastic abutments (impact-factor "
            f"peak at {abut['peak_if_speed_kmh']:g} km/h, dynamic factor {abut['peak_dynamic_factor']:.2f}), the "
            "rail-to-deck stiffness and the deck damping (dynamic factor). "
            + ("Changed one at a time, none of them keeps the unloading under the 90 % limit at 310 km/h. "
               if all(c["unloading_at_310"] >= 0.9 for c in alone) else "")
            + f"Two changes at once do: half a car per girder with 80 MN/m abutments gives a dynamic factor of "
            f"{both['dynamic_factor_at_310']:.2f} and {100 * both['unloading_at_310']:.0f} % unloading at 310 km/h "
            f"(peak over 250-350 km/h: {100 * both['peak_unloading']:.0f} %). So this table says what one assumption "
            "does, not what the open assumptions allow; the worked example below does. We do not tune a parameter "
            "to reach the paper's 86.4 %.", ""]
    out += convergence_section(n) + worked_example_section(n)
    out += [
            "## Assumptions (config/*.yaml, marked ASSUMED)", "",
            "- Full car on the girder (`car.load_share: 1.0`), both rails lumped (`rail.count: 2`), two wheels per "
            "contact: from the paper's static formula and docs/design.md; the alternative is in the sensitivity table.",
            "- Hertz contact for a 0.46 m wheel (Zhai's fit); the paper's three-point Gensys contact is not "
            "reproducible without its profiles.",
            "- 60E1 rail; track supports 200 MN/m every 1.25 m with 1e5 N s/m; rail to deck 200 MN/m with "
            "5e4 N s/m; rigid abutments (the single span has no pier); two-span pier damper 1e5 N s/m.",
            "- Deck Rayleigh damping 2 % in modes 1 and 2 (EN 1991-2); car-body and bogie pitch inertias of uniform "
            "bodies; start 10 m before the bridge in static equilibrium.",
            "- Meshes: 4 rail elements per 1.25 m support bay (0.3125 m; 0.164 m on the deck), the converged "
            "default of the convergence section; rail-to-deck connections every 0.657 m "
            "(`track.deck_connection_spacing_m`) whatever the deck mesh, so refining the deck does not add pads.",
            "- Deck mesh: 10 elements of 0.657 m per 6.57 m of deck (11 nodes). The paper's '11 segments each "
            "0.657 m' would be 7.23 m, longer than the span; we read it as 11 nodes (segment masses).", "",
            "## Verification of the physics core", "",
            "![moving force](validation/verification_moving_force.png)", "",
            f"Moving constant force on the bare span: FE peak amplification {v['daf_peak']:.3f} at alpha = "
            f"{v['daf_peak_alpha']:.2f} (Frýba: about 1.74 near 0.62); the midspan history is within 1 % of the "
            "static peak of the closed-form series at five speed parameters (test_moving_force.py)."]
    out += ["", "The rest of the ladder (Eq. 8 and beam statics, sprung mass against an independent modal "
            "integration, energy with damping off, deflection mesh convergence, the split scheme and the ROS graph "
            "against the monolithic solver) is in `test/` and summarised in the README.", ""]
    out += ["## EN 1991-2 dynamic assessment", "",
            "HSLM-A, the modal moving-load model of `assess` and its verification: "
            "[validation_en1991.md](validation_en1991.md) (written by benchmarks/bench_assess.py).", ""]
    return "\n".join(out)


def at_default(t: dict[str, Any]) -> float:
    """The worst difference of a reported factor from the finest, at the default value of a convergence study."""
    return t["deviation_from_finest"][str(t["default"])]


def convergence_section(n: dict[str, Any]) -> list[str]:
    """Mesh and time-step convergence of every reported factor (the default must be within 2 %)."""
    c = n["convergence"]
    out = ["## Convergence of the reported factors (mesh and time step)", "",
           "Each of rail mesh, deck mesh and time step refined alone from config/single_span.yaml; the dynamic factor "
           "(DF), the unloading rate (U), the impact factor (IF, the deck deflection's peak read at the deck's points "
           "between nodes too) and the peak deck acceleration (a, m/s²) at 80, 150, 290 and 310 km/h (above about "
           "200 km/h the unloading is 100 % whatever the mesh, so 80 and 150 km/h test it). 'Worst' is the largest "
           "difference from the finest value over these speeds and the four factors.", "",
           "![convergence](validation/convergence_wheel_load.png)", ""]
    for name, title in (("rail", "rail elements per 1.25 m support bay (`track.rail_elements_per_segment`)"),
                        ("deck", "deck elements per span (`bridge.elements_per_span`)"),
                        ("dt", "time step [s] (`solver.time_step_s`)")):
        t = c[name]
        speeds = [r["speed_kmh"] for r in t["runs"][t["values"][0]]]
        out += [f"**{title}**; default {t['default']:g}", "",
                "| value | " + " | ".join(f"DF {v:g}" for v in speeds) + " | U 80 | U 150 | "
                + " | ".join(f"IF {v:g}" for v in speeds) + " | a 310 | worst |",
                "|---|" + "---|" * (2 * len(speeds) + 4)]
        for v in t["values"]:
            rows = t["runs"][v]
            out.append(f"| {float(v):g} | " + " | ".join(f"{r['dynamic_factor']:.4f}" for r in rows) + " | "
                       + " | ".join(f"{100 * r['unloading_rate']:.2f} %" for r in rows[:2]) + " | "
                       + " | ".join(f"{r['impact_factor']:.4f}" for r in rows)
                       + f" | {rows[-1]['max_deck_accel_ms2']:.1f} | {100 * t['deviation_from_finest'][v]:.2f} % |")
        out.append("")
    loss = c["first_contact_loss_310"]
    rail = c["rail"]
    coarse = rail["values"][0]
    out += ["First loss of contact at 310 km/h (wheel, x from the bridge start): " + "; ".join(
        f"{float(v):g} per bay: " + (f"{x['wheel']} at {x['x_from_bridge_start_m']:+.2f} m" if x else "none")
        for v, x in loss.items()) + ".", "",
        f"One rail element per bay (the former default) is {100 * rail['deviation_from_finest'][coarse]:.1f} % off "
        "on the wheel-load factors and puts the first loss of contact at the other end of the span; the default is "
        f"now {rail['default']:g} per bay ({100 * at_default(rail):.2f} % from {float(rail['values'][-1]):g} per "
        "bay). The deck mesh (with the rail-to-deck connections kept every 0.657 m) and the time step are converged "
        f"at their defaults ({100 * at_default(c['deck']):.2f} % and {100 * at_default(c['dt']):.2f} %).", ""]
    return out


def worked_example_section(n: dict[str, Any]) -> list[str]:
    """The open assumptions as distributions: the probability of exceeding the RISSB limit and the ranks."""
    st = n["study"]
    out = ["## The open assumptions as a probability (worked example)", "",
           f"`study --spec {st['spec']} --out DIR` draws the inputs the paper leaves open from the distributions "
           "stated (and justified, one by one) in that file: load share (whole or half car per girder, 50/50), "
           "abutment stiffness (log-normal, 80 MN/m to 1.1 GN/m between the 5 % and 95 % quantiles), rail-to-deck "
           "and track support stiffness (log-normal around the paper's 200 MN/m), rail-pad, track-support and deck "
           "damping, and primary damping. Sampling: " + st["method"].replace("_", " ") + f"; "
           f"{st['cases_ok']} cases ran ({st['cases_failed']} failed) of the {st['cases_in_spec']} in the spec; "
           "results and every case in `docs/validation/study_open_assumptions/`.", ""]
    for s in st["speeds"]:
        if "exceedance" not in s:
            continue
        e, q, ref = s["exceedance"], s["percentiles"], s.get("references", {})
        out += [f"At {s['speed_kmh']:g} km/h: **P(unloading >= {100 * st['limit']:.0f} %) = {100 * e['p']:.1f} %** "
                f"({e['k']} of {e['n']} draws; 95 % Wilson band {100 * e['low']:.1f} to {100 * e['high']:.1f} %).", "",
                "| factor | 5 % | 25 % | median | 75 % | 95 % |", "|---|---|---|---|---|---|"]
        for metric in ("impact_factor", "dynamic_factor", "unloading_rate"):
            scale, unit = (100, " %") if metric == "unloading_rate" else (1, "")
            cells = [f"{scale * q[metric][k]:.{1 if scale == 100 else 2}f}{unit}" for k in ("p5", "p25", "p50", "p75",
                                                                                           "p95")]
            out.append(f"| {metric.replace('_', ' ')} | " + " | ".join(cells) + " |")
        out.append("")
        for metric, r in ref.items():
            value = f"{100 * r['value']:.1f} %" if metric == "unloading_rate" else f"{r['value']:g}"
            out.append(f"- The paper's {metric.replace('_', ' ')} of {value} lies above {100 * r['below']:.0f} % "
                       f"of the draws ({100 * r['at_or_below']:.0f} % are at or below it).")
        sens = s["sensitivity"]
        if st["sensitivity_method"] == "rank":
            for metric in ("dynamic_factor", "unloading_rate"):
                rho = {k: v for k, v in (sens.get(metric) or {}).items() if v}
                top = sorted(rho.items(), key=lambda kv: -abs(kv[1]["rho"]))[:3]
                out.append(f"- Spearman rank correlation with the {metric.replace('_', ' ')}: " + ", ".join(
                    f"{k} {v['rho']:+.2f}" for k, v in top) + " (the three strongest).")
        out += ["", "![exceedance](validation/study_open_assumptions/exceedance.png)",
                "![dynamic factor](validation/study_open_assumptions/percentiles_dynamic_factor.png) "
                "![unloading](validation/study_open_assumptions/percentiles_unloading_rate.png)",
                "![sensitivity](validation/study_open_assumptions/sensitivity_unloading_rate.png) "
                "![sensitivity](validation/study_open_assumptions/sensitivity_dynamic_factor.png)", ""]
    return out
