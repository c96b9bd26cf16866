"""Coarse time steps while the contact is smooth: the monolithic solver's opt-in variable step.

The coupled system's time-step error sits in the wheel loads far from static (loss of contact and the
impact after it, where the rail rings at about 700 Hz on the contact spring): up to dt = 1e-3 s the impact
factor, the peak deflection and the unloading move by at most 0.12 %, while the dynamic factor at 310 km/h
moves by +0.48 % at 2e-4 s and +14 % at 1e-3 s (benchmarks/bench_paper_routes.py). So a step of k dt is taken
while every wheel load stays within (1 +- band) of its static load, before and after the step; a coarse step
that leaves the band (or whose contact iteration fails) is undone and redone as k steps of dt. Newmark and
HHT-alpha are one-step schemes: changing the step needs only the effective matrices of both steps, the state
(u, v, a) carries over. Coarse steps start on multiples of k fine steps, so the kept rows stay every
solver.record_every steps of dt.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from . import core
from .errors import ConfigError
from .integrator import Scheme
from .operators import StructureOps, VehicleOps, wheel_set
from .scenario import Scenario
from .system import System

DEFAULT_LOAD_BAND = 0.3  # coarse steps while every wheel load is within 30 % of static (see coarse_step_factor)


class Snapshot(NamedTuple):
    """Copies of everything one step changes, to undo a coarse step that left the band."""

    structure: core.StructureState
    vehicle: core.VehicleState
    extremes: core.Extremes


class CoarseOperators(NamedTuple):
    """The kernels' operators of the coarse step k dt."""

    coefficients: core.Coefficients
    structure: core.StructureOperators
    vehicle: core.VehicleOperators
    wheels: core.Wheels


def coarse_step_factor(sc: Scenario) -> int:
    """k of the scenario (1: every step is dt)."""
    return int(sc.get("solver.coarse_step_factor", 1))


def require_single_rate(sc: Scenario, where: str) -> None:
    """Raise ConfigError when the scenario asks for coarse steps in a solver that does not take them."""
    k = coarse_step_factor(sc)
    if k != 1:
        raise ConfigError("solver.coarse_step_factor", k, f"1 in {where} (coarse steps are taken by the monolithic "
                          "solver only)", sc.source)


def coarse_operators(system: System, structure: StructureOps, vehicle: VehicleOps, k: int,
                     tol: float) -> CoarseOperators:
    """Operators of the step k dt for the system whose step-dt operators are `structure` and `vehicle`."""
    scheme = Scheme(k * system.dt, system.scheme.alpha)
    st, veh = StructureOps(structure.st, scheme), VehicleOps(vehicle.veh, scheme)
    wheels = wheel_set(system, st, veh, tol)
    return CoarseOperators(st.coeffs, st.operators, veh.operators(wheels.band), wheels)


def snapshot(ss: core.StructureState, vs: core.VehicleState, ex: core.Extremes) -> Snapshot:
    """Work copies shaped like the state (filled by save)."""
    return Snapshot(core.StructureState(*(x.copy() for x in ss)), core.VehicleState(*(x.copy() for x in vs)),
                    core.Extremes(*(x.copy() for x in ex)))


@nb.njit(cache=True)
def copy_fields(src: tuple, dst: tuple) -> None:
    """dst's arrays = src's, field by field in place (every field of the state and of the extremes is a float
    array, so a field added to either is copied without a change here)."""
    for i in range(len(src)):
        dst[i][:] = src[i]


@nb.njit(cache=True)
def copy_state(ss: core.StructureState, vs: core.VehicleState, ex: core.Extremes, to_ss: core.StructureState,
               to_vs: core.VehicleState, to_ex: core.Extremes) -> None:
    """to_* = the state and running extremes (element by element, in place)."""
    copy_fields(ss, to_ss)
    copy_fields(vs, to_vs)
    copy_fields(ex, to_ex)


@nb.njit(cache=True)
def within_band(P: np.ndarray, static: np.ndarray, band: float) -> bool:
    """|P_i / static_i - 1| < band for every wheel."""
    for i in range(P.size):
        if abs(P[i] / static[i] - 1.0) >= band:
            return False
    return True


@nb.njit(cache=True)
def run_variable_steps(step0: int, n_steps: int, k: int, band: float, static: np.ndarray, c: core.Coefficients,
                       so: core.StructureOperators, vo: core.VehicleOperators, wheels: core.Wheels,
                       coarse: CoarseOperators, ss: core.StructureState, vs: core.VehicleState, rec: core.Record,
                       coarse_rec: core.Record, row0: int, ex: core.Extremes, saved: Snapshot,
                       counts: np.ndarray) -> int:
    """core.run_steps over n_steps steps of dt from step0, taking one step of k dt in place of k steps of dt
    wherever the loads stay in the band; returns the next record row (-step on a failed fine step).

    coarse_rec holds the same arrays as rec with every = rec.every / k (its steps count in k dt); counts
    (steps of dt, steps of k dt kept, steps of k dt undone) is added to.
    """
    end = step0 + n_steps
    step, row = step0, row0
    while step < end:
        if step % k == 0 and step + k <= end and within_band(vs.P, static, band):
            copy_state(ss, vs, ex, saved.structure, saved.vehicle, saved.extremes)
            new_row = core.run_steps(step // k, 1, coarse.coefficients, coarse.structure, coarse.vehicle,
                                     coarse.wheels, ss, vs, coarse_rec, row, ex)
            if new_row >= 0 and within_band(vs.P, static, band):
                row = new_row
                step += k
                counts[1] += 1
                continue
            counts[2] += 1
            copy_state(saved.structure, saved.vehicle, saved.extremes, ss, vs, ex)
        n = min(k - step % k, end - step)
        row = core.run_steps(step, n, c, so, vo, wheels, ss, vs, rec, row, ex)
        if row < 0:
            return row
        step += n
        counts[0] += n
    return row


class CoarseSteps:
    """The coarse-step route of a CoupledStepper (solver.coarse_step_factor > 1)."""

    def __init__(self, system: System, structure: StructureOps, vehicle: VehicleOps, tol: float) -> None:
        sc = system.scenario
        self.k = coarse_step_factor(sc)
        self.band = float(sc.get("solver.coarse_step_load_band", DEFAULT_LOAD_BAND))
        self.static = np.ascontiguousarray(system.vehicle.static_loads, dtype=float)
        self.operators = coarse_operators(system, structure, vehicle, self.k, tol)
        self.saved: Snapshot | None = None
        self.counts = np.zeros(3, dtype=np.int64)  # steps of dt, steps of k dt kept, steps of k dt undone

    def advance(self, step0: int, n_steps: int, fine: tuple, ss: core.StructureState, vs: core.VehicleState,
                record: core.Record, row0: int, ex: core.Extremes) -> int:
        """run_variable_steps with the stepper's fine (coefficients, structure, vehicle, wheels) operators."""
        if record.every % self.k:
            raise ValueError(f"rows every {record.every} steps: coarse steps of {self.k} keep rows only every "
                             "multiple of them")
        if self.saved is None:
            self.saved = snapshot(ss, vs, ex)
        coarse_record = record._replace(every=record.every // self.k)
        return run_variable_steps(step0, n_steps, self.k, self.band, self.static, *fine, self.operators, ss, vs,
                                  record, coarse_record, row0, ex, self.saved, self.counts)
