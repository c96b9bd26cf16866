"""The fork server that local pools start their workers from, with the heavy imports and the compiled core
already loaded in it.

A spawned worker imports numpy, scipy and the model and loads numba's cached kernels itself: about 1.3 s per
worker, paid by every worker of every sweep (a 39-speed sweep's cases take about 12 s on each of 2 workers).
multiprocessing's fork server is one process, started once per parent process, that imports the modules named
by `set_forkserver_preload` and then forks each worker on request: the start-up is paid once, on one core,
and a replacement for a worker that died is ready in milliseconds. The server preloads server_preload.py,
which runs the warm-up named in WARM_UP_VAR, so the workers are forked with the kernels loaded; a worker
whose server did not load it loads the kernels at its first case, as a spawned one did.

The server is started with SIGINT blocked (a terminal's Ctrl-C reaches only the parent, which stops the pool)
and with the environment of the moment (one BLAS thread: see pools.OneBlasThread); every worker inherits
both from it.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.forkserver as mp_forkserver
import os
import signal
from collections.abc import Callable
from multiprocessing.context import BaseContext

WARM_UP_VAR = "TRAINBRIDGE_FORK_SERVER_WARM_UP"  # module:function the server runs once at its start
PRELOAD = ["__main__", "trainbridge_ros.runner.server_preload"]  # multiprocessing's default is ['__main__']
_launched_with: dict[int | None, str] = {}  # server pid -> warm-up it was started with (in the parent)


def context() -> BaseContext:
    return multiprocessing.get_context("forkserver")


def qualified_name(fn: Callable[[], None]) -> str:
    """`module:qualname` of a module-level function (what the server can import and call)."""
    return f"{fn.__module__}:{fn.__qualname__}"


def _server_pid() -> int | None:
    # multiprocessing keeps the running server's pid on its module-level ForkServer; no public accessor
    return getattr(getattr(mp_forkserver, "_forkserver", None), "_forkserver_pid", None)


def start(warm_up: Callable[[], None] | None) -> bool:
    """Start the fork server unless it runs; True when the running server was started with `warm_up`.

    Returns at once: the server imports and warms up in the background, and the first worker asked of it
    waits for that. False means the server was started earlier without this warm-up (another pool of this
    process, or someone else's): the caller then warms up itself, so a cold cache is still compiled once.
    """
    name = qualified_name(warm_up) if warm_up is not None else ""
    before = _server_pid()
    saved = os.environ.get(WARM_UP_VAR)
    os.environ[WARM_UP_VAR] = name
    mp_forkserver.set_forkserver_preload(PRELOAD)
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        mp_forkserver.ensure_running()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        if saved is None:
            os.environ.pop(WARM_UP_VAR, None)
        else:
            os.environ[WARM_UP_VAR] = saved
    pid = _server_pid()
    if pid is not None and pid != before:
        _launched_with[pid] = name
    if name.startswith("__main__:"):  # the server cannot import the parent's main module by that name
        return False
    return not name or (pid is not None and _launched_with.get(pid) == name)


def detach_worker() -> None:
    """In a forked worker: close its copy of the server's keep-alive pipe and drop the warm-up variable.

    The server stops when every holder of that pipe has closed it; a worker keeping it open would keep the
    server, and so itself (it dies with the server: pools._worker_init), alive after the parent was killed.
    Without the variable, no process the worker starts runs the warm-up at import.
    """
    os.environ.pop(WARM_UP_VAR, None)
    server = getattr(mp_forkserver, "_forkserver", None)
    fd = getattr(server, "_forkserver_alive_fd", None)
    if fd is not None:
        os.close(fd)
        server._forkserver_alive_fd = None
