"""`identify`: speed, axle-group, axle and car loads of a recorded passage by B-WIM on the twin's bridge.

Writes DIR/identify.json (estimates with 95 % intervals, fit residual, how the lines were obtained),
DIR/identify.png (measured and fitted strain per gauge) and DIR/loads.png (group loads against nominal).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from .. import api
from ..api import parse_overrides
from ..atomic_files import write_atomic
from ..identify import IdentificationError, LineSource, calibration_lines, gauge_layout, identify_recording
from ..measured.bags import read_strain
from ..measured.recording import MeasuredDataError
from ..model.errors import ConfigError, SolverError
from .arguments import positive_int
from .exit_codes import ExitCode
from .plots import load_bars, strain_overlay

PROG = "identify"
T = TypeVar("T")


def lowpass_hz(text: str) -> float:
    value = float(text)
    if not 0.0 < value <= 200.0:
        raise argparse.ArgumentTypeError(f"{text}: a cut-off in (0, 200] Hz")
    return value


def guarded(prog: str, work: Callable[[], T]) -> tuple[T | None, int]:
    """(result, 0), or (None, exit code) after the message: 1 when the data do not support it, 2 when they are
    unusable (dropouts), 130 on Ctrl-C."""
    try:
        return work(), ExitCode.OK
    except (IdentificationError, ConfigError, SolverError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return None, ExitCode.FAILED
    except MeasuredDataError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return None, ExitCode.BAD_INPUT
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return None, ExitCode.INTERRUPTED


def passage_parser(prog: str, doc: str, scenario_help: str) -> argparse.ArgumentParser:
    """The arguments identify and calibrate share: the passage, the scenario, the train's cars, the filter."""
    ap = argparse.ArgumentParser(prog=prog, description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--measured", required=True, help="strain bag of one passage (import_strain writes one)")
    ap.add_argument("--measured-topic", help="topic in the bag (default: its only strain-like topic)")
    ap.add_argument("--scenario", required=True, help=scenario_help)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override")
    ap.add_argument("--cars", type=positive_int, help="cars of the scenario's type in the train (default: from the "
                    "bogie peaks)")
    ap.add_argument("--lowpass", type=lowpass_hz, default=20.0, help="zero-phase low-pass of data and model [Hz]")
    ap.add_argument("--out", required=True, help="output folder")
    return ap


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = passage_parser(PROG, __doc__, "the bridge (and nominal train) as a scenario: name or path")
    ap.add_argument("--lines", choices=[s.value for s in LineSource if s is not LineSource.CALIBRATION],
                    default=LineSource.TWIN.value, help="influence lines of the final fit: 'twin' (default: fitted "
                    "to the twin's passage at the identified speed) or 'static' (quasi-static unit load)")
    ap.add_argument("--calibration-measured", metavar="BAG", help="a recorded passage of a known train: its lines "
                    "are used instead (needs --calibration-train)")
    ap.add_argument("--calibration-train", metavar="SCENARIO", help="the known train of --calibration-measured")
    a = ap.parse_args(argv)
    if bool(a.calibration_measured) != bool(a.calibration_train):
        ap.error("--calibration-measured and --calibration-train go together")
    return a


def main(argv: list[str] | None = None) -> int:
    a = parse_args(argv)
    try:
        rec = read_strain(a.measured, a.measured_topic)
        sc = api.load(a.scenario, parse_overrides(a.set))
        gauge_layout(sc, rec.names, rec.positions_m, rec.z_m)
        cal = None
        if a.calibration_measured:
            cal = calibration_lines(read_strain(a.calibration_measured), api.load(a.calibration_train),
                                    a.lowpass)
    except (MeasuredDataError, ConfigError, FileNotFoundError, IdentificationError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    source = LineSource.CALIBRATION if cal is not None else LineSource(a.lines)
    result, code = guarded(PROG, lambda: identify_recording(rec, sc, a.cars, source, a.lowpass, cal))
    if result is None:
        return code
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    summary = result.summary()
    summary.update(measured=str(a.measured), scenario=sc.source, channels=list(result.fit.data.names))
    write_atomic(out / "identify.json", json.dumps(summary, indent=2, default=float))
    fit = result.fit
    strain_overlay(fit.data.t, {"measured (low-passed)": fit.data.strain, "B-WIM fit": fit.fitted},
                   fit.data.names, out / "identify.png",
                   f"{fit.speed_kmh:.1f} km/h, {len(result.axles.cars)} cars, lines: {result.line_source.value}; "
                   f"residual RMS {1e6 * fit.residual_rms:.2f} microstrain")
    load_bars(summary["groups"], out / "loads.png", "axle-group loads")
    cars = ", ".join(f"{r['name']} {r['load_kn']:.1f} ± {r['ci95_kn']:.1f} kN" for r in summary["cars"])
    print(f"{PROG}: speed {fit.speed_kmh:.2f} ± {fit.speed_ci95_kmh:.2f} km/h; {cars}; residual RMS "
          f"{1e6 * fit.residual_rms:.2f} microstrain (correlation {fit.correlation:.4f}); wrote {out}/")
    for start, end in result.other_events_s:
        print(f"{PROG}: note: another event in the record at {start:.1f}-{end:.1f} s (a second train?) was not "
              f"identified: import that part alone to identify it", file=sys.stderr)
    return ExitCode.OK


if __name__ == "__main__":
    sys.exit(main())
