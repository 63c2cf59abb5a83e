"""``exact``: optimal ordering by A* over (actions done, robot place).

The world state is a function of the done-set (see :mod:`.problem`), so the cheapest cost to
reach (mask, place) is all that matters: states are memoised, and reopened only when reached more
cheaply. The heuristic is ``h = max(tour_bound, delivery_bound)`` (:mod:`.bounds`, whose doc
says what each sums and why it never exceeds the travel still needed), measured in the metric
closure of ``dist`` over the places the problem can visit (a metric never above ``dist``, so both
bounds hold for any distance function); with an admissible h the first goal popped is optimal.
"""

from __future__ import annotations

import heapq

from epog_cli.planning.search.bounds import Bounds
from epog_cli.planning.search.problem import OrderingProblem, with_walks
from epog_cli.planning.search.result import SearchResult


def exact_search(problem: OrderingProblem, max_expansions: int | None = None) -> SearchResult | None:
    """Return an optimal plan (minimum travel) for ``problem``, or ``None`` if no valid order
    (``max_expansions``: the searches' common signature; an optimal search takes no cap)."""
    n, full = len(problem.actions), problem.full
    bounds = Bounds(problem, metric_closure(problem))
    acts, preds = problem.actions, problem.preds
    start = (0, problem.start)
    best: dict[tuple[int, str], float] = {start: 0.0}
    back: dict[tuple[int, str], tuple[tuple[int, str], int]] = {}
    heap = [(bounds.h(0, problem.start, bounds.arrangement(0)), 0, 0.0, 0, problem.start, problem.holding)]
    tick, expanded = 1, 0
    dcache: dict[tuple[str, str], float] = {}
    while heap:
        _, _, cost, mask, here, hand = heapq.heappop(heap)
        if cost > best[(mask, here)]:
            continue
        if mask == full:
            return SearchResult(with_walks(problem, _order(back, (mask, here)))[0], cost, expanded)
        expanded += 1
        arr = bounds.arrangement(mask)
        for i in range(n):
            if mask >> i & 1 or preds[i] & ~mask:
                continue
            a = acts[i]
            if (a.kind == "Pick" and hand is not None) or (a.kind == "Place" and hand != a.obj):
                continue
            if not arr.allowed(i) or (a.kind == "Close" and arr.close_waits(i, mask, hand)):
                continue
            there = arr.place(i) or here
            step = dcache.get((here, there))
            if step is None:
                step = dcache[(here, there)] = problem.step_cost(here, there)
            key, c2 = (mask | 1 << i, there), cost + step
            if c2 < best.get(key, float("inf")):
                best[key], back[key] = c2, ((mask, here), i)
                child = arr if a.kind == "Pick" else bounds.arrangement(key[0], arr, i)
                heapq.heappush(heap, (c2 + bounds.h(key[0], there, child), tick, c2, key[0], there,
                                      problem.next_hand(i, hand)))
                tick += 1
    return None


def visitable_places(problem: OrderingProblem) -> list[str]:
    """Return every place an action of ``problem`` can happen at, plus the start: any node's
    location in any state is the initial location of some node the actions name."""
    places = {problem.start}
    for a in problem.actions:
        for node in (a.obj, a.target):
            if node is not None:
                loc = problem.location(node, 0)
                if loc is not None:
                    places.add(loc)
    return sorted(places)


def metric_closure(problem: OrderingProblem) -> dict[tuple[str, str], float]:
    """Return shortest-path distances over the visitable places (Floyd–Warshall on ``dist``):
    a metric never above ``dist``."""
    ps = visitable_places(problem)
    d = {(a, b): problem.step_cost(a, b) for a in ps for b in ps}
    for k in ps:
        for a in ps:
            dak = d[(a, k)]
            for b in ps:
                if dak + d[(k, b)] < d[(a, b)]:
                    d[(a, b)] = dak + d[(k, b)]
    return d


def _order(back: dict, key: tuple[int, str]) -> tuple[int, ...]:
    out = []
    while key in back:
        key, i = back[key]
        out.append(i)
    return tuple(reversed(out))
