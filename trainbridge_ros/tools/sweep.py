"""`sweep`: run the monolithic solver over a range of speeds; write CSV, JSON and plots."""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from .. import api
from ..model.errors import ConfigError, SolverError
from ..model.metrics import rissb_verdict
from ..model.scenario import parse_value
from .plots import speed_curves, time_histories
from .progress import Progress

CSV_COLUMNS = ["speed_kmh", "impact_factor", "dynamic_factor", "unloading_rate", "max_deflection_m",
               "static_deflection_m", "max_wheel_load_n", "min_wheel_load_n", "max_deck_accel_ms2"]


def parse_speeds(text: str) -> list[float]:
    """'310', '20:400:10' (start:stop:step, stop included) or '80,200,310'."""
    try:
        if ":" in text:
            start, stop, step = (float(x) for x in text.split(":"))
            if step <= 0 or stop < start:
                raise ValueError
            return [float(v) for v in np.round(np.arange(start, stop + step / 2, step), 9)]
        return [float(x) for x in text.split(",")]
    except ValueError as exc:
        raise ConfigError("--speeds", text, "a speed, start:stop:step with step > 0, or a comma list") from exc


def summarize(sc: api.Scenario, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The summary.json content."""
    bs = api.bridge_summary(sc)
    out: dict[str, Any] = {"scenario": sc["scenario.name"], "source": sc.source, **bs}
    for key in ("impact_factor", "dynamic_factor", "unloading_rate", "max_deflection_m", "max_deck_accel_ms2"):
        best = max(rows, key=lambda r: r[key])
        out[f"peak_{key}"] = best[key]
        out[f"peak_{key}_speed_kmh"] = best["speed_kmh"]
    out["critical_speed_sweep_kmh"] = out["peak_max_deflection_m_speed_kmh"]
    out["static_deflection_m"] = rows[0]["static_deflection_m"]
    limit = sc["metrics.unloading_limit"]
    out["rissb_limit"] = limit
    out["rissb_verdict"] = rissb_verdict(out["peak_unloading_rate"], limit)
    out["speeds_over_limit_kmh"] = [r["speed_kmh"] for r in rows if r["unloading_rate"] >= limit]
    return out


def write_single(sc: api.Scenario, out: Path) -> dict[str, Any]:
    """One speed: the metrics row plus time histories (NPZ) and Figs 5–6 style plots."""
    speed = sc["train.speed_kmh"]
    bar = Progress(f"{speed:g} km/h", 100)
    res = api.run(sc, progress=lambda f: bar(int(round(100 * f))))
    np.savez_compressed(out / "time_history.npz", t=res.t, deck_x=res.deck_x, deck_deflection=res.deck_deflection,
                        deck_acceleration=res.deck_acceleration, wheel_loads=res.wheel_loads,
                        rail_deflection=res.rail_deflection, body_acceleration=res.body_acceleration,
                        wheel_x=res.wheel_x, static_loads=res.static_loads,
                        static_deck_envelope=res.static_deck_envelope, wheel_names=np.array(res.wheel_names))
    time_histories(res, out, speed)
    return res.metrics


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="sweep", description=__doc__)
    ap.add_argument("--config", default="single_span", help="scenario params file or shipped name")
    ap.add_argument("--speeds", default="20:400:10", help="km/h: 310 | 20:400:10 | 80,200,310")
    ap.add_argument("--out", default="results/sweep", help="output folder")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a scenario value, e.g. --set solver.time_step_s=5e-5")
    ap.add_argument("--workers", type=int, default=None, help="processes (default: one per core)")
    args = ap.parse_args(argv)
    try:
        speeds = parse_speeds(args.speeds)
        sc = api.load(args.config, parse_overrides(args.set))
        for s in speeds:
            sc.with_overrides({"train.speed_kmh": s})
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        if len(speeds) == 1:
            rows = [write_single(sc.with_overrides({"train.speed_kmh": speeds[0]}), out)]
        else:
            rows = api.sweep(sc, speeds, workers=args.workers, progress=Progress("sweep", len(speeds)))
    except (ConfigError, FileNotFoundError, SolverError) as exc:
        print(f"sweep: error: {exc}", file=sys.stderr)
        return 2
    with open(out / "sweep.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=CSV_COLUMNS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    summary = summarize(sc, rows)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    if len(rows) > 1:
        speed_curves(rows, out, sc["metrics.unloading_limit"])
    print_headline(summary, rows, out)
    return 0


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """KEY=VALUE pairs, values parsed as YAML scalars/lists (so 5e-5, true, [1, 2] work)."""


    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise ConfigError("--set", item, "KEY=VALUE")
        out[key.strip()] = parse_value(value)
    return out


def print_headline(summary: dict[str, Any], rows: list[dict[str, Any]], out: Path) -> None:
    """The numbers a bridge engineer reads first."""
    print(f"scenario {summary['scenario']}: f1 = {summary['f1_closed_form_hz']:.3f} Hz (Eq. 8), "
          f"{summary['f1_fe_hz']:.3f} Hz (FE deck)")
    v_cr = summary["critical_speed_eq9_kmh"].get("adjacent_bogies")
    if v_cr:
        print(f"  critical speed Eq. 9 (d = adjacent bogies): {v_cr:.1f} km/h")
    if len(rows) == 1:
        r = rows[0]
        print(f"  at {r['speed_kmh']:g} km/h: impact factor {r['impact_factor']:.3f} "
              f"(max {1e3 * r['max_deflection_m']:.2f} mm over static {1e3 * r['static_deflection_m']:.2f} mm), "
              f"dynamic factor {r['dynamic_factor']:.3f}, unloading {100 * r['unloading_rate']:.1f} % "
              f"-> RISSB {summary['rissb_verdict']}")
    else:
        s = summary
        print(f"  peak impact factor {s['peak_impact_factor']:.3f} at {s['peak_impact_factor_speed_kmh']:g} km/h; "
              f"peak dynamic factor {s['peak_dynamic_factor']:.3f} at {s['peak_dynamic_factor_speed_kmh']:g} km/h; "
              f"peak unloading {100 * s['peak_unloading_rate']:.1f} % -> RISSB {s['rissb_verdict']}")
    print(f"  wrote {out}/sweep.csv, summary.json and plots")


if __name__ == "__main__":
    sys.exit(main())
