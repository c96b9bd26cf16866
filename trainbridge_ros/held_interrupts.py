"""Ctrl-C and SIGTERM held over a stretch of code that must not be cut in the middle, then delivered.

Cut in the middle, two stretches went wrong (tried: SIGINT sent at random moments of a sweep's start):
- the imports: numpy turns a KeyboardInterrupt inside its C extensions' import into an ImportError
  ("Importing the numpy C-extensions failed", exit 1, 3 of 80 tries), and an interrupt inside an extension's
  own Python code leaves the interpreter to kill itself with SIGINT at exit (status -2, not the tool's 130);
- the start of a pool worker: the parent stops and removes the pool's semaphores while the worker still reads
  its start data, and the worker dies with a FileNotFoundError traceback (8 of 30 tries).
Held, the signal is delivered to the handler in place as the stretch ends, and the tool stops through its
usual path (exit 130, the store marked incomplete). Imports nothing of the package (fork_server.py uses it).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

HELD_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextmanager
def held_interrupts() -> Iterator[None]:
    """Hold SIGINT and SIGTERM while inside; the first one that came is raised again at the end.

    Only the main thread may change handlers, and only it gets KeyboardInterrupt: off it nothing is held.
    A signal whose handler was not set from Python (getsignal gives None) is left alone.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []

    def hold(signum: int, frame: object) -> None:
        pending.append(signum)

    previous = {s: h for s in HELD_SIGNALS if (h := signal.getsignal(s)) is not None}
    for s in previous:
        signal.signal(s, hold)
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        if pending:
            signal.raise_signal(pending[0])
