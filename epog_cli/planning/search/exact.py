"""``exact``: optimal ordering by uniform-cost search over (actions done, robot place).

The world state is a function of the done-set (see :mod:`.problem`), so the cheapest cost to
reach (mask, place) is all that matters: states are memoised and each is expanded once
(Dijkstra, costs are non-negative travel distances). Needs no triangle inequality.
"""

from __future__ import annotations

import heapq

from epog_cli.planning.search.problem import OrderingProblem, with_walks
from epog_cli.planning.search.result import SearchResult


def exact_search(problem: OrderingProblem) -> SearchResult | None:
    """Return an optimal plan (minimum travel) for ``problem``, or ``None`` if no valid order."""
    n, full = len(problem.actions), problem.full
    start = (0, problem.start)
    best: dict[tuple[int, str], float] = {start: 0.0}
    back: dict[tuple[int, str], tuple[tuple[int, str], int]] = {}
    heap: list[tuple[float, int, int, str, str | None]] = [(0.0, 0, 0, problem.start, problem.holding)]
    tick, expanded, dcache = 1, 0, {}
    while heap:
        cost, _, mask, here, hand = heapq.heappop(heap)
        if cost > best[(mask, here)]:
            continue
        if mask == full:
            return SearchResult(with_walks(problem, _order(back, (mask, here)))[0], cost, expanded)
        expanded += 1
        for i in range(n):
            if mask >> i & 1 or not problem.applicable(i, mask, hand):
                continue
            there = problem.place(i, mask, here)
            step = dcache.get((here, there))
            if step is None:
                step = dcache[(here, there)] = problem.step_cost(here, there)
            key, c2 = (mask | 1 << i, there), cost + step
            if c2 < best.get(key, float("inf")):
                best[key], back[key] = c2, ((mask, here), i)
                heapq.heappush(heap, (c2, tick, key[0], there, problem.next_hand(i, hand)))
                tick += 1
    return None


def _order(back: dict, key: tuple[int, str]) -> tuple[int, ...]:
    out = []
    while key in back:
        key, i = back[key]
        out.append(i)
    return tuple(reversed(out))
