#!/usr/bin/env python3
"""Front end with only Python and pip needed: creates .venv, installs, then runs the main job or the tests.

    python3 dev.py run    # set up, then the ROS graph: the single-span pass at 310 km/h (summary, bag in bags/)
    python3 dev.py test   # set up, then lint and the whole test suite
    python3 dev.py bench  # set up, then the speed benchmarks
    python3 dev.py report # set up, then regenerate docs/validation.md and every figure and number in it
"""

from __future__ import annotations

import os
import subprocess
import sys
import venv
from pathlib import Path

from benchmarks.targets import PREFIX  # the line format the benchmarks state targets in

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PY = BIN / "python"
STAMP = VENV / ".installed"
EXECUTABLES = ("sim_node", "bridge_node", "vehicle_node", "strain_gauge_node", "monitor_node", "replay_node",
               "trainbridge", "sweep", "report", "import_strain", "compare")
EXECUTABLES += ("identify_node",)  # issue 14 (identify and calibrate are trainbridge verbs)


def sh(*cmd: str | Path) -> None:
    print("+", " ".join(map(str, cmd)), flush=True)
    subprocess.run([str(c) for c in cmd], check=True, cwd=ROOT)


def setup() -> None:
    """Create the venv and install the package (editable) with ROS wheels and dev tools, once per change."""
    if not PY.exists():
        venv.EnvBuilder(with_pip=True).create(VENV)
    inputs = [ROOT / f for f in ("setup.py", "requirements-ros.txt", "requirements-dev.txt", "constraints.txt")]
    key = "".join(p.read_text() for p in inputs)
    if STAMP.exists() and STAMP.read_text() == key:
        compile_core()
        return
    sh(PY, "-m", "pip", "install", "--quiet", "--upgrade", "pip")
    sh(PY, "-m", "pip", "install", "--quiet", "-c", "constraints.txt", "-r", "requirements-ros.txt",
       "-r", "requirements-dev.txt", "-e", ".")  # constraints: the versions known to work (an rclpy wheel broke spin())
    link_ros_executables()
    STAMP.write_text(key)
    compile_core()


def compile_core() -> None:
    """Compile the numba core into its on-disk cache now (about a second when the cache is current), so
    the first run after an install or a change of the core shows no compile pause."""
    sh(PY, "-m", "trainbridge_ros.model.warmup")


def link_ros_executables() -> None:
    """Lay the venv out like a colcon install prefix, so `ros2 run trainbridge_ros X` works with
    AMENT_PREFIX_PATH=.venv: executables in lib/trainbridge_ros/, the ament index marker, share/ (an
    editable install copies no data_files)."""
    marker = VENV / "share" / "ament_index" / "resource_index" / "packages" / "trainbridge_ros"
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.touch()
    share = VENV / "share" / "trainbridge_ros"
    share.mkdir(exist_ok=True)
    for item in ("package.xml", "config"):
        if not (share / item).exists():
            (share / item).symlink_to(ROOT / item)
    launch = share / "launch"  # a real folder: `ros2 launch` finds files with os.walk, which skips linked folders
    if launch.is_symlink():
        launch.unlink()
    launch.mkdir(exist_ok=True)
    for f in sorted((ROOT / "launch").glob("*.launch.py")):
        if not (launch / f.name).exists():
            (launch / f.name).symlink_to(f)
    lib = VENV / "lib" / "trainbridge_ros"
    lib.mkdir(parents=True, exist_ok=True)
    for name in EXECUTABLES:
        target = lib / name
        if target.is_symlink() or target.exists():
            target.unlink()
        target.symlink_to(BIN / name)


def main() -> int:
    what = sys.argv[1] if len(sys.argv) > 1 else "run"
    if what not in ("run", "test", "bench", "report"):
        print(__doc__, file=sys.stderr)
        return 2
    setup()
    if what == "run":
        sh(BIN / "sim_node")
    elif what == "test":
        sh(PY, "-m", "ruff", "check", "trainbridge_ros", "test", "benchmarks", "dev.py", "setup.py")
        sh(PY, "-m", "pytest", "-q", "test")
    elif what == "report":
        sh(BIN / "trainbridge", "report", "--out", "docs")
    else:
        bench()
    return 0


BENCHMARKS = ("bench_core", "bench_paper_floor", "bench_memory", "bench_sweep", "bench_graph", "bench_study",
              "bench_assess")


def bench() -> None:
    """Every benchmark in turn, its output shown as it comes; then the targets each one stated, at a glance."""
    stated: list[tuple[str, str]] = []
    for name in BENCHMARKS:
        cmd = [str(PY), f"benchmarks/{name}.py"]
        print("+", " ".join(cmd), flush=True)
        with subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, text=True, bufsize=1) as proc:
            for line in proc.stdout:
                print(line, end="", flush=True)
                if line.startswith(PREFIX):
                    stated.append((name, line[len(PREFIX):].rstrip()))
        if proc.returncode:
            raise subprocess.CalledProcessError(proc.returncode, cmd)
    print("\ntargets at a glance (each line from the benchmark named, against its baseline in the same run):")
    for name, line in stated:
        print(f"  {name:18s} {line}")
    met = sum(line.endswith("-> met") for _, line in stated)
    print(f"  {met} of {len(stated)} targets met")


if __name__ == "__main__":
    try:
        sys.exit(main())
    except subprocess.CalledProcessError as exc:
        sys.exit(exc.returncode)
