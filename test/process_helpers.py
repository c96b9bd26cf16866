"""Processes a test started, found by ancestry: local pool workers are forked by the fork server, so they are
the test process's grandchildren, not its children."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path


def descendants(pid: int) -> set[int]:
    """Every live process below `pid` (children, their children, ...)."""
    found, frontier = set(), [pid]
    while frontier:
        out = subprocess.run(["pgrep", "-P", str(frontier.pop())], capture_output=True, text=True).stdout
        new = {int(p) for p in out.split()} - found
        found |= new
        frontier.extend(new)
    return found


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return "Z"


def wait_gone(pids: set[int], timeout_s: float = 10.0) -> set[int]:
    """The pids still alive (not exited, not zombies) after waiting up to timeout_s."""
    end = time.monotonic() + timeout_s
    while pids and time.monotonic() < end:
        pids = {p for p in pids if Path(f"/proc/{p}").exists() and "Z" not in _state(p)}
        time.sleep(0.1)
    return pids
