#!/usr/bin/env python3
"""Speed of the physics core and of the sweep, against baselines measured in the same run.

Prints medians over repeats (the machine is noisy):
- the coupled stepper on the single-span pass at 310 km/h, dt = 1e-4 s: steps/s and real-time factor
  (simulated s per wall s), target >= 10; baseline: the same code interpreted by CPython
  (NUMBA_DISABLE_JIT=1 in a subprocess), timed on a few hundred steps;
- the 39-speed sweep 20:400:10 on all cores, target <= 60 s; baseline: the same sweep on one process.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from trainbridge_ros import api
from trainbridge_ros.model.solver import CoupledStepper, allocate
from trainbridge_ros.model.system import build_system
from trainbridge_ros.tools.sweep import parse_speeds

REPEATS = 7
BASELINE_STEPS = 300


def time_pass(sy, n_steps: int) -> float:
    stepper = CoupledStepper(sy)
    out = allocate(sy, n_steps)
    t0 = time.perf_counter()
    stepper.advance(n_steps, out, 0, 1)
    return time.perf_counter() - t0


def interpreted_step_time() -> float:
    """Seconds per step of the same code with numba disabled (fresh interpreter)."""
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    here = str(Path(__file__).parent)
    code = (f"import sys; sys.path.insert(0, {here!r}); import bench_core as b; from trainbridge_ros import api; "
            "from trainbridge_ros.model.system import build_system; "
            "sy = build_system(api.load('single_span')); print(b.time_pass(sy, b.BASELINE_STEPS))")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1]) / BASELINE_STEPS


def main() -> None:
    sc = api.load("single_span", {"train.speed_kmh": 310.0, "solver.time_step_s": 1e-4})
    sy = build_system(sc)
    time_pass(sy, 100)  # compile / load the cache
    walls = [time_pass(sy, sy.n_steps) for _ in range(REPEATS)]
    wall = statistics.median(walls)
    sim = sy.n_steps * sy.dt
    per_step = wall / sy.n_steps
    base = interpreted_step_time()
    print(f"core: single span, 310 km/h, dt = 1e-4 s, {sy.n_steps} steps ({sim:.3f} s simulated), "
          f"{sy.structure.n_dof} structure + {sy.vehicle.n_dof} vehicle DOFs")
    print(f"  median wall {wall * 1e3:.1f} ms (min {min(walls) * 1e3:.1f}, max {max(walls) * 1e3:.1f}) over {REPEATS}")
    print(f"  {1 / per_step:,.0f} steps/s, {per_step * 1e6:.1f} us/step, real-time factor {sim / wall:.1f} "
          f"(target >= 10)")
    print(f"  baseline, same code interpreted (numba off): {base * 1e6:.0f} us/step "
          f"-> compiled core is {base / per_step:.0f}x faster")

    speeds = parse_speeds("20:400:10")
    workers = os.cpu_count() or 1
    t0 = time.perf_counter()
    api.sweep(sc, speeds, workers=workers)
    par = time.perf_counter() - t0
    t0 = time.perf_counter()
    api.sweep(sc, speeds, workers=1)
    ser = time.perf_counter() - t0
    print(f"sweep 20:400:10 ({len(speeds)} speeds): {par:.1f} s on {workers} processes (target <= 60 s); "
          f"one process {ser:.1f} s -> {ser / par:.2f}x")


if __name__ == "__main__":
    main()
