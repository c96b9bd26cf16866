"""A dependency-free progress line on stderr for long runs, with the time left.

tqdm would do the same in more lines of dependency; this is all the tools need: a bar, counts, elapsed
time and an ETA from the pace so far, in place on a terminal and every 10 % in a log.
"""

from __future__ import annotations

import sys
import time

# no ETA before this fraction is done: the first case's fraction, over the start-up it paid, would promise minutes
# for a sweep of seconds
ETA_AFTER = 0.05


def clock(seconds: float) -> str:
    """'42 s', '3 min 05 s' or '2 h 07 min'."""
    s = int(round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


class Progress:
    """Prints `label [#####.....] done/total  elapsed, ETA` in place; one line per 10 % when not a terminal.

    A fractional `done` (the runner adds the running cases' fractions) shows as `42 % of total`.
    """

    takes_fractions = True  # the runner may call it between finished cases (runner/run.py)

    def __init__(self, label: str, total: int, width: int = 30) -> None:
        self.label, self.total, self.width = label, total, width
        self.start = time.monotonic()
        self.tty = sys.stderr.isatty()
        self.last_pct = -1
        self.last_done = -1.0

    def __call__(self, done: float, total: int | None = None) -> None:
        """done: items finished, plus the fractions of those under way (the runner's long cases)."""
        total = total or self.total
        pct = int(100 * done / total)
        if (not self.tty and pct // 10 == self.last_pct // 10 and done < total) or done == self.last_done:
            return
        self.last_done = done
        self.last_pct = pct
        filled = int(self.width * done / total)
        elapsed = time.monotonic() - self.start
        eta = f", ETA {clock(elapsed / done * (total - done))}" if ETA_AFTER * total <= done < total else ""
        count = f"{done:.0f}/{total}" if done == int(done) else f"{100 * done / total:.0f} % of {total}"
        line = f"{self.label} [{'#' * filled}{'.' * (self.width - filled)}] {count} {clock(elapsed)}{eta}"
        sys.stderr.write(("\r\x1b[K" if self.tty else "") + line + ("" if self.tty and done < total else "\n"))
        sys.stderr.flush()

    def note(self, text: str) -> None:
        """A line of its own beside the progress (the runner's word that a worker died), then the bar again."""
        sys.stderr.write(("\r\x1b[K" if self.tty else "") + f"{self.label}: {text}\n")
        sys.stderr.flush()
        self.last_done = -1.0  # redraw at the next call
