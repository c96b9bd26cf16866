"""The monolithic reference solver: the whole train–track–bridge system in one process, no ROS."""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from . import core
from .deck_points import deck_points
from .errors import SolverError
from .history import allocate, open_history
from .metrics import impact_factor, load_factors, rissb_verdict
from .operators import StructureOps, VehicleOps, wheel_set
from .result import RunResult
from .static import initial_state, static_reference
from .system import System
from .variable_step import CoarseSteps, coarse_step_factor

__all__ = ["RunResult", "CoupledStepper", "allocate", "run", "finish", "contact_failure", "CHUNK_STEPS",
           "NEWTON_TOL"]
CHUNK_STEPS = 2000  # steps per call of the core; a streamed history holds one chunk of rows in memory
NEWTON_TOL = 1e-9  # relative to the largest static wheel load


class CoupledStepper:
    """Owns the factorised operators and the state; advances the whole coupled system in chunks."""

    def __init__(self, system: System) -> None:
        self.system = system
        self.structure_ops = StructureOps(system.structure, system.scheme)
        self.vehicle_ops = VehicleOps(system.vehicle, system.scheme)
        self.state = initial_state(system)
        self.step = 0
        self.tol = NEWTON_TOL * float(np.max(system.vehicle.static_loads))
        self.wheels = wheel_set(system, self.structure_ops, self.vehicle_ops, self.tol)
        self.kernel_ops = (self.structure_ops.operators, self.vehicle_ops.operators(self.wheels.band))
        # solver.coarse_step_factor > 1: steps of k dt while every wheel load stays near static (variable_step.py)
        self.coarse = (CoarseSteps(system, self.structure_ops, self.vehicle_ops, self.tol)
                       if coarse_step_factor(system.scenario) > 1 else None)
        st, nw = system.structure, system.vehicle.n_wheels
        margin = system.scenario["metrics.wheel_window_margin_m"]
        n_deck, n_bodies = len(st.deck_nodes), len(system.vehicle.body_dofs)
        n_points = len(self.structure_ops.deck_points.x)
        self.extremes = core.Extremes(
            deck_max=np.full(n_points, -np.inf), deck_acc_max=np.zeros(n_deck), body_acc_max=np.zeros(n_bodies),
            wheel_hi=np.full(nw, -np.inf), wheel_lo=np.full(nw, np.inf),
            window=np.array([st.bridge_start - margin, st.bridge_end + margin]), deck_rot_max=np.zeros(n_deck))
        s = self.state
        self.structure_state = core.StructureState(s["u"], s["v"], s["a"])
        self.vehicle_state = core.VehicleState(s["z"], s["zd"], s["zdd"], s["P"], s["P_older"])

    def advance(self, n_steps: int, out: dict[str, np.ndarray], rec: int, record_every: int) -> int:
        """Advance n_steps, recording into `out` from row rec; returns the next row."""
        record = core.Record(out["t"], out["deck"], out["deck_acc"], out["p"], out["rail"], out["body_acc"],
                             record_every)
        if self.coarse is None:
            new_rec = core.run_steps(self.step, n_steps, self.structure_ops.coeffs, *self.kernel_ops, self.wheels,
                                     self.structure_state, self.vehicle_state, record, rec, self.extremes)
        else:
            fine = (self.structure_ops.coeffs, *self.kernel_ops, self.wheels)
            new_rec = self.coarse.advance(self.step, n_steps, fine, self.structure_state, self.vehicle_state, record,
                                          rec, self.extremes)
        if new_rec < 0:
            raise contact_failure(-new_rec, self.system.dt)
        self.step += n_steps
        return new_rec


def contact_failure(step: int, dt: float) -> SolverError:
    """The error raised when the contact Newton iteration does not converge."""
    return SolverError(f"wheel-rail contact iteration did not converge at step {step} "
                       f"(t = {step * dt:.5f} s); reduce solver.time_step_s")


def run(system: System, progress: Callable[[float], None] | None = None, history: str | None = None) -> RunResult:
    """Integrate the whole pass and evaluate its metrics (from every step, whatever the history keeps).

    Args:
        history: where the kept rows go (model/history.open_history): None for the scenario's
            solver.history; runs in a pool pass MEMORY or NO_HISTORY, never one streamed folder for many.
    """
    recorder = open_history(system, CHUNK_STEPS, history)
    every = system.scenario["solver.record_every"]
    with recorder:  # a run that stops leaves a streamed history marked incomplete, holding what was written
        stepper = CoupledStepper(system)
        done = 0
        while done < system.n_steps:
            n = min(CHUNK_STEPS, system.n_steps - done)
            out, row0 = recorder.buffers(n)
            recorder.commit(stepper.advance(n, out, row0, every), done + n)
            done += n
            if progress:
                progress(done / system.n_steps)
        result = finish(system, recorder.arrays(), stepper.extremes)
        recorder.complete(result)
    return result


def finish(system: System, rows: Mapping[str, np.ndarray], ex: core.Extremes) -> RunResult:
    """A RunResult of the kept rows (RunResult field -> array) with the metrics of every step (ex)."""
    sc, st, veh = system.scenario, system.structure, system.vehicle
    ref = static_reference(system, sc["metrics.static_position_step_m"])
    point = int(np.argmax(ex.deck_max))
    peak = float(ex.deck_max[point])
    m: dict[str, float | str] = {
        "speed_kmh": sc["train.speed_kmh"],
        "max_deflection_m": peak,
        "max_deflection_x_m": float(deck_points(st).x[point]),
        "static_deflection_m": ref["max"],
        "static_deflection_x_m": ref["x"],
        "impact_factor": impact_factor(peak, ref["max"]),
        "max_deck_accel_ms2": float(ex.deck_acc_max.max()),
        "max_body_accel_ms2": float(ex.body_acc_max.max()) if len(veh.body_dofs) else 0.0,
        "max_end_rotation_rad": float(max(ex.deck_rot_max[0], ex.deck_rot_max[-1])),
    }
    m.update(load_factors(ex.wheel_hi, ex.wheel_lo, veh.static_loads))
    limit = sc["metrics.unloading_limit"]
    m["rissb_verdict"] = rissb_verdict(m["unloading_rate"], limit)
    return RunResult(**rows, deck_x=st.deck_x, static_loads=veh.static_loads, static_deck_envelope=ref["envelope"],
                     wheel_names=veh.wheel_names, metrics=m)
