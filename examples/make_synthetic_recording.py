#!/usr/bin/env python3
"""Make the bundled SYNTHETIC strain recording (it is not a measurement).

The twin itself, config/two_span.yaml with a three-car train at 150 km/h, gives the strain at the two
gauges 0.5 m either side of the pier; it is resampled to 500 Hz and given what a data-acquisition channel
adds: seeded Gaussian noise (1.5 microstrain), a zero offset (+3 microstrain), 50 Hz mains hum
(1 microstrain), 0.5 s of lead-in and a DAQ clock that starts at 12 s. Written in microstrain as
SYNTHETIC_two_span_150kmh_3cars.csv with a YAML of the gauge layout beside it.
"""

from pathlib import Path

import numpy as np

from trainbridge_ros import api
from trainbridge_ros.measured.simulate import simulate_strain

HERE = Path(__file__).resolve().parent
NAME = "SYNTHETIC_two_span_150kmh_3cars"
RATE, SEED, NOISE, OFFSET, HUM, LEAD_IN, T0 = 500.0, 2026, 1.5, 3.0, 1.0, 0.5, 12.0


def main() -> None:
    sc = api.load("two_span", {"train.speed_kmh": 150.0, "train.n_cars": 3, "track.approach_length_m": 90.0,
                               "track.exit_length_m": 90.0})
    rec = simulate_strain(sc)
    keep = [rec.names.index(n) for n in ("near_pier_span1", "near_pier_span2")]
    t = np.arange(0.0, rec.t[-1] + LEAD_IN, 1.0 / RATE)
    clean = np.stack([np.interp(t - LEAD_IN, rec.t, rec.strain[:, k], left=0.0) for k in keep], axis=1) * 1e6
    rng = np.random.default_rng(SEED)
    ue = clean + rng.normal(0.0, NOISE, clean.shape) + OFFSET + HUM * np.sin(2 * np.pi * 50.0 * t)[:, None]
    lines = ["# SYNTHETIC recording, not measured: made by examples/make_synthetic_recording.py",
             "# from config/two_span.yaml, 3 cars at 150 km/h, gauges 0.5 m either side of the pier, z = 0.25 m;",
             f"# noise {NOISE} ue (seed {SEED}), offset {OFFSET} ue, 50 Hz hum {HUM} ue, {RATE:g} Hz, unit microstrain",
             "time_s,near_pier_span1,near_pier_span2"]
    lines += [f"{T0 + ti:.4f},{a:.3f},{b:.3f}" for ti, (a, b) in zip(t, ue, strict=True)]
    (HERE / f"{NAME}.csv").write_text("\n".join(lines) + "\n")
    (HERE / f"{NAME}.yaml").write_text(
        "# gauge layout of the SYNTHETIC recording (see make_synthetic_recording.py)\n"
        "channels: [near_pier_span1, near_pier_span2]\nunit: microstrain\n"
        "positions_m: [2.785, 3.785]\nz_m: [0.25, 0.25]\n")
    print(f"wrote {NAME}.csv ({len(t)} rows) and {NAME}.yaml")


if __name__ == "__main__":
    main()
