"""Compile every kernel of the core ahead of the first real run (dev.py set-up calls it once).

numba caches compiled kernels on disk (cache=True), keyed by their argument types; a few steps of the
monolithic solver and of the vehicle/bridge split on the shipped scenario reach every signature a run
uses, so a first run after installing shows no compile pause.
"""

from __future__ import annotations

import dataclasses
import time

from .partition import run_partitioned
from .scenario import load_scenario
from .solver import CoupledStepper, allocate
from .system import System, build_system

WARM_STEPS = 20


def _warm_system() -> System:
    return dataclasses.replace(build_system(load_scenario("single_span")), n_steps=WARM_STEPS)


def compile_monolithic() -> None:
    """Compile (or load from the cache) the monolithic solver's kernels: what a pool of sweep workers runs."""
    compile_coarse_steps(compile_single_rate())


def compile_single_rate(system: System | None = None) -> System:
    """Compile (or load) the kernels of the monolithic solver at one step size (the default); returns the system."""
    system = system or _warm_system()
    CoupledStepper(system).advance(WARM_STEPS, allocate(system, WARM_STEPS), 0, 1)
    return system


def compile_coarse_steps(system: System | None = None) -> None:
    """Compile (or load) the kernels of solver.coarse_step_factor > 1 (variable_step.py's driver)."""
    system = system or _warm_system()
    coarse = dataclasses.replace(system, scenario=system.scenario.with_overrides(
        {"solver.coarse_step_factor": 4, "solver.record_every": 4}))
    CoupledStepper(coarse).advance(WARM_STEPS, allocate(coarse, WARM_STEPS // 4), 0, 4)


def compile_kernels() -> float:
    """Run WARM_STEPS steps of both solvers on the single span; returns the seconds it took."""
    t0 = time.perf_counter()
    compile_monolithic()
    run_partitioned(_warm_system(), WARM_STEPS // 2)
    return time.perf_counter() - t0


if __name__ == "__main__":
    print(f"compiled the core in {compile_kernels():.1f} s")
