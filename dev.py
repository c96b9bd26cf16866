#!/usr/bin/env python3
"""Front end with only Python and pip needed: creates .venv, installs, then runs the main job or the tests.

    python3 dev.py run    # set up, then the single-span pass at 310 km/h (prints headline numbers, writes results/)
    python3 dev.py test   # set up, then lint and the whole test suite
    python3 dev.py bench  # set up, then the speed benchmark
"""

from __future__ import annotations

import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PY = BIN / "python"
STAMP = VENV / ".installed"


def sh(*cmd: str | Path) -> None:
    print("+", " ".join(map(str, cmd)), flush=True)
    subprocess.run([str(c) for c in cmd], check=True, cwd=ROOT)


def setup() -> None:
    """Create the venv and install the package (editable) with ROS wheels and dev tools, once per change."""
    if not PY.exists():
        venv.EnvBuilder(with_pip=True).create(VENV)
    inputs = [ROOT / f for f in ("setup.py", "requirements-ros.txt", "requirements-dev.txt")]
    key = "".join(p.read_text() for p in inputs)
    if STAMP.exists() and STAMP.read_text() == key:
        return
    sh(PY, "-m", "pip", "install", "--quiet", "--upgrade", "pip")
    sh(PY, "-m", "pip", "install", "--quiet", "-r", "requirements-ros.txt", "-r", "requirements-dev.txt", "-e", ".")
    STAMP.write_text(key)


def main() -> int:
    what = sys.argv[1] if len(sys.argv) > 1 else "run"
    if what not in ("run", "test", "bench"):
        print(__doc__, file=sys.stderr)
        return 2
    setup()
    if what == "run":
        sh(BIN / "sweep", "--config", "single_span", "--speeds", "310", "--out", "results/single_span_310")
    elif what == "test":
        sh(PY, "-m", "ruff", "check", "trainbridge_ros", "test", "benchmarks", "dev.py", "setup.py")
        sh(PY, "-m", "pytest", "-q", "test")
    else:
        sh(PY, "benchmarks/bench_core.py")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except subprocess.CalledProcessError as exc:
        sys.exit(exc.returncode)
