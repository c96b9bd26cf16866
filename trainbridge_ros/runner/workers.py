"""The standard worker (one monolithic run of a case's scenario) and the warm-up of its compiled core."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..model.history import NO_HISTORY
from ..model.limits import check_pass_counts
from ..model.solver import run as run_system
from ..model.system import build_system
from ..model.validity import check_result, result_arrays
from ..model.warmup import compile_monolithic
from .case import Case

# what scenario_metrics stores, after the speed_kmh label
METRIC_COLUMNS = ["impact_factor", "dynamic_factor", "unloading_rate", "max_deflection_m", "max_deflection_x_m",
                  "static_deflection_m", "static_deflection_x_m", "max_wheel_load_n", "min_wheel_load_n",
                  "max_deck_accel_ms2", "max_body_accel_ms2", "rissb_verdict"]


def scenario_metrics(case: Case, progress: Callable[[float], None] | None = None) -> dict[str, Any]:
    """The headline metrics of one pass of the case's scenario (model/solver.py `finish`); progress gets the
    fraction done after each chunk of steps."""
    sc = case.scenario()
    system = build_system(sc)
    check_pass_counts(system)
    result = run_system(system, progress, history=NO_HISTORY)  # only the metrics leave: every row checked, none kept
    check_result(sc, result_arrays(result), result.metrics)
    return dict(result.metrics)


def warm_solver_cache() -> None:
    """Compile (or load from numba's on-disk cache) the stepping kernels before workers start."""
    compile_monolithic()
