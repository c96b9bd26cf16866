#!/usr/bin/env python3
"""Speed of the physics core and of the sweep, each against a baseline measured in the same run.

Prints medians over repeats of the CPU time of the stepping process (the machine is shared and noisy: CPU
time, unlike wall time, does not count the time other processes hold the core):
- cost per step for trains of 2 (the paper case), 10, 20 and 50 cars, and the static reference, this
  checkout against the committed pre-change core (BASELINE_COMMIT, checked out with `git archive` into
  a temp folder and run in a subprocess), over the pass's first steps in both, targets: linear in the train,
  static reference <= 10 % of the run; and for 50 cars this core's whole pass, target <= 0.2 ms per step (a
  step's cost follows the contact Newton's updates, see whole_pass_50_cars);
- the paper case (single span, 310 km/h, dt = 1e-4 s, the shipped mesh): real-time factor, target >= 40;
  and the routes measured against it, each with every reported factor's change (allowed: 0.3 %): dt = 2e-4 s,
  coarser rail meshes with the element-interior flexibility (track.interior_flexibility), and coarse steps
  while the wheel loads stay near static (solver.coarse_step_factor; benchmarks/bench_paper_routes.py
  measures where the time-step error comes from);
- peak memory (RSS) of a whole 50-car pass with its history decimated, target <= 500 MB;
- the 39-speed sweep 20:400:10 on all cores, target <= 60 s; baseline: the same sweep on one process.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from targets import state  # benchmarks/targets.py: the script's folder is on sys.path

ROOT = Path(__file__).resolve().parents[1]
BASELINE_COMMIT = "035eb5a"  # the last commit before issue 11's core changes (dense inverse columns)
ROUND_START_COMMIT = "8fece5f"  # the core before the per-row band solve and row-span products (paper-case baseline)
REPEATS = 5
CASES = {2: 7628, 10: 2000, 20: 500, 50: 200}  # cars -> timed steps (2 cars: the whole paper pass)
FACTORS = ("impact_factor", "dynamic_factor", "unloading_rate", "max_deflection_m")
# the paper case's routes: label, overrides of the shipped scenario
PAPER_ROUTES = (
    ("shipped: 4 rail elements per bay, dt = 1e-4 s", {}),
    ("dt = 2e-4 s", {"solver.time_step_s": 2e-4}),
    ("1 rail element per bay + interior flexibility",
     {"track.rail_elements_per_segment": 1, "track.interior_flexibility": True}),
    ("3 rail elements per bay + interior flexibility",
     {"track.rail_elements_per_segment": 3, "track.interior_flexibility": True}),
    ("steps of 4 dt while every wheel load is within 30 % of static",
     {"solver.coarse_step_factor": 4, "solver.coarse_step_load_band": 0.3, "solver.record_every": 4}),
    ("steps of 4 dt while every wheel load is within 50 % of static",
     {"solver.coarse_step_factor": 4, "solver.coarse_step_load_band": 0.5, "solver.record_every": 4}),
    ("3 rail elements per bay + interior flexibility + steps of 4 dt within 30 %",
     {"track.rail_elements_per_segment": 3, "track.interior_flexibility": True, "solver.coarse_step_factor": 4,
      "solver.record_every": 4}),
    ("1 rail element per bay + interior flexibility + steps of 4 dt within 30 %",
     {"track.rail_elements_per_segment": 1, "track.interior_flexibility": True, "solver.coarse_step_factor": 4,
      "solver.record_every": 4}),
)
# the scaling table and the 50-car memory run use the baseline commit's rail mesh (1 element per bay, as in
# issue 11's figures), so the ratio compares cores, not meshes; paper_case() runs the shipped mesh (4 per bay)
RAIL_ELEMENTS_PER_BAY = 1


def train_overrides(n_cars: int, rail_elements_per_bay: int | None = None) -> dict[str, object]:
    """n_cars on the single span, with approach and exit tracks long enough for the whole train; the shipped
    rail mesh unless rail_elements_per_bay is given."""
    mesh = {} if rail_elements_per_bay is None else {"track.rail_elements_per_segment": rail_elements_per_bay}
    if n_cars <= 2:
        return {"train.n_cars": n_cars, **mesh}
    track = float(np.ceil((26.0 * n_cars + 20.0) / 1.25) * 1.25)
    return {"train.n_cars": n_cars, "track.approach_length_m": track, "track.exit_length_m": track, **mesh}


def measure(n_cars: int, n_steps: int, config: str, with_static: bool = True,
            rail_elements_per_bay: int | None = RAIL_ELEMENTS_PER_BAY) -> dict[str, float]:
    """CPU seconds per step (median), operator set-up and static reference of one train, in this process
    (rail_elements_per_bay None: the shipped mesh).

    The stepping is timed by the CPU time of this thread (the compiled core runs in it alone): OpenBLAS's idle
    worker threads spin for about 0.1 s after each call made while the operators are built, and the process's
    CPU time counted that spin into a 200-step run (50 cars: 0.6 ms per step against 0.3 ms in this thread).
    """
    from trainbridge_ros.model.scenario import load_scenario
    from trainbridge_ros.model.solver import CoupledStepper, allocate
    from trainbridge_ros.model.static import static_reference
    from trainbridge_ros.model.system import build_system

    sc = load_scenario(config, train_overrides(n_cars, rail_elements_per_bay))
    system = build_system(sc)
    CoupledStepper(system).advance(10, allocate(system, 10), 0, 1)  # compile / load the cache
    step_cpu, setups = [], []
    for _ in range(REPEATS):
        t0 = time.process_time()
        stepper = CoupledStepper(system)
        setups.append(time.process_time() - t0)
        out = allocate(system, n_steps)
        t1 = time.thread_time()
        stepper.advance(n_steps, out, 0, 1)
        step_cpu.append(time.thread_time() - t1)
    t0 = time.process_time()
    if with_static:
        static_reference(system, sc["metrics.static_position_step_m"])
    return {"per_step": statistics.median(step_cpu) / n_steps, "setup": statistics.median(setups),
            "static": time.process_time() - t0 if with_static else float("nan"), "n_steps_pass": system.n_steps,
            "n_dof": system.structure.n_dof, "n_wheels": system.vehicle.n_wheels}


def pass_blocks(n_cars: int, block: int = 200) -> list[float]:
    """CPU seconds per step of each block of `block` steps through one whole pass of this checkout's core (the
    stepping thread, in this process)."""
    from trainbridge_ros.model.scenario import load_scenario
    from trainbridge_ros.model.solver import CoupledStepper, allocate
    from trainbridge_ros.model.system import build_system

    system = build_system(load_scenario("single_span", train_overrides(n_cars, RAIL_ELEMENTS_PER_BAY)))
    CoupledStepper(system).advance(10, allocate(system, 10), 0, 1)  # compile / load the cache
    stepper, out = CoupledStepper(system), allocate(system, block)
    per_step, done = [], 0
    while done < system.n_steps:
        k = min(block, system.n_steps - done)
        t0 = time.thread_time()
        stepper.advance(k, out, 0, 10**9)
        per_step.append((time.thread_time() - t0) / k)
        done += k
    return per_step


def whole_pass_50_cars() -> float:
    """The 50-car target over a whole pass (BLAS on one thread, fresh process); returns the mean s per step.

    A block's cost follows how many updates the contact Newton makes (1 or 2): 2.00 per step over the first 600
    steps, 1.04-1.3 over steps 800-2000, 1.72 over the pass (counted with an instrumented copy of run_steps).
    Blocks of 2.00 took about 20 us per step more than blocks of 1.06 when every update factorised the Newton
    matrix; the second update now reuses the first one's factor (core.solve_contact). The first ~800 steps
    also carry some 60 subnormal structure DOFs (the response's far tail): about 30 us per step more again."""
    blocks = run_in(ROOT, "b.pass_blocks(50)")
    mean = statistics.fmean(blocks)
    print(f"  50 cars, the whole pass ({len(blocks)} blocks of 200 steps, stepping thread): mean "
          f"{1e3 * mean:.3f} ms per step (target <= 0.2); blocks: median {1e3 * statistics.median(blocks):.3f}, "
          f"first 4 {', '.join(f'{1e3 * x:.3f}' for x in blocks[:4])}, 5th to 10th "
          f"{', '.join(f'{1e3 * x:.3f}' for x in blocks[4:10])}; load average {os.getloadavg()[0]:.1f}")
    state("50 cars: whole pass <= 0.2 ms per step", f"{1e3 * mean:.3f} ms per step", mean <= 0.2e-3)
    return mean


def baseline_checkout(commit: str = BASELINE_COMMIT) -> Path:
    """`commit` unpacked into a temp folder (kept between runs, so its numba cache is reused)."""
    where = Path(tempfile.gettempdir()) / f"trainbridge_baseline_{commit}"
    if not (where / "trainbridge_ros").is_dir():
        where.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", commit], check=True,
                                 capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(where)], input=archive, check=True)
    return where


def run_in(checkout: Path, call: str) -> object:
    """What `call` (an expression on this module, imported as b) returns, run by the trainbridge_ros of
    `checkout` in a fresh interpreter with BLAS on one thread (so no idle BLAS thread spins beside it)."""
    from trainbridge_ros.fork_server import BLAS_THREAD_VARS  # this checkout's: the child imports only this file

    env = {**os.environ, **dict.fromkeys(BLAS_THREAD_VARS, "1"), "PYTHONPATH": str(checkout)}
    code = (f"import sys, json; sys.path.insert(0, {str(Path(__file__).parent)!r}); import bench_core as b; "
            f"print(json.dumps({call}))")
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=checkout, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def measure_in(checkout: Path, n_cars: int, n_steps: int, with_static: bool = True,
               rail_elements_per_bay: int | None = RAIL_ELEMENTS_PER_BAY) -> dict[str, float]:
    """measure() run by the trainbridge_ros of `checkout` (run_in)."""
    config = str(checkout / "config" / "single_span.yaml")
    return run_in(checkout, f"b.measure({n_cars}, {n_steps}, {config!r}, {with_static}, {rail_elements_per_bay})")


def scaling() -> dict[int, dict[str, float]]:
    """The table: each train's first CASES steps in both cores (the speed-up compares the same steps), and for 50
    cars, where a sample's cost depends on where in the pass it lies (whole_pass_50_cars), this core's whole
    pass too."""
    base_dir = baseline_checkout()
    print(f"cost per step against the pre-change core ({BASELINE_COMMIT}), CPU time, median of repeats "
          f"(load average {os.getloadavg()[0]:.1f}); sample: the pass's first steps (2 cars: the whole pass), "
          "the baseline's 50 cars its first 100:")
    print("  cars  DOFs wheels  steps |  this us/step  baseline us/step  speed-up | static s (share of a pass) "
          "baseline")
    mine = {}
    for n_cars, n_steps in CASES.items():
        new = measure_in(ROOT, n_cars, n_steps)
        # the old static reference of long trains takes minutes and gigabytes (50 cars: 57 s, 6.9 GB)
        old = measure_in(base_dir, n_cars, min(n_steps, 100) if n_cars == 50 else n_steps, n_cars <= 10)
        mine[n_cars] = new
        share = new["static"] / (new["static"] + new["per_step"] * new["n_steps_pass"])
        static_old = f"{old['static']:.2f}" if n_cars <= 10 else "not run"
        print(f"  {n_cars:4d} {new['n_dof']:5d} {new['n_wheels']:6d} {n_steps:6d} | {new['per_step'] * 1e6:12.1f} "
              f"{old['per_step'] * 1e6:17.1f} {old['per_step'] / new['per_step']:8.1f}x | "
              f"{new['static']:.3f} ({100 * share:.1f} %) {static_old}")
    whole = whole_pass_50_cars()
    print(f"  {50:4d} {mine[50]['n_dof']:5d} {mine[50]['n_wheels']:6d} {'pass':>6} | {whole * 1e6:12.1f}"
          f"{'':>17}  (the whole pass: the 50-car figure against the target)")
    per_wheel = [mine[c]["per_step"] / (mine[c]["n_dof"] + mine[c]["n_wheels"]) * 1e9 for c in CASES]
    print(f"  ns per (DOF + wheel) per step: {', '.join(f'{x:.1f}' for x in per_wheel)} (linear: about constant)")
    print(f"  50 cars: {whole * 1e3:.3f} ms per step over the whole pass (target <= 0.2); its first "
          f"{CASES[50]} steps {mine[50]['per_step'] * 1e3:.3f}")
    return mine


def paper_case() -> None:
    """Real-time factor (CPU time) of each route and every reported factor's change against the shipped run."""
    from trainbridge_ros import api
    from trainbridge_ros.model.solver import CoupledStepper, allocate
    from trainbridge_ros.model.system import build_system

    start = baseline_checkout(ROUND_START_COMMIT)
    ratios = []
    for _ in range(3):  # alternate, so a change of load hits both
        new = measure_in(ROOT, 2, CASES[2], False, None)["per_step"]
        old = measure_in(start, 2, CASES[2], False, None)["per_step"]
        ratios.append(old / new)
    print(f"paper case at the shipped mesh: {1e6 * new:.1f} us/step, the core of {ROUND_START_COMMIT} "
          f"{1e6 * old:.1f} us/step; speed-up {statistics.median(ratios):.2f}x (median of 3 alternations)")
    ref = None
    print(f"paper case, 310 km/h (load average {os.getloadavg()[0]:.1f}); real-time factor from the stepping "
          "thread's CPU time, "
          "target >= 40; factor changes allowed 0.3 %:")
    for label, overrides in PAPER_ROUTES:
        sc = api.load("single_span", overrides)
        system = build_system(sc)
        cpu, every = [], sc["solver.record_every"]
        for _ in range(REPEATS):
            stepper = CoupledStepper(system)
            out = allocate(system, system.n_steps // every)
            t0 = time.thread_time()  # the stepping thread, as measure(): idle BLAS threads spin beside it
            stepper.advance(system.n_steps, out, 0, every)
            cpu.append(time.thread_time() - t0)
        rtf = system.n_steps * system.dt / statistics.median(cpu)
        m = api.run(sc).metrics
        ref = ref or m
        change = ", ".join(f"{k} {100 * (m[k] - ref[k]) / ref[k]:+.2f} %" for k in FACTORS)
        print(f"  {label}: {1e6 * statistics.median(cpu) / system.n_steps:.1f} us/step, real-time factor {rtf:.1f}; "
              f"{change}")


def memory_50_cars() -> None:
    """Peak RSS of a whole 50-car pass in a child process, history kept every 10th step: the child's own, taken
    in it (RUSAGE_CHILDREN in this process is the largest of every child waited for, and a child that finds
    numba's cache stale compiles the core first: 448 MB reported once for this pass's 272)."""
    here = str(Path(__file__).parent)
    code = (f"from trainbridge_ros import api; import resource, sys; sys.path.insert(0, {here!r}); "
            "import bench_core as b; ov = b.train_overrides(50, b.RAIL_ELEMENTS_PER_BAY); "
            "ov['solver.record_every'] = 10; r = api.run(api.load('single_span', ov)); "
            "print(r.metrics['impact_factor'], len(r.t), resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)")
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    wall = time.perf_counter() - t0
    rss = float(out[2]) / 1024
    print(f"50-car pass, history every 10th step ({out[1]} rows), metrics on every step: {wall:.0f} s wall, "
          f"peak RSS {rss:.0f} MB (target <= 500)")


def sweep() -> None:
    from trainbridge_ros import api
    from trainbridge_ros.runner import warm_solver_cache
    from trainbridge_ros.tools.sweep import parse_speeds

    sc = api.load("single_span", {"train.speed_kmh": 310.0, "solver.time_step_s": 1e-4})
    speeds = parse_speeds("20:400:10")
    workers = os.cpu_count() or 1
    warm_solver_cache()  # loaded in this process before either timing: the one-process run found it loaded
    t0 = time.perf_counter()
    api.sweep(sc, speeds, workers=workers)
    par = time.perf_counter() - t0
    t0 = time.perf_counter()
    api.sweep(sc, speeds, workers=1)
    ser = time.perf_counter() - t0
    print(f"sweep 20:400:10 ({len(speeds)} speeds): {par:.1f} s on {workers} processes (target <= 60 s); "
          f"one process {ser:.1f} s -> {ser / par:.2f}x (one pair, not interleaved, load average "
          f"{os.getloadavg()[0]:.1f}: the 2-worker target is bench_sweep.py's, on interleaved pairs of the command)")


def main() -> None:
    memory_50_cars()
    scaling()
    paper_case()
    sweep()


if __name__ == "__main__":
    main()
