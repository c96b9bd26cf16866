#!/usr/bin/env python3
"""Real-time factor of the ROS graph (one process, separate processes) next to the monolithic solver.

Single-span pass at 310 km/h, dt = 1e-4 s, coupling every coupling.substeps steps, for the paper case
and a 10-car train; targets: one process >= 0.5, separate processes >= 0.3 of the monolithic solver's
real-time factor, each graph run against the monolithic run just before it (median of REPEATS ratios:
the load of a shared machine moves within a minute); the graph's figure is sim time
over wall time from its first step to its last acknowledgement (start-up and bag closing excluded), as
sim_node reports it. Runs on a private ROS domain, localhost only.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from trainbridge_ros import api
from trainbridge_ros.model.solver import CoupledStepper, allocate
from trainbridge_ros.model.system import build_system

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_core import train_overrides  # noqa: E402 - the benchmarks folder is no package
from targets import state  # noqa: E402 - benchmarks/targets.py: the script's folder is on sys.path

REPEATS = 3


TARGETS = {"one_process": 0.5, "multi_process": 0.3}  # fraction of the monolithic solver's real-time factor
CASES = {"paper case (2 cars)": 2, "10 cars": 10}


def graph_run(mode: str, overrides: dict[str, object], compression: str = "none") -> tuple[float, float]:
    """(real-time factor, bag bytes per simulated second) of one run."""
    domain = os.environ.get("TB_TEST_DOMAIN_ID") or str(150 + os.getpid() % 50)
    env = {**os.environ, "ROS_DOMAIN_ID": domain, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    with tempfile.TemporaryDirectory() as d:
        params = [arg for key, value in {**overrides, "monitor.bag_compression": compression}.items()
                  for arg in ("-p", f"{key}:={value}")]
        out = subprocess.run([sys.executable, "-m", "trainbridge_ros.nodes.sim_node", "--ros-args", "-p",
                              f"monitor.bag_dir:={d}", "-p", f"sim.mode:={mode}", *params], env=env, check=True,
                             timeout=600, capture_output=True, text=True).stdout
        summary = json.loads(next(Path(d).glob("*_summary.json")).read_text())
        size = sum(f.stat().st_size for f in Path(summary["bag"]).iterdir())
        return float(re.search(r"real-time factor ([0-9.]+);", out).group(1)), size / summary["sim_time_s"]


def monolithic_rtf(overrides: dict[str, object]) -> float:
    system = build_system(api.load("single_span", overrides))
    stepper = CoupledStepper(system)
    out = allocate(system, system.n_steps)
    t0 = time.perf_counter()
    stepper.advance(system.n_steps, out, 0, 1)
    return system.n_steps * system.dt / (time.perf_counter() - t0)


def load_average() -> str:
    return " ".join(f"{x:.1f}" for x in os.getloadavg())


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cars", type=int, nargs="+", choices=sorted(CASES.values()), default=list(CASES.values()),
                        help="the trains to time (default: all)")
    cars = parser.parse_args(argv).cars
    sc = api.load("single_span")
    print(f"single span, 310 km/h, dt = {sc['solver.time_step_s']:g} s, coupling every "
          f"{sc['coupling.substeps']} steps; median of {REPEATS}; load average {load_average()} (1, 5, 15 min)")
    for name, n_cars in CASES.items():
        if n_cars not in cars:
            continue
        overrides = train_overrides(n_cars)
        # interleaved: a shared machine's load moves within a minute, so each graph run is set against the
        # monolithic run just before it, and the median is taken of those ratios
        monolithic_rtf(overrides)  # untimed: a cold numba cache compiles here, not inside the first timed run
        monos, runs = [], {mode: [] for mode in TARGETS}
        for _ in range(REPEATS):
            monos.append(monolithic_rtf(overrides))
            for mode in TARGETS:
                rtf, size = graph_run(mode, overrides)
                runs[mode].append((rtf, rtf / monos[-1], size))
        print(f"  {name}: monolithic solver      real-time factor {statistics.median(monos):6.2f} "
              f"({', '.join(f'{m:.2f}' for m in monos)})")
        for mode, target in TARGETS.items():
            rtf, ratio = (statistics.median(r[i] for r in runs[mode]) for i in (0, 1))
            print(f"  {name}: graph, {mode:13s}  real-time factor {rtf:6.2f}: {ratio:.3f} of the monolithic "
                  f"solver (target >= {target:g}; each run {', '.join(f'{r[1]:.3f}' for r in runs[mode])}); "
                  f"bag {runs[mode][0][2] / 1e6:.2f} MB per simulated s")
            state(f"graph {mode} on the {name}, >= {target:g} of the monolithic pace", f"{ratio:.3f}", ratio >= target)
        _, packed = graph_run("one_process", overrides, "zstd")
        print(f"  {name}: bag with monitor.bag_compression: zstd: {packed / 1e6:.2f} MB per simulated s")
    print(f"load average at the end {load_average()}")


if __name__ == "__main__":
    main()
