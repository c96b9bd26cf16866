"""The fork server that the runner's local pools fork their workers from, with the package imported and the
compiled core loaded in it once.

A spawned worker imports numpy, scipy and the model and loads numba's cached kernels itself: about 1.3 s per
worker, paid by every worker of every sweep (a 39-speed sweep's cases take about 12 s on each of 2 workers).
multiprocessing's fork server is one process, started once per parent process, that imports the modules named
by `set_forkserver_preload` and then forks each worker on request: the start-up is paid once, on one core,
and a replacement for a worker that died is ready in milliseconds. The server preloads
runner/server_preload.py, which runs the warm-up named in WARM_UP_VAR, so the workers are forked with the
kernels loaded; a worker whose server did not load it loads the kernels at its first case, as a spawned one did.

The server is started with SIGINT ignored (a terminal's Ctrl-C reaches only the parent, which stops the pool)
and with one BLAS thread (two workers on two cores would each start a BLAS thread per core otherwise); every
worker inherits both from it, and the parent's own environment is left as it was. A worker sees the environment
of the server's start, not later changes to the parent's (a spawned worker saw the parent's of the moment).

The server runs the main script again (as `__mp_main__`), so a script that starts a pool from its top level
without the `if __name__ == "__main__":` guard would start one inside the server too: multiprocessing then fails
in every process it starts, in a flood of tracebacks. `start` refuses such a call first, with UnguardedMainError.

This module imports nothing of the package, so the command line can start the server before the verb's own
imports (tools/cli.py), and the two start-ups overlap.
"""

from __future__ import annotations

import ast
import multiprocessing
import multiprocessing.forkserver as mp_forkserver
import os
import signal
import sys
import threading
from collections.abc import Callable
from multiprocessing.context import BaseContext

BLAS_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
                    "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")
WARM_UP_VAR = "TRAINBRIDGE_FORK_SERVER_WARM_UP"  # module:function the server runs once at its start
PRELOAD = ["__main__", "trainbridge_ros.runner.server_preload"]  # multiprocessing's default is ['__main__']
_launched_with: dict[int, str] = {}  # server pid -> the warm-up it was started with (in the parent)


class UnguardedMainError(RuntimeError):
    """A pool of worker processes started by the main script's top-level code, outside its __main__ guard."""


def context() -> BaseContext:
    return multiprocessing.get_context("forkserver")


def qualified_name(fn: Callable[[], None] | None) -> str:
    """`module:qualname` of a module-level function (what the server imports and calls); '' for None."""
    return "" if fn is None else f"{fn.__module__}:{fn.__qualname__}"


def _server_pid() -> int | None:
    # multiprocessing keeps the running server's pid on its module-level ForkServer; no public accessor
    return getattr(getattr(mp_forkserver, "_forkserver", None), "_forkserver_pid", None)


def start(warm_up: str) -> bool:
    """Start the fork server unless it runs; True when the running server was started with `warm_up`
    (a `module:function` name, '' for none).

    Returns at once: the server imports and warms up in the background, and the first worker asked of it
    waits for that. False means the server was started earlier without this warm-up (by a pool with another
    one, or by someone else in this process): the caller then warms up itself, so a cold cache is still
    compiled once, and the workers load it at their first case.
    """
    check_main_guarded()
    before = _server_pid()
    launch_env = {WARM_UP_VAR: warm_up, **dict.fromkeys(BLAS_THREAD_VARS, "1")}
    saved = {k: os.environ.get(k) for k in launch_env}
    os.environ.update(launch_env)
    mp_forkserver.set_forkserver_preload(PRELOAD)
    # an ignored SIGINT survives fork and exec, and Python keeps it ignored; only the main thread may change it.
    # Blocked meanwhile, a Ctrl-C in these milliseconds waits for the handler restored below (a blocked signal is
    # never discarded as ignored): under load, the launch took long enough for a test's Ctrl-C to be lost in it
    in_main = threading.current_thread() is threading.main_thread()
    if in_main:
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        mp_forkserver.ensure_running()
    finally:
        if in_main:
            signal.signal(signal.SIGINT, previous)
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    pid = _server_pid()
    if pid is not None and pid != before:
        _launched_with[pid] = warm_up
    if warm_up.startswith("__main__:"):  # the server cannot import the parent's main module by that name
        return False
    return not warm_up or (pid is not None and _launched_with.get(pid) == warm_up)


def check_main_guarded() -> None:
    """Raise UnguardedMainError when this call comes from the main script's top-level code outside an
    `if __name__ == ...:` block (which the server would run again); `python -c`, a REPL or a notebook cell
    has no script to run again and passes."""
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if path is None:
        return
    frame = sys._getframe(1)
    while frame is not None and not (frame.f_code.co_name == "<module>" and frame.f_globals is vars(main)
                                     and frame.f_code.co_filename == path):
        frame = frame.f_back
    if frame is None:
        return
    try:
        with open(path, encoding="utf-8") as f:
            tree = ast.parse(f.read(), path)
    except (OSError, SyntaxError, ValueError):  # no source to read (a zip app, a file since removed)
        return
    line = frame.f_lineno
    statement = next((node for node in tree.body if node.lineno <= line <= (node.end_lineno or node.lineno)), None)
    if isinstance(statement, ast.If) and any(isinstance(n, ast.Name) and n.id == "__name__"
                                             for n in ast.walk(statement.test)):
        return
    raise UnguardedMainError(
        f"{path}, line {line}: worker processes were asked for by the script's top-level code, which each worker "
        "process runs again when it starts: put that code under `if __name__ == \"__main__\":` (or use one "
        "worker, workers=1)")


def detach_worker() -> None:
    """In a forked worker: close its copy of the server's keep-alive pipe and drop the warm-up variable.

    The server stops when every holder of that pipe has closed it; a worker keeping it open would keep the
    server, and so itself (it dies with the server: runner/pools._worker_init), alive after the parent was
    killed. Without the variable, no process the worker starts runs the warm-up at import.
    """
    os.environ.pop(WARM_UP_VAR, None)
    server = getattr(mp_forkserver, "_forkserver", None)
    fd = getattr(server, "_forkserver_alive_fd", None)
    if fd is not None:
        os.close(fd)
        server._forkserver_alive_fd = None
