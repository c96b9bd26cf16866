"""`import_strain`: measured strain as delimited text -> rosbag2 bag (format 9, MCAP) for replay and compare."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

from ..measured.bags import write_strain_bag
from ..measured.delimited import UNITS, read_delimited
from ..measured.recording import MeasuredDataError

DEFAULT_TOPIC = "/bridge/strain_measured"


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="import_strain", description=__doc__)
    ap.add_argument("input", help="delimited text: a time column [s] and one column per channel")
    ap.add_argument("--out", required=True, help="bag folder to create")
    ap.add_argument("--meta", help="YAML with any of: channels, unit, positions_m, z_m, time_column, rate_hz")
    ap.add_argument("--channels", help="comma-separated channel names (default: header or ch1, ch2, ...)")
    ap.add_argument("--unit", choices=sorted(UNITS), help="unit of the channel columns (default microstrain)")
    ap.add_argument("--positions", help="comma-separated gauge positions from the first span start [m]")
    ap.add_argument("--z", help="comma-separated gauge distances below the neutral axis [m]")
    ap.add_argument("--time-column", type=int, help="0-based time column (default 0); -1: none, use --rate")
    ap.add_argument("--rate", type=float, help="sample rate [Hz] when there is no time column")
    ap.add_argument("--delimiter", help="field delimiter (default: comma, tab, semicolon or spaces)")
    ap.add_argument("--topic", default=DEFAULT_TOPIC)
    return ap.parse_args(argv)


def floats(text: str | None, what: str) -> list[float]:
    if not text:
        return []
    try:
        return [float(x) for x in str(text).split(",")]
    except ValueError as exc:
        raise MeasuredDataError(what, f"not a comma-separated list of numbers: {text!r}") from exc


def main(argv: list[str] | None = None) -> int:
    a = parse_args(argv)
    try:
        meta = yaml.safe_load(Path(a.meta).read_text()) if a.meta else {}
        if not isinstance(meta, dict):
            raise MeasuredDataError(a.meta, "a YAML mapping expected")
        unknown = set(meta) - {"channels", "unit", "positions_m", "z_m", "time_column", "rate_hz"}
        if unknown:
            raise MeasuredDataError(a.meta, f"unknown keys {sorted(unknown)}")
        names = a.channels.split(",") if a.channels else meta.get("channels")
        time_col = a.time_column if a.time_column is not None else meta.get("time_column", 0)
        rec = read_delimited(a.input, unit=a.unit or meta.get("unit", "microstrain"),
                             time_column=None if time_col == -1 else time_col,
                             rate_hz=a.rate or meta.get("rate_hz"), names=names, delimiter=a.delimiter)
        rec.positions_m = floats(a.positions, "--positions") or list(meta.get("positions_m", []))
        rec.z_m = floats(a.z, "--z") or list(meta.get("z_m", []))
        for what, vals in (("positions", rec.positions_m), ("z", rec.z_m)):
            if vals and len(vals) != len(rec.names):
                raise MeasuredDataError(a.input, f"{len(vals)} {what} for {len(rec.names)} channels")
        out = write_strain_bag(rec, a.out, a.topic)
    except (MeasuredDataError, OSError, yaml.YAMLError) as exc:
        print(f"import_strain: error: {exc}", file=sys.stderr)
        return 2
    print(f"import_strain: {len(rec.t)} samples of {', '.join(rec.names)} at {rec.rate_hz:.1f} Hz "
          f"({rec.t[-1]:.3f} s) -> {out} on {a.topic}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
