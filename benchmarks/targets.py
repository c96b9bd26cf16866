"""One line format for a benchmark's verdict on a target, so `python3 dev.py bench` can list them all at the end.

Each script prints its figures with their baselines as before, and states every target it measures once with
`state()`; dev.py collects the lines that start with PREFIX from every script's output.
"""

PREFIX = "target: "


def state(name: str, measured: str, met: bool) -> None:
    """Print `target: NAME: MEASURED -> met` (or `NOT met`), flushed so it interleaves with the figures."""
    print(f"{PREFIX}{name}: {measured} -> {'met' if met else 'NOT met'}", flush=True)
