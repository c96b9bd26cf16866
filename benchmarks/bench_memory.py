#!/usr/bin/env python3
"""Peak memory of a long pass by where its time history goes, each run in a fresh interpreter.

The 50-car pass on the single span (bench_core's train and rail mesh, 310 km/h, dt = 1e-4 s) three ways:
every step kept in memory (the baseline), every 10th step kept in memory, and every step streamed to disk
(`solver.history: stream`). Prints per run the peak RSS (the child's own ru_maxrss, taken before anything
reads the history back), the child's CPU time (import, build and run: steadier than wall time on a shared
machine), the wall time of api.run, rows and bytes kept; target: the streamed run <= 500 MB. Then checks
that the metrics are bitwise the same in all three (they are taken on every step in the core) and that the
streamed files hold bitwise the in-memory rows (SHA-256 of each quantity, computed after the peak).

    python benchmarks/bench_memory.py [--cars 50]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from targets import state  # benchmarks/targets.py: the script's folder is on sys.path

HERE = Path(__file__).resolve().parent
TARGET_MB = 500.0
QUANTITIES = ("t", "deck_deflection", "deck_acceleration", "wheel_loads", "rail_deflection", "body_acceleration",
              "wheel_x")
CHILD = """
import hashlib, json, resource, sys, time

sys.path.insert(0, {here!r})
import numpy as np
import bench_core
from trainbridge_ros import api
overrides = bench_core.train_overrides({cars}, bench_core.RAIL_ELEMENTS_PER_BAY)
overrides.update({extra!r})
t0 = time.perf_counter()
res = api.run(api.load("single_span", overrides))
wall = time.perf_counter() - t0
usage = resource.getrusage(resource.RUSAGE_SELF)
peak_mb, cpu = usage.ru_maxrss / 1024, usage.ru_utime + usage.ru_stime  # before the history is read back
digests, kept = {{}}, 0
for name in {quantities!r}:
    values = getattr(res, name)
    kept += values.nbytes
    h = hashlib.sha256()
    for start in range(0, len(values), 20000):
        h.update(np.ascontiguousarray(values[start:start + 20000]).tobytes())
    digests[name] = h.hexdigest()
print(json.dumps({{"peak_mb": peak_mb, "wall_s": wall, "cpu_s": cpu, "rows": len(res.t), "kept_bytes": kept,
                  "metrics": {{k: float(v).hex() if isinstance(v, float) else v for k, v in res.metrics.items()}},
                  "digests": digests}}))
"""


def run_child(cars: int, extra: dict[str, object]) -> dict[str, object]:
    """One pass in a fresh interpreter; its JSON line."""
    code = CHILD.format(here=str(HERE), cars=cars, extra=extra, quantities=QUANTITIES)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cars", type=int, default=50, help="cars in the train (default 50)")
    args = ap.parse_args()
    run_child(2, {"solver.record_every": 10})  # warm-up: numba's cache loaded or filled, not timed
    with tempfile.TemporaryDirectory(prefix="bench_memory_") as tmp:
        folder = str(Path(tmp) / "history")
        runs = {
            "memory, every step (baseline)": run_child(args.cars, {"solver.record_every": 1}),
            "memory, every 10th step": run_child(args.cars, {"solver.record_every": 10}),
            "stream, every step": run_child(args.cars, {"solver.record_every": 1, "solver.history": "stream",
                                                        "solver.history_path": folder}),
        }
    base = runs["memory, every step (baseline)"]
    print(f"{args.cars}-car pass, single span, 310 km/h, dt = 1e-4 s: peak RSS by where the history goes")
    for label, r in runs.items():
        print(f"  {label:32s} {r['rows']:8,d} rows, {r['kept_bytes'] / 1e6:7.0f} MB kept: peak RSS "
              f"{r['peak_mb']:6.0f} MB ({r['peak_mb'] / base['peak_mb']:.2f} of the baseline); "
              f"{r['cpu_s']:.0f} s CPU ({r['cpu_s'] / base['cpu_s']:.2f}), {r['wall_s']:.0f} s wall in api.run")
    stream = runs["stream, every step"]
    verdict = "met" if stream["peak_mb"] <= TARGET_MB else "NOT met"
    print(f"  streamed: {stream['peak_mb']:.0f} MB peak RSS, target <= {TARGET_MB:.0f} MB: {verdict}")
    state(f"memory: {args.cars}-car pass streamed <= {TARGET_MB:.0f} MB RSS", f"{stream['peak_mb']:.0f} MB",
          stream["peak_mb"] <= TARGET_MB)
    same_metrics = all(r["metrics"] == base["metrics"] for r in runs.values())
    same_rows = stream["digests"] == base["digests"]
    print(f"  metrics bitwise identical in all three runs: {same_metrics}; streamed rows bitwise identical to "
          f"the in-memory ones: {same_rows}")
    return 0 if same_metrics and same_rows else 1


if __name__ == "__main__":
    started = time.perf_counter()
    code = main()
    print(f"  (bench_memory took {time.perf_counter() - started:.0f} s)")
    sys.exit(code)
