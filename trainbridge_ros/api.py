"""Public Python API: load a scenario, run one speed, run a sweep.

    from trainbridge_ros import api
    sc = api.load("single_span", overrides={"train.speed_kmh": 250.0})
    res = api.run(sc)
    print(res.metrics["impact_factor"])
    table = api.sweep(sc, [100.0, 200.0, 300.0])
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from .model.metrics import critical_speeds_kmh, first_span_frequency
from .model.scenario import Scenario, load_scenario
from .model.solver import RunResult
from .model.solver import run as run_system
from .model.system import build_system

__all__ = ["load", "run", "sweep", "bridge_summary", "Scenario", "RunResult"]


def load(path: str | os.PathLike, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """A validated scenario from a params file (path or shipped name such as 'single_span')."""
    return load_scenario(path, overrides)


def run(sc: Scenario, progress: Callable[[float], None] | None = None) -> RunResult:
    """One pass of the train at the scenario's speed (monolithic solver)."""
    return run_system(build_system(sc), progress)


def _metrics_at(args: tuple[Scenario, float]) -> dict[str, Any]:
    sc, speed = args
    return run(sc.with_overrides({"train.speed_kmh": speed})).metrics


def sweep(sc: Scenario, speeds_kmh: Sequence[float], workers: int | None = None,
          progress: Callable[[int, int], None] | None = None) -> list[dict[str, Any]]:
    """Metrics of one run per speed, in parallel over processes; order follows speeds_kmh."""
    for s in speeds_kmh:  # validate every speed before any work
        sc.with_overrides({"train.speed_kmh": s})
    build_system(sc)
    workers = workers or min(len(speeds_kmh), os.cpu_count() or 1)
    rows: list[dict[str, Any]] = []
    if workers == 1:
        for i, s in enumerate(speeds_kmh):
            rows.append(_metrics_at((sc, s)))
            if progress:
                progress(i + 1, len(speeds_kmh))
        return rows
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for i, row in enumerate(pool.map(_metrics_at, [(sc, s) for s in speeds_kmh])):
            rows.append(row)
            if progress:
                progress(i + 1, len(speeds_kmh))
    return rows


def bridge_summary(sc: Scenario) -> dict[str, Any]:
    """f1 closed-form (Eq. 8) and FE, and the critical speeds of Eq. 9 for each loading distance."""
    sy = build_system(sc)
    f_closed = first_span_frequency(sc)
    f_fe = float(sy.structure.deck_frequencies_hz[0])
    return {"f1_closed_form_hz": f_closed, "f1_fe_hz": f_fe,
            "critical_speed_eq9_kmh": critical_speeds_kmh(sc, f_closed),
            "static_wheel_loads_n": sy.vehicle.static_loads.tolist(),
            "hertz_coefficient_n_per_m1_5": sy.contact.coefficient,
            "deck_rayleigh_alpha_beta": list(sy.structure.deck_damping)}
