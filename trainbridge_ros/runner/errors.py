"""Errors of the study runner."""

from ..fork_server import UnguardedMainError

__all__ = ["StoreError", "WorkerDiedError", "SchedulerUnreachableError", "UnguardedMainError"]
# UnguardedMainError is raised by the fork server's start and defined there (that module imports nothing)


class StoreError(ValueError):
    """A per-case store cannot be used as asked (e.g. --resume on a store of a different run)."""


class WorkerDiedError(RuntimeError):
    """A worker process ended while running a case (killed, out of memory, crashed)."""


class SchedulerUnreachableError(ConnectionError):
    """The Dask scheduler given cannot be reached (an OSError, so tools report it as bad input)."""
