"""A text export to a strain bag in one streaming pass: units per channel, dropouts counted, magnitudes
checked, everything needed to rerun the import recorded in the bag's metadata.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from datetime import datetime, timezone
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from .bags import write_strain_bag
from .delimited import DelimitedReader
from .recording import MeasuredDataError
from .units import UNIT_ALIASES, Bridge, ChannelUnit, magnitude_problem, unit_from_label


@dataclass
class ChannelTally:
    """What one channel held: samples, dropouts (NaN), gaps (runs of dropouts), largest |strain| [-]."""

    samples: int = 0
    dropouts: int = 0
    gaps: int = 0
    abs_max: float = 0.0
    _in_gap: bool = field(default=False, repr=False)

    def add(self, strain: np.ndarray) -> None:
        nan = np.isnan(strain)
        self.samples += len(strain)
        self.dropouts += int(nan.sum())
        starts = np.flatnonzero(nan[1:] & ~nan[:-1]).size + int(bool(len(nan)) and nan[0] and not self._in_gap)
        self.gaps += starts
        self._in_gap = bool(len(nan)) and bool(nan[-1])
        if (~nan).any():
            self.abs_max = max(self.abs_max, float(np.abs(strain[~nan]).max()))

    def describe(self) -> dict:
        return {"samples": self.samples, "dropouts": self.dropouts, "gaps": self.gaps}


def versions() -> dict:
    """Versions of this package and of the libraries that shape its numbers."""
    out = {}
    for name in ("trainbridge_ros", "numpy", "scipy", "rosbags"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def channel_units(path: object, names: list[str], units_in_file: list[str | None], spec: dict | str | None,
                  bridge_options: dict) -> list[tuple[ChannelUnit, bool]]:
    """(ChannelUnit, given explicitly) per channel: from spec (one unit, or a mapping channel -> unit or
    {unit, gauge_factor, bridge, poisson}), else the file's unit row, else microstrain (not explicit)."""
    if isinstance(spec, dict):
        unknown = set(spec) - set(names)
        if unknown:
            raise MeasuredDataError(path, f"units for unknown channels {sorted(unknown)}; channels are "
                                          f"{', '.join(names)}")
    out = []
    for name, from_file in zip(names, units_in_file, strict=True):
        entry = spec.get(name) if isinstance(spec, dict) else spec
        if entry is None and from_file:
            entry = unit_from_label(from_file)
            if entry is None:
                raise MeasuredDataError(path, f"channel {name}: unit {from_file!r} the file gives is not one "
                                              f"this tool converts ({', '.join(sorted(UNIT_ALIASES))}); give --unit "
                                              f"(or a unit per channel in --meta) with the channel's real unit")
        explicit = entry is not None
        options = dict(bridge_options)
        if isinstance(entry, dict):
            options.update({k: v for k, v in entry.items() if k != "unit"})
            entry = entry.get("unit")
        try:
            bridge = Bridge(options["bridge"]) if options.get("bridge") is not None else None
            out.append((ChannelUnit(entry or "microstrain", options.get("gauge_factor"), bridge,
                                    options.get("poisson")), explicit))
        except (ValueError, TypeError) as exc:
            raise MeasuredDataError(path, f"channel {name}: {exc}") from exc
    return out


def import_text(reader: DelimitedReader, units: list[tuple[ChannelUnit, bool]], out: str | Path, topic: str,
                positions_m: list[float], z_m: list[float], command: list[str]) -> dict:
    """Stream reader's rows into a strain bag at out; return the summary also stored in its metadata.

    Raises:
        MeasuredDataError: bad rows, fewer than two samples, or a channel whose magnitudes do not fit its
            unit; nothing is left at out.
    """
    tallies = [ChannelTally() for _ in reader.names]
    last_t = [0.0]

    def strain_blocks() -> Iterator[tuple[np.ndarray, np.ndarray]]:
        for block in reader.blocks():
            strain = np.column_stack([u.to_strain(block.values[:, k]) for k, (u, _) in enumerate(units)])
            for k, tally in enumerate(tallies):
                tally.add(strain[:, k])
            last_t[0] = float(block.t_s[-1])
            yield block.t_s, strain
        if tallies[0].samples < 2:
            raise MeasuredDataError(reader.path, f"{tallies[0].samples} data row: a recording needs at least two")
        for name, tally, (unit, explicit) in zip(reader.names, tallies, units, strict=True):
            if tally.dropouts == tally.samples:
                raise MeasuredDataError(reader.path, f"channel {name}: all {tally.samples} samples are dropouts "
                                                     f"(empty or NaN): a dead channel; leave it out (--columns)")
            problem = magnitude_problem(name, tally.abs_max, unit.unit, explicit)
            if problem:
                raise MeasuredDataError(reader.path, problem)

    summary: dict = {}

    def metadata() -> dict:
        n = tallies[0].samples
        start = reader.start_ns
        summary.update(
            names=reader.names, positions_m=positions_m, z_m=z_m, source=str(reader.path),
            samples=n, duration_s=last_t[0], rate_hz=(n - 1) / last_t[0],
            start_time_utc=None if start is None else datetime.fromtimestamp(start // 10**9, timezone.utc)
            .strftime("%Y-%m-%dT%H:%M:%S") + f".{start % 10**9:09d}Z",
            start_epoch_ns=start, units={name: u.describe() for name, (u, _) in zip(reader.names, units, strict=True)},
            dropouts={name: t.describe() for name, t in zip(reader.names, tallies, strict=True)},
            layout=reader.layout.describe(), encoding=reader.encoding, command=command, versions=versions())
        return summary

    path, _ = write_strain_bag(reader.names, strain_blocks(), out, topic, metadata)
    summary["bag"] = str(path)
    return summary
