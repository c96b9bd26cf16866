#!/usr/bin/env python3
"""Where the paper case's time-step error comes from, and what a larger step would save: measurements.

Two experiments on the single span at 80, 150 and 310 km/h, each factor against the shipped run (dt = 1e-4 s,
the 0.3 % bound of issue 11; CPU times are of one pass each, so read them with the load average printed):
- single rate at a larger dt (2e-4 ... 1e-3 s), the whole coupled system. Steps above 1/20 of the
  wheel-on-contact period are refused by build_system (contact.STEPS_PER_CONTACT_PERIOD), so with_time_step
  builds the system at the shipped dt and swaps the scheme: a measurement, not a supported setting;
- coarse_steps(): the opt-in route of model/variable_step.py (steps of k dt while every wheel load stays
  within a band of its static load): its factors, its step counts and its CPU time against the single rate.
"""

from __future__ import annotations

import dataclasses
import os
import time

import numpy as np

from trainbridge_ros import api
from trainbridge_ros.model import core
from trainbridge_ros.model.integrator import Scheme
from trainbridge_ros.model.metrics import impact_factor, load_factors
from trainbridge_ros.model.solver import CoupledStepper, allocate
from trainbridge_ros.model.static import static_reference
from trainbridge_ros.model.system import System, build_system

FACTORS = ("impact_factor", "dynamic_factor", "unloading_rate", "max_deflection_m")
SPEEDS_KMH = (80.0, 150.0, 310.0)
TIME_STEPS_S = (2e-4, 4e-4, 5e-4, 1e-3)
# (k, band) of the coarse-step runs (solver.coarse_step_factor, solver.coarse_step_load_band)
BANDS = ((4, 0.3), (4, 0.5), (8, 0.3))


def with_time_step(system: System, dt: float) -> System:
    """The same system integrated at dt (run length kept), past build_system's contact-period check."""
    t_end = system.n_steps * system.dt
    return dataclasses.replace(system, scheme=Scheme(dt, system.scheme.alpha), n_steps=int(np.ceil(t_end / dt)))


def metrics_of(system: System, ex: core.Extremes) -> dict[str, float]:
    """The reported factors from a run's running extremes."""
    ref = static_reference(system, system.scenario["metrics.static_position_step_m"])
    peak = float(ex.deck_max.max())
    out = {"impact_factor": impact_factor(peak, ref["max"]), "max_deflection_m": peak}
    out.update(load_factors(ex.wheel_hi, ex.wheel_lo, system.vehicle.static_loads))
    return out


def single_rate(system: System) -> tuple[dict[str, float], float]:
    """Factors and CPU seconds of one run of the monolithic solver at the system's own dt."""
    stepper = CoupledStepper(system)
    t0 = time.process_time()
    stepper.advance(system.n_steps, allocate(system, 0), 0, 1)
    return metrics_of(system, stepper.extremes), time.process_time() - t0


def coarse_steps(system: System, k: int, band: float) -> tuple[dict[str, float], np.ndarray, float]:
    """Factors, step counts (dt, k dt kept, k dt undone) and CPU seconds of the solver.coarse_step_factor route."""
    sc = system.scenario.with_overrides({"solver.coarse_step_factor": k, "solver.coarse_step_load_band": band,
                                         "solver.record_every": k})
    coarse = dataclasses.replace(system, scenario=sc)
    stepper = CoupledStepper(coarse)
    t0 = time.process_time()
    stepper.advance(coarse.n_steps, allocate(coarse, 0), 0, k)
    return metrics_of(coarse, stepper.extremes), stepper.coarse.counts, time.process_time() - t0


def changes(m: dict[str, float], ref: dict[str, float]) -> str:
    return ", ".join(f"{k} {100 * (m[k] - ref[k]) / ref[k]:+.3f} %" for k in FACTORS)


def main() -> None:
    print(f"load average {os.getloadavg()[0]:.1f}; CPU time of one pass each")
    for speed in SPEEDS_KMH:
        system = build_system(api.load("single_span", {"train.speed_kmh": speed}))
        ref, cpu = single_rate(system)
        print(f"{speed:.0f} km/h, against dt = {system.dt:g} s ({system.n_steps} steps, {cpu:.3f} s):")
        for dt in TIME_STEPS_S:
            print(f"  single rate dt = {dt:g} s: {changes(single_rate(with_time_step(system, dt))[0], ref)}")
        for k, band in BANDS:
            m, (fine, kept, undone), cpu_k = coarse_steps(system, k, band)
            saved = system.n_steps / (fine + kept + undone)
            print(f"  steps of {k} dt while every load is within {band:.0%} of static: {fine} of dt, {kept} of {k} dt "
                  f"kept, {undone} undone ({saved:.2f}x fewer steps, {cpu / cpu_k:.2f}x less CPU); {changes(m, ref)}",
                  flush=True)


if __name__ == "__main__":
    main()
