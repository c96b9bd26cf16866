"""`trainbridge VERB ...`: one command for every offline tool, as `ros2 VERB` is for ROS.

Adding a tool is one line in VERBS: the verb, the `module:function` taking argv and returning an exit
code, and a one-line help. Modules load only when their verb runs, so `trainbridge --help` is instant.
The ROS executables (sim_node and the participant nodes) stay separate for `ros2 run`.
"""

from __future__ import annotations

import argparse
import difflib
import gc
import importlib
import os
import signal
import sys
from collections.abc import Callable

from .. import fork_server
from ..held_interrupts import held_interrupts
from .exit_codes import ExitCode

VERBS: dict[str, tuple[str, str]] = {
    "sweep": ("trainbridge_ros.tools.sweep:main", "run a speed sweep: CSV, summary.json, plots (resumable)"),
    "report": ("trainbridge_ros.tools.report:main", "regenerate docs/validation.md and its figures"),
    "import-strain": ("trainbridge_ros.tools.import_strain:main", "measured strain (delimited text) -> rosbag2"),
    "compare": ("trainbridge_ros.tools.compare:main", "measured strain bag against a simulation: JSON + PNG"),
    "study": ("trainbridge_ros.tools.study:main", "verdict probability over uncertain inputs (resumable, Dask)"),
    "assess": ("trainbridge_ros.tools.assess:main", "EN 1991-2 dynamic assessment of a span: sign-off table, plots"),
    "repair-bag": ("trainbridge_ros.tools.repair_bag:main", "make bags readable after their writer was killed"),
    "identify": ("trainbridge_ros.tools.identify:main", "B-WIM of a measured passage: speed, axle and car loads"),
    "calibrate": ("trainbridge_ros.tools.calibrate:main", "fit scenario keys to a measured passage: calibrated params"),
}
# the many-run verbs and the warm-up their local pool gives its fork server (trainbridge_ros/fork_server.py)
POOL_WARM_UPS = {"sweep": "trainbridge_ros.runner.workers:warm_solver_cache",
                 "study": "trainbridge_ros.runner.workers:warm_solver_cache",
                 "assess": "trainbridge_ros.assessment:warm_up"}
DEPRECATED_NAMES = {"sweep": "sweep", "report": "report", "compare": "compare", "import_strain": "import-strain",
                    "study": "study"}


def usage() -> str:
    width = max(map(len, VERBS))
    lines = [f"  {verb:<{width}}  {text}" for verb, (_, text) in VERBS.items()]
    return ("usage: trainbridge VERB [ARGS ...]   (trainbridge VERB --help for a verb's arguments)\n\n"
            "verbs:\n" + "\n".join(lines))


def verb_function(verb: str) -> Callable[[list[str]], int]:
    """The main(argv) of a verb, imported now."""
    module, _, function = VERBS[verb][0].partition(":")
    return getattr(importlib.import_module(module), function)


def start_pool_server(verb: str, args: list[str]) -> None:
    """Start the fork server of the verb's local pool now, so that its imports and warm-up (about 1.3 s) run
    beside the verb's own imports (about 1 s) instead of after them; the pool then finds it running. Only when
    the arguments ask for a local pool of two or more workers (the verb's own parser judges them later)."""
    if verb not in POOL_WARM_UPS:
        return
    sniff = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    sniff.add_argument("--workers")
    sniff.add_argument("--scheduler")
    sniff.add_argument("-h", "--help", action="store_true")
    known, _ = sniff.parse_known_args(args)
    workers = known.workers if known.workers is not None else str(os.cpu_count() or 1)
    if not (known.help or known.scheduler) and workers.isdigit() and int(workers) > 1:
        fork_server.start(POOL_WARM_UPS[verb])


def main(argv: list[str] | None = None) -> int:
    """Run a verb; argv None: this process's own command line (the console script), which then ends at once."""
    if argv is None:
        code = main(sys.argv[1:])
        # the interpreter's teardown then skips collecting the compiled core's and matplotlib's objects: 0.5-0.9 s
        # of a sweep's wall time after its last output, 0.06-0.15 s frozen (a process with the package imported)
        gc.freeze()
        return code
    args = list(argv)
    if not args or args[0] in ("-h", "--help"):
        print(usage(), file=sys.stdout if args else sys.stderr)
        return ExitCode.OK if args else ExitCode.BAD_INPUT
    verb, rest = args[0], args[1:]
    if verb not in VERBS:
        near = difflib.get_close_matches(verb, VERBS, n=1)
        hint = f"; did you mean {near[0]}?" if near else ""
        print(f"trainbridge: error: unknown verb {verb!r}{hint}\n{usage()}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        with held_interrupts():  # a Ctrl-C inside numpy's import is an ImportError (held_interrupts.py)
            start_pool_server(verb, rest)
            verb_main = verb_function(verb)
        return int(verb_main(rest))
    except KeyboardInterrupt:
        return ExitCode.INTERRUPTED
    except OSError as exc:  # what a verb did not catch: its outputs (a full disk); each file is whole or absent
        where = f": {exc.filename}" if exc.filename else ""
        print(f"trainbridge {verb}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return ExitCode.FAILED
    finally:
        signal.signal(signal.SIGTERM, previous)


def interrupt(signum: int, frame: object) -> None:
    """SIGTERM as Ctrl-C: every verb then stops through its own KeyboardInterrupt path (exit 130, nothing
    half-written); the runner installs its own handler while it runs cases."""
    raise KeyboardInterrupt


def deprecated(old_name: str) -> Callable[[], int]:
    """The console-script entry of an old executable name: a note on stderr, then the verb."""
    verb = DEPRECATED_NAMES[old_name]

    def entry() -> int:
        print(f"{old_name}: deprecated: use `trainbridge {verb}`; the name `{old_name}` goes in the next release",
              file=sys.stderr)
        return main([verb, *sys.argv[1:]])

    entry.__name__ = f"deprecated_{old_name}"
    return entry


sweep = deprecated("sweep")
report = deprecated("report")
compare = deprecated("compare")
import_strain = deprecated("import_strain")
study = deprecated("study")

if __name__ == "__main__":
    sys.exit(main())
