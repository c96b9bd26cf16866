#!/usr/bin/env python3
"""Where the paper case's time-step error comes from, and what a larger step would save: measurements.

Two experiments on the single span at 80, 150 and 310 km/h, each factor against the shipped run (dt = 1e-4 s,
the 0.3 % bound of issue 11):
- time_step_error(): the whole coupled system at a larger dt (2e-4 ... 1e-3 s). Steps above 1/20 of the
  wheel-on-contact period are refused by build_system (contact.STEPS_PER_CONTACT_PERIOD), so this builds the
  system at the shipped dt and swaps the scheme: a measurement, not a supported setting;
- variable_step(): coarse steps of k dt while every wheel load stays within a band around its static load
  (before and after the step; a coarse step that leaves the band is undone and redone as k steps of dt).
  It counts steps and says how many a compiled driver would save; it is a Python loop over the core, so
  its own run time says nothing about such a driver.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from trainbridge_ros import api
from trainbridge_ros.model import core
from trainbridge_ros.model.integrator import Scheme
from trainbridge_ros.model.metrics import impact_factor, load_factors
from trainbridge_ros.model.solver import CoupledStepper
from trainbridge_ros.model.static import static_reference
from trainbridge_ros.model.system import System, build_system

FACTORS = ("impact_factor", "dynamic_factor", "unloading_rate", "max_deflection_m")
SPEEDS_KMH = (80.0, 150.0, 310.0)
TIME_STEPS_S = (2e-4, 4e-4, 5e-4, 1e-3)
# (k, lowest, highest wheel load / static load) of the variable-step runs
BANDS = ((4, 0.7, 1.3), (4, 0.5, 1.5), (8, 0.7, 1.3))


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


def no_record(system: System) -> core.Record:
    """A Record that keeps no rows (the metrics come from the extremes)."""
    n_deck, nw = len(system.structure.deck_nodes), system.vehicle.n_wheels
    return core.Record(np.zeros(0), np.zeros((0, n_deck)), np.zeros((0, n_deck)), np.zeros((0, nw)),
                       np.zeros((0, nw)), np.zeros((0, len(system.vehicle.body_dofs))), 1)


def single_rate(system: System) -> dict[str, float]:
    """Factors of one run of the monolithic core at the system's own dt."""
    s = CoupledStepper(system)
    if core.run_steps(0, system.n_steps, s.structure_ops.coeffs, *s.kernel_ops, s.wheels, s.structure_state,
                      s.vehicle_state, no_record(system), 0, s.extremes) < 0:
        raise RuntimeError("contact did not converge")
    return metrics_of(system, s.extremes)


def variable_step(system: System, k: int, low: float, high: float) -> tuple[dict[str, float], dict[str, int]]:
    """Factors and step counts (fine, coarse, undone) of the band rule with coarse steps of k dt."""
    fine = CoupledStepper(system)
    coarse = CoupledStepper(with_time_step(system, k * system.dt))
    coarse.structure_state, coarse.vehicle_state = fine.structure_state, fine.vehicle_state
    coarse.extremes = fine.extremes
    rec, static = no_record(system), system.vehicle.static_loads
    state = [*fine.structure_state, *fine.vehicle_state, *fine.extremes]
    counts = {"fine": 0, "coarse": 0, "undone": 0}

    def inside() -> bool:
        load = fine.vehicle_state.P / static
        return bool(load.min() > low and load.max() < high)

    step = 0
    while step < system.n_steps:
        if step % k == 0 and step + k <= system.n_steps and inside():
            saved = [a.copy() for a in state]
            done = core.run_steps(step // k, 1, coarse.structure_ops.coeffs, *coarse.kernel_ops, coarse.wheels,
                                  coarse.structure_state, coarse.vehicle_state, rec, 0, coarse.extremes)
            if done >= 0 and inside():
                counts["coarse"] += 1
                step += k
                continue
            counts["undone"] += 1
            for a, s in zip(state, saved, strict=True):
                a[...] = s
        n = min(k - step % k, system.n_steps - step)
        if core.run_steps(step, n, fine.structure_ops.coeffs, *fine.kernel_ops, fine.wheels, fine.structure_state,
                          fine.vehicle_state, rec, 0, fine.extremes) < 0:
            raise RuntimeError(f"contact did not converge near step {step}")
        counts["fine"] += n
        step += n
    return metrics_of(system, fine.extremes), counts


def changes(m: dict[str, float], ref: dict[str, float]) -> str:
    return ", ".join(f"{k} {100 * (m[k] - ref[k]) / ref[k]:+.3f} %" for k in FACTORS)


def main() -> None:
    for speed in SPEEDS_KMH:
        system = build_system(api.load("single_span", {"train.speed_kmh": speed}))
        ref = single_rate(system)
        print(f"{speed:.0f} km/h, against dt = {system.dt:g} s ({system.n_steps} steps):")
        for dt in TIME_STEPS_S:
            print(f"  single rate dt = {dt:g} s: {changes(single_rate(with_time_step(system, dt)), ref)}")
        for k, low, high in BANDS:
            m, c = variable_step(system, k, low, high)
            saved = system.n_steps / (c["fine"] + c["coarse"] + c["undone"])
            print(f"  {k} dt while every load in [{low}, {high}] x static: {c['fine']} fine, {c['coarse']} coarse, "
                  f"{c['undone']} undone steps ({saved:.2f}x fewer); {changes(m, ref)}", flush=True)


if __name__ == "__main__":
    main()
