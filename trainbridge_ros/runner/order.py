"""An order of cases in which workers that each take the next case when they finish end together.

Longest first leaves the workers waiting for the last one for up to one short case at the end: a 4-car train
over 15 speeds on 2 workers waited 0.51 s of a 7.6 s sweep, the size of its last case, where a best split of the
same cases would leave 0.001 s (docs/performance.md). Given estimates of each case's cost, `balanced_order`
starts from longest first and swaps cases while the simulated finish of the last worker does not get later.
"""

from __future__ import annotations

import random
from collections.abc import Sequence

from .case import Case

SWAPS = 1000  # swaps tried (39 cases, 2 workers: a few ms)


def finish_time(costs: Sequence[float], workers: int) -> float:
    """When the last of `workers` workers ends, each taking the next cost in order when it finishes."""
    ends = [0.0] * workers
    for cost in costs:
        i = ends.index(min(ends))
        ends[i] += cost
    return max(ends)


def balanced_order(costs: Sequence[float], workers: int) -> list[int]:
    """Indices of `costs` in the order to submit them to `workers` workers (longest first for one worker)."""
    order = sorted(range(len(costs)), key=lambda i: -costs[i])
    if workers < 2 or len(order) <= workers:
        return order
    rng = random.Random(0)  # the same cases give the same order
    best = finish_time([costs[i] for i in order], workers)
    for _ in range(SWAPS):
        a, b = rng.randrange(len(order)), rng.randrange(len(order))
        order[a], order[b] = order[b], order[a]
        finish = finish_time([costs[i] for i in order], workers)
        if finish <= best:
            best = finish
        else:
            order[a], order[b] = order[b], order[a]
    return order


def speed_order(cases: Sequence[Case], workers: int) -> list[Case]:
    """Speed cases (labelled `speed_kmh`, all else alike) in the balanced order: a pass takes steps in
    proportion to 1 / speed, nothing else in them depends on speed."""
    return [cases[i] for i in balanced_order([1 / c.labels["speed_kmh"] for c in cases], workers)]
