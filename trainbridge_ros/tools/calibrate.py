"""`calibrate`: scenario parameters fitted to a measured passage; writes the calibrated scenario.

DIR/calibrated.yaml is an ordinary params file (sim_node --params-file, sweep --config, api.load), written
only when every fitted key is identifiable; DIR/calibration.json holds the estimates with 95 % intervals,
their correlations, the Jacobian's singular values, residual RMS and correlation before and after, and what
could not be identified; DIR/calibration.png shows measured, initial and calibrated strain.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .. import api
from ..api import parse_overrides
from ..atomic_files import write_atomic
from ..identify import IdentificationError, gauge_layout
from ..identify.calibration import calibrate, parse_fit_keys
from ..measured.bags import read_strain
from ..measured.recording import MeasuredDataError
from ..model.errors import ConfigError
from ..model.scenario import params_file_text
from .exit_codes import ExitCode
from .identify import guarded, passage_parser
from .plots import strain_overlay

PROG = "calibrate"


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = passage_parser(PROG, __doc__, "the initial model: scenario name or path")
    ap.add_argument("--fit", required=True, metavar="KEY[,KEY...]",
                    help="float keys or list_key[i] to fit, e.g. bridge.youngs_modulus_pa,"
                         "bridge.support_stiffness_n_per_m[1]")
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    a = parse_args(argv)
    try:
        rec = read_strain(a.measured, a.measured_topic)
        sc = api.load(a.scenario, parse_overrides(a.set))
        keys = parse_fit_keys(a.fit, sc)
        gauge_layout(sc, rec.names, rec.positions_m, rec.z_m)
    except (MeasuredDataError, ConfigError, FileNotFoundError, IdentificationError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    cal, code = guarded(PROG, lambda: calibrate(rec, sc, keys, a.cars, a.lowpass))
    if cal is None:
        return code
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    summary = cal.summary()
    summary.update(measured=str(a.measured), scenario=sc.source, channels=list(cal.data.names))
    strain_overlay(cal.data.t, {"measured (low-passed, zeroed)": cal.data.strain - cal.data.strain.mean(axis=0),
                                "initial twin" + (" (quasi-static)" if not cal.twin_runs else ""):
                                    cal.strain_initial - cal.strain_initial.mean(axis=0),
                                "calibrated twin": cal.strain_calibrated - cal.strain_calibrated.mean(axis=0)},
                   cal.data.names, out / "calibration.png",
                   f"residual RMS {1e6 * cal.rms_before:.2f} -> {1e6 * cal.rms_after:.2f} microstrain; "
                   f"fitted {', '.join(k.label for k in keys)}")
    if not cal.identifiable:
        summary["calibrated_scenario"] = None
        write_atomic(out / "calibration.json", json.dumps(summary, indent=2, default=float))
        for problem in cal.problems:
            print(f"{PROG}: not identifiable: {problem}", file=sys.stderr)
        print(f"{PROG}: no calibrated scenario written; fit fewer or other keys (report in {out}/calibration.json)",
              file=sys.stderr)
        return ExitCode.FAILED
    fitted = "\n".join(f"  {k.label}: {v:.6g} (initial {i:.6g}, 95 % {lo:.6g}..{hi:.6g})" for k, v, i, lo, hi in
                       zip(keys, cal.values, cal.initial, cal.ci95_low, cal.ci95_high, strict=True))
    header = (f"Calibrated by `calibrate` from {a.measured} on {sc.source}.\nFitted:\n{fitted}\n"
              f"train.speed_kmh and train.n_cars are those identified for the measured passage.")
    write_atomic(out / "calibrated.yaml", params_file_text(cal.scenario, header))
    summary["calibrated_scenario"] = str(out / "calibrated.yaml")
    write_atomic(out / "calibration.json", json.dumps(summary, indent=2, default=float))
    lines = "; ".join(f"{k.label} = {v:.4g} ({lo:.4g}..{hi:.4g})" for k, v, lo, hi in
                      zip(keys, cal.values, cal.ci95_low, cal.ci95_high, strict=True))
    print(f"{PROG}: {lines}; residual RMS {1e6 * cal.rms_before:.2f} -> {1e6 * cal.rms_after:.2f} microstrain, "
          f"correlation {cal.corr_before:.4f} -> {cal.corr_after:.4f}; {cal.twin_runs} twin runs; wrote {out}/")
    return ExitCode.OK


if __name__ == "__main__":
    sys.exit(main())
