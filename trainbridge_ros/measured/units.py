"""Channel units to strain [-]: strain, microstrain, and bridge output (V/V, mV/V) through the bridge equations.

The bridge equations are those of a Wheatstone bridge with the active arms giving a positive output in
tension (Vr = output / excitation, x = GF * strain):

- ``quarter``: one active gauge;                  Vr = x / (4 + 2x)          ->  x = 4 Vr / (1 - 2 Vr)
- ``half_bending``: two gauges, +eps and -eps;      Vr = x / 2                 ->  x = 2 Vr
- ``half_poisson``: axial + transverse (-nu eps);  Vr = x(1+nu) / (2(2 + x(1-nu)))
                                                    ->  x = 4 Vr / ((1+nu) - 2 Vr (1-nu))
- ``full_bending``: four gauges, +-eps;            Vr = x                     ->  x = Vr
- ``full_poisson``: two axial, two transverse;     Vr = x(1+nu) / (2 + x(1-nu))
                                                    ->  x = 2 Vr / ((1+nu) - Vr (1-nu))
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import Enum

import numpy as np

STRAIN_UNITS = {"strain": 1.0, "microstrain": 1e-6}
BRIDGE_UNITS = {"V/V": 1.0, "mV/V": 1e-3}
UNITS = (*STRAIN_UNITS, *BRIDGE_UNITS)
# Aliases DAQ unit rows use for the same units (catman writes "µm/m", NI "uStrain").
UNIT_ALIASES = {"µε": "microstrain", "με": "microstrain", "ue": "microstrain", "µm/m": "microstrain",
                "um/m": "microstrain", "ustrain": "microstrain", "microstrain": "microstrain",
                "strain": "strain", "m/m": "strain", "v/v": "V/V", "mv/v": "mV/V"}
# Largest plausible |strain| of steel in service: yield of S355 is ~1700e-6; 0.01 leaves room for offsets.
PLAUSIBLE_STRAIN = 0.01


class Bridge(str, Enum):
    """Wheatstone bridge configurations for V/V and mV/V channels."""

    QUARTER = "quarter"
    HALF_BENDING = "half_bending"
    HALF_POISSON = "half_poisson"
    FULL_BENDING = "full_bending"
    FULL_POISSON = "full_poisson"


@dataclass(frozen=True)
class ChannelUnit:
    """How one channel's numbers become strain: the unit, and for bridge output GF, bridge and Poisson ratio."""

    unit: str
    gauge_factor: float | None = None
    bridge: Bridge | None = None
    poisson: float | None = None

    def __post_init__(self) -> None:
        if self.unit not in UNITS:
            raise ValueError(f"unit {self.unit!r}: allowed {', '.join(UNITS)}")
        if self.unit in BRIDGE_UNITS:
            if self.gauge_factor is None or not 0.5 <= self.gauge_factor <= 10:
                raise ValueError(f"unit {self.unit} needs gauge_factor in 0.5..10 (foil gauges ~2), "
                                 f"got {self.gauge_factor}")
            if self.bridge is None:
                raise ValueError(f"unit {self.unit} needs bridge: {', '.join(b.value for b in Bridge)}")
            if self.bridge in (Bridge.HALF_POISSON, Bridge.FULL_POISSON) and (
                    self.poisson is None or not 0 < self.poisson < 0.5):
                raise ValueError(f"bridge {self.bridge.value} needs poisson in (0, 0.5) (steel 0.3), "
                                 f"got {self.poisson}")

    def to_strain(self, values: np.ndarray) -> np.ndarray:
        """Strain [-] of raw channel values (any shape)."""
        if self.unit in STRAIN_UNITS:
            return values * STRAIN_UNITS[self.unit]
        vr = values * BRIDGE_UNITS[self.unit]
        nu = self.poisson or 0.0
        x = {Bridge.QUARTER: lambda: 4 * vr / (1 - 2 * vr),
             Bridge.HALF_BENDING: lambda: 2 * vr,
             Bridge.HALF_POISSON: lambda: 4 * vr / ((1 + nu) - 2 * vr * (1 - nu)),
             Bridge.FULL_BENDING: lambda: vr,
             Bridge.FULL_POISSON: lambda: 2 * vr / ((1 + nu) - vr * (1 - nu))}[self.bridge]()
        return x / self.gauge_factor

    def describe(self) -> dict:
        """JSON-ready record of the conversion (for the bag metadata and the compare output)."""
        d = {"unit": self.unit}
        if self.unit in BRIDGE_UNITS:
            d.update(gauge_factor=self.gauge_factor, bridge=self.bridge.value)
            if self.poisson is not None:
                d["poisson"] = self.poisson
        return d


def unit_from_label(label: str) -> str | None:
    """The unit a DAQ unit-row cell names ('µε', 'mV/V', '[um/m]'), or None."""
    key = label.strip().strip("[]()").strip().lower().replace(" ", "")
    for alias, unit in UNIT_ALIASES.items():
        if key == alias.lower():
            return unit
    return None


BRACKETED_LABEL = re.compile(r"[\[(]([^\[\]()]+)[\])]\s*$")


def unit_label_in_name(name: str) -> str | None:
    """The unit label a header name ends with in brackets ('DMS 1 [mV/V]', 'SG1 (µm/m)'), when it is one this
    tool knows or looks like a unit (a '/', 'µ', 'ε'); None for no brackets or other words ('SG1 (pier 2)')."""
    m = BRACKETED_LABEL.search(name)
    if m is None:
        return None
    label = m.group(1).strip()
    return label if unit_from_label(label) or (" " not in label and any(c in label for c in "/µμε")) else None


def magnitude_problem(name: str, abs_max_strain: float, unit: str, explicit: bool) -> str | None:
    """Why channel `name` cannot be in `unit` given its largest |strain| [-], or None when plausible.

    A default unit (microstrain) is refused below 1e-7 strain: such values (about 1e-3) are strain or
    bridge output, and reading them as microstrain would be a factor 1e6 off.
    """
    if abs_max_strain > PLAUSIBLE_STRAIN:
        return (f"channel {name}: largest |value| is strain {abs_max_strain:.3g} read as {unit}, above the "
                f"{PLAUSIBLE_STRAIN:g} plausible for steel; give the right unit (--unit microstrain?) or leave "
                f"the channel out (--columns)")
    if not explicit and abs_max_strain < 1e-7:
        return (f"channel {name}: largest |value| {abs_max_strain / 1e-6:.3g} taken as microstrain (no unit given) "
                f"is below any gauge's resolution; give --unit (strain, or V/V / mV/V with --gauge-factor and "
                f"--bridge) or leave a dead channel out (--columns)")
    return None
