"""The standard worker (one monolithic run of a case's scenario) and the warm-up of its compiled core."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

from numba.core.dispatcher import Dispatcher

from ..model.history import NO_HISTORY
from ..model.limits import check_pass_counts
from ..model.solver import run as run_system
from ..model.system import build_system
from ..model.validity import check_result, result_arrays
from ..model.warmup import compile_coarse_steps, compile_single_rate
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
    """Load the default solver's kernels from numba's on-disk cache before workers start (the fork server runs
    this once and forks its workers with them loaded); with a cold or stale cache, compile the coarse-step
    kernels too, so that they are compiled once here and not in every worker.

    From a warm cache the coarse-step kernels (0.15 s) load instead at a worker's first case that steps coarse,
    in every worker at once: off the start of every pool whose cases do not (the fork server's warm-up is the
    2-worker sweep's path to its first case).
    """
    compile_single_rate()
    if core_compiled_here():
        compile_coarse_steps()


def core_compiled_here() -> bool:
    """Whether a kernel of the model was compiled in this process rather than loaded from numba's cache."""
    kernels = [v for name, module in list(sys.modules.items()) if name.startswith("trainbridge_ros.model.")
               for v in vars(module).values() if isinstance(v, Dispatcher)]
    return any(sum(k.stats.cache_misses.values()) for k in kernels)
