"""Public Python API: load a scenario, run one speed, run a sweep, summarise it.

    from trainbridge_ros import api
    sc = api.load("single_span", overrides={"train.speed_kmh": 250.0})
    res = api.run(sc)
    print(res.metrics["impact_factor"])
    # solver.history: stream writes the history to solver.history_path as it runs; read it back lazily:
    res = api.load_history("results/history")   # arrays memory-mapped from the .npy files
    table = api.sweep(sc, [100.0, 200.0, 300.0])   # through the study runner (trainbridge_ros.runner)
    api.sweep_summary(sc, table)["rissb_verdict"]

A sweep on more than one process starts its workers with the 'spawn' method, so a script that calls it
must guard its entry point with ``if __name__ == "__main__":`` (Python's multiprocessing rule).
"""

from __future__ import annotations

import os
import tempfile
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from .measured.recording import MeasuredDataError
from .model.errors import ConfigError, HistoryError, SolverError
from .model.history import load_history
from .model.limits import check_pass_counts
from .model.metrics import critical_speeds_kmh, first_span_frequency, rissb_verdict
from .model.scenario import Scenario, load_scenario, parse_value
from .model.solver import RunResult
from .model.solver import run as run_system
from .model.system import build_system
from .model.validity import ImplausibleResultError, check_result, result_arrays
from .runner import Case, CaseStore, StoreError, open_pool, run_cases, scenario_metrics, warm_solver_cache
from .runner.order import speed_order
from .runner.workers import METRIC_COLUMNS

__all__ = ["load", "run", "sweep", "run_many", "speed_cases", "bridge_summary", "sweep_summary", "parse_overrides",
           "Scenario", "RunResult", "ConfigError", "SolverError", "ImplausibleResultError", "MeasuredDataError",
           "StoreError", "ImplausibleResultWarning", "load_history", "HistoryError"]
SUMMARY_PEAKS = ("impact_factor", "dynamic_factor", "unloading_rate", "max_deflection_m", "max_deck_accel_ms2")


class ImplausibleResultWarning(UserWarning):
    """A result outside what railway bridges are designed for (not outside the model's theory)."""


def load(path: str | os.PathLike, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """A validated scenario from a params file (path or shipped name such as 'single_span')."""
    return load_scenario(path, overrides)


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """KEY=VALUE pairs, values parsed as YAML scalars/lists (so 5e-5, true, [1, 2] work)."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError("--set", item, "KEY=VALUE")
        out[key.strip()] = parse_value(value)
    return out


def run(sc: Scenario, progress: Callable[[float], None] | None = None) -> RunResult:
    """One pass of the train at the scenario's speed (monolithic solver), every number checked.

    With `solver.history: stream` the history goes to `solver.history_path` as the run goes, and the
    result's arrays are memory-mapped from there (model/history.py).

    Raises:
        ConfigError: a streamed history's folder cannot take it (before any step).
        SolverError: the integration failed or produced a NaN or an infinity.
        ImplausibleResultError: the deck deflected beyond where small-deflection beam theory holds.
        HistoryError: the streamed history could not be written (a full disk); what was written is kept.
    """
    system = build_system(sc)
    check_pass_counts(system)
    res = run_system(system, progress)
    for message in check_result(sc, result_arrays(res), res.metrics):
        warnings.warn(message, ImplausibleResultWarning, stacklevel=2)
    return res


def speed_cases(sc: Scenario, speeds_kmh: Sequence[float]) -> list[Case]:
    """One runner case per speed, each validated (ConfigError before any work)."""
    cases = [Case.from_scenario(sc, {"train.speed_kmh": float(s)}, labels={"speed_kmh": float(s)})
             for s in speeds_kmh]
    slowest = min(cases, key=lambda c: c.labels["speed_kmh"])  # the most steps; nothing else depends on speed
    check_pass_counts(build_system(slowest.scenario()))
    return cases


def sweep(sc: Scenario, speeds_kmh: Sequence[float], workers: int | None = None,
          progress: Callable[[int, int], None] | None = None, scheduler: str | None = None) -> list[dict[str, Any]]:
    """Metrics of one run per speed, order following speeds_kmh, on local processes or a Dask cluster.

    Raises:
        ConfigError: a speed or the scenario is invalid (before any work).
        SolverError: a speed failed (its error is in the message).
    """
    return run_many(speed_cases(sc, speeds_kmh), workers, progress, scheduler, order=speed_order)


def run_many(cases: Sequence[Case], workers: int | None = None, progress: Callable[[int, int], None] | None = None,
             scheduler: str | None = None, order: Callable[[Sequence[Case], int], list[Case]] | None = None
             ) -> list[dict[str, Any]]:
    """Labels and metrics of every case (all labelled alike), in case order, on one pool (one start-up).

    order(cases, slots): the order to run them in (runner/order.py), so the workers end together.

    Raises:
        SolverError: a case failed (its labels and error are in the message).
    """
    labels = list(cases[0].labels) if cases else []
    with tempfile.TemporaryDirectory(prefix="trainbridge-sweep-") as tmp:
        store = CaseStore(tmp)
        store.open(labels, METRIC_COLUMNS, {"tool": "api.run_many"}, resume=False)
        with open_pool(workers, scheduler, len(cases), warm_up=warm_solver_cache) as pool:
            todo = order(cases, pool.slots) if order else list(cases)
            outcome = run_cases(todo, scenario_metrics, store, pool, progress).in_order_of(cases)
    if outcome.failed:
        raise SolverError("; ".join(", ".join(f"{k} {r[k]:g}" if isinstance(r[k], float) else f"{k} {r[k]}"
                                              for k in labels) + f": {r['error']}" for r in outcome.failed))
    return [{k: v for k, v in r.items() if k in METRIC_COLUMNS or k in labels} for r in outcome.rows]


def bridge_summary(sc: Scenario) -> dict[str, Any]:
    """f1 closed-form (Eq. 8) and FE, and the critical speeds of Eq. 9 for each loading distance."""
    system = build_system(sc)
    f_closed = first_span_frequency(sc)
    f_fe = float(system.structure.deck_frequencies_hz[0])
    return {"f1_closed_form_hz": f_closed, "f1_fe_hz": f_fe,
            "critical_speed_eq9_kmh": critical_speeds_kmh(sc, f_closed),
            "static_wheel_loads_n": system.vehicle.static_loads.tolist(),
            "hertz_coefficient_n_per_m1_5": system.contact.coefficient,
            "deck_rayleigh_alpha_beta": list(system.structure.deck_damping)}


def sweep_summary(sc: Scenario, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The bridge summary plus, over the sweep's rows, each factor's peak and its speed and the RISSB verdict."""
    out: dict[str, Any] = {"scenario": sc["scenario.name"], "source": sc.source, **bridge_summary(sc)}
    for key in SUMMARY_PEAKS:
        best = max(rows, key=lambda r: r[key])
        out[f"peak_{key}"] = best[key]
        out[f"peak_{key}_speed_kmh"] = best["speed_kmh"]
    out["critical_speed_sweep_kmh"] = out["peak_max_deflection_m_speed_kmh"]
    out["static_deflection_m"] = rows[0]["static_deflection_m"]
    limit = sc["metrics.unloading_limit"]
    out["rissb_limit"] = limit
    out["rissb_verdict"] = rissb_verdict(out["peak_unloading_rate"], limit)
    out["speeds_over_limit_kmh"] = [r["speed_kmh"] for r in rows if r["unloading_rate"] >= limit]
    return out
