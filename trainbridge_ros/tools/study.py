"""`study --spec STUDY.yaml --out DIR`: the verdict as a probability over uncertain inputs.

Every case (a point of the sampling design at one speed and seed) runs through the runner and is stored in
DIR/cases.csv as it finishes; `--resume` after Ctrl-C, a kill or a crash runs only the cases not stored
with a result. A case that fails is stored with its error and the study goes on; the results then say how
many failed and the tool exits 1. Writes DIR/results.json (exceedance probability of the unloading limit
with its 95 % Wilson band, percentiles, reference ranks, sensitivity, per speed) and the figures.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..atomic_files import write_atomic
from ..model.errors import ConfigError, SolverError
from ..runner import CaseStore, StoreError, open_pool, run_cases, scenario_metrics, warm_solver_cache
from ..runner.errors import SchedulerUnreachableError
from ..runner.workers import METRIC_COLUMNS
from ..study import analyse, cases, label_columns, load_spec
from .arguments import output_folder, positive_int
from .exit_codes import ExitCode, failure
from .progress import Progress
from .study_plots import study_figures

STORE = "cases"
RESULTS = "results.json"


def parser(prog: str = "study") -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=prog, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", required=True, help="study spec (YAML), e.g. examples/study_open_assumptions.yaml")
    ap.add_argument("--out", type=output_folder, default=Path("results/study"), help="output folder")
    ap.add_argument("--workers", type=positive_int, default=None, help="local processes (default: one per core)")
    ap.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="run on a Dask cluster, e.g. tcp://10.0.0.5:8786 (dask scheduler / dask worker)")
    ap.add_argument("--resume", action="store_true", help="keep the cases DIR/cases.csv holds; run the rest")
    return ap


def main(argv: list[str] | None = None, prog: str = "study") -> int:
    args = parser(prog).parse_args(argv)
    try:
        spec = load_spec(args.spec)
        todo = cases(spec)  # every case validated before anything is written
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / RESULTS).unlink(missing_ok=True)  # nothing stale may look current
        store = CaseStore(out, STORE)
        store.open(label_columns(spec), METRIC_COLUMNS, {"tool": "study", "name": spec.name}, resume=args.resume)
        print(f"{prog}: {len(todo)} cases ({len(todo) // len(spec.speeds_kmh) // len(spec.seeds)} points x "
              f"{len(spec.speeds_kmh)} speeds x {len(spec.seeds)} seeds)", file=sys.stderr)
        with open_pool(args.workers, args.scheduler, len(todo), warm_up=warm_solver_cache) as pool:
            try:
                outcome = run_cases(todo, scenario_metrics, store, pool, progress=Progress("study", len(todo)))
            except KeyboardInterrupt:
                done = len(store.done_ids() & {c.id for c in todo})
                print(f"{prog}: interrupted: {done} of {len(todo)} cases stored in {store.csv_path}; rerun with "
                      "--resume to run the rest", file=sys.stderr)
                raise
    except (ConfigError, OSError, StoreError, SchedulerUnreachableError, SolverError, KeyboardInterrupt) as exc:
        return failure(prog, exc)
    if outcome.resumed:
        print(f"{prog}: {outcome.resumed} of {len(todo)} cases taken from {store.csv_path}", file=sys.stderr)
    for row in outcome.failed:
        print(f"{prog}: case {row['case_id']} (point {row['point']} {row['block']}, {row['speed_kmh']:g} km/h) "
              f"failed: {row['error']}", file=sys.stderr)
    results = analyse(spec, outcome.rows, outcome.failed)
    write_atomic(out / RESULTS, json.dumps(results, indent=2))
    study_figures(results, out)
    print_headline(results, out)
    if outcome.failed:
        print(f"{prog}: {len(outcome.failed)} of {len(todo)} cases failed; the results are over the "
              f"{len(outcome.rows)} that ran", file=sys.stderr)
        return ExitCode.FAILED
    return ExitCode.OK


def print_headline(results: dict, out: Path) -> None:
    """Per speed: the exceedance probability with its band and the median factors."""
    print(f"study {results['name']}: {results['cases_ok']} cases ok, {results['cases_failed']} failed")
    for s in results["speeds"]:
        if "exceedance" not in s:
            print(f"  {s['speed_kmh']:g} km/h: no case ran")
            continue
        e, q = s["exceedance"], s["percentiles"]
        print(f"  {s['speed_kmh']:g} km/h: P(unloading >= {100 * results['limit']:.0f} %) = {100 * e['p']:.1f} % "
              f"(95 % band {100 * e['low']:.1f}-{100 * e['high']:.1f} %, {e['k']} of {e['n']}); median dynamic "
              f"factor {q['dynamic_factor']['p50']:.2f}, median unloading {100 * q['unloading_rate']['p50']:.1f} %")
    print(f"  wrote {out}/{RESULTS}, {STORE}.csv and plots")


if __name__ == "__main__":
    sys.exit(main())
