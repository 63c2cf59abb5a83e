"""``exact``: optimal ordering by A* over (actions done, robot place).

The world state is a function of the done-set (see :mod:`.problem`), so the cheapest cost to
reach (mask, place) is all that matters: states are memoised, and reopened only when reached
more cheaply. The heuristic is admissible for any distance function: in the metric closure of
``dist`` over the places the problem can visit, the distance from the robot to the nearest place
that some remaining action must visit whatever the order (its node's location cannot change any
more) plus a minimum spanning tree of those places. With it the first goal popped is optimal.
"""

from __future__ import annotations

import heapq

from epog_cli.planning.belief import PLACE_KINDS
from epog_cli.planning.search.problem import OrderingProblem, with_walks
from epog_cli.planning.search.result import SearchResult


def exact_search(problem: OrderingProblem) -> SearchResult | None:
    """Return an optimal plan (minimum travel) for ``problem``, or ``None`` if no valid order."""
    n, full = len(problem.actions), problem.full
    closure = metric_closure(problem)
    h = _Heuristic(problem, closure)
    start = (0, problem.start)
    best: dict[tuple[int, str], float] = {start: 0.0}
    back: dict[tuple[int, str], tuple[tuple[int, str], int]] = {}
    heap = [(h(0, problem.start), 0, 0.0, 0, problem.start, problem.holding)]
    tick, expanded = 1, 0
    dcache: dict[tuple[str, str], float] = {}
    while heap:
        _, _, cost, mask, here, hand = heapq.heappop(heap)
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
                heapq.heappush(heap, (c2 + h(key[0], there), tick, c2, key[0], there, problem.next_hand(i, hand)))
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


class _Heuristic:
    """An admissible h(mask, here): the larger of two lower bounds, in the metric closure of
    ``dist``, over the places where remaining actions can still happen (a node's possible
    places: its current place, and the places its pending moves and those of its supports lead
    to):

    * tour bound: the places that are certain (a single possibility) must all be visited — the
      distance to the nearest plus a minimum spanning tree of them;
    * delivery bound: with one hand, the stretches between Pick(x) and Place(x) are disjoint
      parts of the walk, and so are the stretches leading to each Pick (from ``here`` or from
      another object's Place); sum their shortest possible lengths.
    """

    def __init__(self, problem: OrderingProblem, closure: dict[tuple[str, str], float]) -> None:
        self.p, self.d = problem, closure
        self.cache: dict[int, tuple] = {}
        self.pick_of = {a.obj: i for i, a in enumerate(problem.actions) if a.kind == "Pick"}
        self.sorted_in: dict[str, list[tuple[float, str]]] = {}
        # an action's possible places depend only on the Place bits of nodes it can hang from
        self.relevant = tuple(self._relevant_bits(i) for i in range(len(problem.actions)))
        self.wcache: dict[tuple[int, int], frozenset[str]] = {}
        self.trees: dict[tuple[str, ...], float] = {}
        self.between: dict[tuple[frozenset[str], frozenset[str]], float] = {}

    def _start(self, i: int) -> str | None:
        a = self.p.actions[i]
        if a.kind == "Pick":
            return self.p.parent0.get(a.obj)
        return a.target if a.kind == "Place" else a.obj

    def _relevant_bits(self, i: int) -> int:
        p, bits, todo, seen = self.p, 0, [self._start(i)], set()
        while todo:
            n = todo.pop()
            if n is None or n in seen:
                continue
            seen.add(n)
            todo.append(p.parent0.get(n))
            pb = p.placed_by.get(n)
            if pb is not None:
                bits |= 1 << pb[0]
                todo.append(pb[1])
        return bits

    def possible(self, node: str, mask: int, memo: dict, _seen: frozenset[str] = frozenset()) -> frozenset[str]:
        """Return the places ``node`` can be at from state ``mask`` on, while it can be acted on."""
        got = memo.get(node)
        if got is not None:
            return got
        p = self.p
        if p.kind.get(node, "object") in PLACE_KINDS:
            return frozenset((node,))
        if node in _seen:  # a cycle: the outer call already collects these places
            return frozenset()
        seen = _seen | {node}
        out: set[str] = set()
        par = p.parent_at(node, mask)
        if par is not None:
            out |= self.possible(par, mask, memo, seen)
        pb = p.placed_by.get(node)
        if pb is not None and not mask >> pb[0] & 1:
            out |= self.possible(pb[1], mask, memo, seen)
        res = frozenset(out)
        if not _seen:
            memo[node] = res
        return res

    def _where(self, i: int, mask: int, memo: dict) -> frozenset[str]:
        a = self.p.actions[i]
        if a.kind == "Pick":
            par = self.p.parent_at(a.obj, mask)
            return self.possible(par, mask, memo) if par is not None else frozenset()
        return self.possible(a.target if a.kind == "Place" else a.obj, mask, memo)

    def _incoming(self, x: str) -> list[tuple[float, str]]:
        got = self.sorted_in.get(x)
        if got is None:
            got = self.sorted_in[x] = sorted((v, t) for (t, y), v in self.d.items() if y == x)
        return got

    def _per_mask(self, mask: int) -> tuple:
        got = self.cache.get(mask)
        if got is not None:
            return got
        p, d = self.p, self.d
        memo: dict[str, frozenset[str]] = {}
        where = {}
        for i in range(len(p.actions)):
            if mask >> i & 1:
                continue
            key = (i, mask & self.relevant[i])
            w = self.wcache.get(key)
            if w is None:
                w = self.wcache[key] = self._where(i, mask, memo)
            where[i] = w
        pts = tuple(sorted({next(iter(w)) for w in where.values() if len(w) == 1}))
        deliv, held = 0.0, None
        picks: list[tuple[int, frozenset[str]]] = []
        owners: dict[str, set[int]] = {}  # place -> remaining Place actions that may happen there
        for i, w in where.items():
            a = p.actions[i]
            if a.kind != "Place" or not w:
                continue
            for t in w:
                owners.setdefault(t, set()).add(i)
            pi = self.pick_of.get(a.obj)
            if pi is not None and not mask >> pi & 1:
                wp = where[pi]
                if wp:
                    picks.append((i, wp))
                    pair = (wp, w)
                    v = self.between.get(pair)
                    if v is None:
                        v = self.between[pair] = _min_between(d, wp, w)
                    deliv += v
            else:
                held = w
        base = []
        for i, wp in picks:
            inc = float("inf")
            for x in wp:
                for v, t in self._incoming(x):
                    if v >= inc:
                        break
                    o = owners.get(t)
                    if o and (len(o) > 1 or i not in o):
                        inc = v
                        break
            base.append((wp, inc))
        tree = self.trees.get(pts)
        if tree is None:
            tree = self.trees[pts] = _mst(pts, d)
        got = self.cache[mask] = (pts, tree, deliv, tuple(base), held)
        return got

    def __call__(self, mask: int, here: str) -> float:
        pts, tree, deliv, base, held = self._per_mask(mask)
        d = self.d
        tour = (min([d[(here, f)] for f in pts]) + tree) if pts else 0.0
        lead = min([d[(here, t)] for t in held]) if held else 0.0
        inc = 0.0
        for wp, b in base:
            if len(wp) == 1:
                for x in wp:
                    v = d[(here, x)]
            else:
                v = min([d[(here, x)] for x in wp])
            inc += v if v < b else b
        total = deliv + lead + inc
        return total if total > tour else tour


def _min_between(d: dict[tuple[str, str], float], a: frozenset[str], b: frozenset[str]) -> float:
    """Return the least ``d`` from a place of ``a`` to a place of ``b``."""
    return min([d[(x, y)] for x in a for y in b])


def _mst(pts: tuple[str, ...], d: dict[tuple[str, str], float]) -> float:
    """Return the weight of a minimum spanning tree of ``pts`` under ``d`` (Prim; symmetrised by
    the smaller direction, which keeps it a lower bound)."""
    if len(pts) < 2:
        return 0.0
    inf = float("inf")
    key = {q: min(d[(pts[0], q)], d[(q, pts[0])]) for q in pts[1:]}
    total = 0.0
    while key:
        q = min(key, key=key.__getitem__)
        total += key.pop(q)
        for r in key:
            w = min(d[(q, r)], d[(r, q)])
            if w < key[r]:
                key[r] = w
    return total if total < inf else 0.0


def _order(back: dict, key: tuple[int, str]) -> tuple[int, ...]:
    out = []
    while key in back:
        key, i = back[key]
        out.append(i)
    return tuple(reversed(out))
