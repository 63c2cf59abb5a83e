"""``exact``: optimal ordering by A* over (actions done, robot place).

The world state is a function of the done-set (see :mod:`.problem`), so the cheapest cost to
reach (mask, place) is all that matters: states are memoised, and reopened only when reached more
cheaply. The heuristic is ``h = max(tour_bound, delivery_bound)``, two lower bounds on the travel
still needed, measured in the metric closure of ``dist`` over the places the problem can visit (a
metric never above ``dist``, so both bounds hold for any distance function); with an admissible h
the first goal popped is optimal.

* :meth:`_Bounds.tour_bound` — every place that some remaining action can only happen at must be
  visited: the distance from the robot to the nearest of them plus a minimum spanning tree of them.
* :meth:`_Bounds.delivery_bound` — with one hand, the walk splits into disjoint stretches: from
  each Pick(x) to its Place(x) (at least the shortest distance between their possible places), to
  the Place of the object in the hand (from the robot), and leading to each Pick (from the robot,
  or from a place where another object's Place can happen); the sum of their shortest lengths.

Where an action can still happen depends only on which Place, Open and Close actions are done
(where each node hangs, which containers are open) — the state's *arrangement* — never on which
Picks are done. The Pick children of a state share its arrangement, so the possible places, where
actions happen, whether they are blocked by a closed container, and the per-object parts of the
delivery bound are computed once per arrangement (:class:`_Arrangement`); a state then costs a few
set and bit operations.
"""

from __future__ import annotations

import heapq
from typing import NamedTuple

from epog_cli.planning.belief import PLACE_KINDS
from epog_cli.planning.search.problem import OrderingProblem, with_walks
from epog_cli.planning.search.result import SearchResult


def exact_search(problem: OrderingProblem) -> SearchResult | None:
    """Return an optimal plan (minimum travel) for ``problem``, or ``None`` if no valid order."""
    n, full = len(problem.actions), problem.full
    bounds = _Bounds(problem, metric_closure(problem))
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
            if not arr.allowed(i) or problem.close_waits(i, mask, hand):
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


class _Arrangement:
    """What one arrangement (the done Place/Open/Close actions, ``static``) fixes for every action:
    ``where`` — the places a pending action can still happen at (its node's current place, and the places
    pending moves of it or its supports lead to); ``place`` — where it happens now (``None``: where
    the robot is, :meth:`place`); ``allowed(i)`` — its container/subtree rules (:meth:`OrderingProblem.applicable`
    without the precedences and the hand); ``only_at`` — per place, the bits of the actions that can
    happen only there; ``deliveries`` — per pending Place(x) whose Pick(x) may still be pending:
    (Pick index, the Pick's places, the shortest Pick→Place stretch, the cap on the stretch leading
    to the Pick); ``holds`` — per pending Place(x), its places (used when x is in the hand)."""

    def __init__(self, bounds: "_Bounds", static: int, parent: "_Arrangement | None" = None,
                 done: int | None = None) -> None:
        p, n = bounds.p, len(bounds.p.actions)
        memo: dict = {}
        self.p, self.static = p, static
        self._place: dict[int, str | None] = {}
        self._allowed: dict[int, bool] = {}
        if parent is None:
            self.where = [bounds.where(i, static, memo) if not static >> i & 1 else frozenset() for i in range(n)]
        else:  # one more action done: only the actions that can hang from what it moved change
            self.where = list(parent.where)
            self.where[done] = frozenset()
            for i in range(n):
                if bounds.relevant[i] >> done & 1 and not static >> i & 1:
                    self.where[i] = bounds.where(i, static, memo)
        only_at: dict[str, int] = {}
        for i, w in enumerate(self.where):
            if len(w) == 1:
                (q,) = w
                only_at[q] = only_at.get(q, 0) | 1 << i
        self.only_at = only_at
        pending_places = [i for i in bounds.place_actions if not static >> i & 1 and self.where[i]]
        owners: dict[str, set[int]] = {}  # place -> pending Place actions that may happen there
        for i in pending_places:
            for t in self.where[i]:
                owners.setdefault(t, set()).add(i)
        self.holds = {i: self.where[i] for i in pending_places}
        self.deliveries = []
        for i in pending_places:
            pi = bounds.pick_of.get(p.actions[i].obj)
            wp = self.where[pi] if pi is not None else frozenset()
            if not wp:
                self.deliveries.append((i, pi, wp, 0.0, 0.0))
            else:
                self.deliveries.append((i, pi, wp, bounds.between(wp, self.where[i]), bounds.lead_in(wp, owners, i)))

    def place(self, i: int) -> str | None:
        """Return where action ``i`` happens in this arrangement (``None``: where the robot is)."""
        if i in self._place:
            return self._place[i]
        got = self._place[i] = self.p.place(i, self.static, "") or None
        return got

    def allowed(self, i: int) -> bool:
        """Return whether action ``i`` passes the container and subtree rules here."""
        got = self._allowed.get(i)
        if got is None:
            got = self._allowed[i] = self.p.state_allows(i, self.static)
        return got


class _Summary(NamedTuple):
    """What the bounds need of one state: the places some remaining action can only happen at
    (``certain``) and their MST weight (``tree``); the sum of the shortest pending Pick→Place
    stretches (``deliveries``); per pending Pick, its possible places and the cap on the stretch
    leading to it (``leads``) and the caps' sum (``caps``); the possible places of the held object's
    Place (``held``, or None)."""

    certain: tuple[str, ...]
    tree: float
    deliveries: float
    leads: tuple[tuple[frozenset[str], float], ...]
    held: frozenset[str] | None
    caps: float


class _Bounds:
    """The admissible heuristic of :func:`exact_search`: ``h(mask, here)`` is the larger of
    :meth:`tour_bound` and :meth:`delivery_bound` (see the module doc), in the metric closure
    ``d``. Arrangements and per-mask summaries are memoised."""

    def __init__(self, problem: OrderingProblem, closure: dict[tuple[str, str], float]) -> None:
        self.p, self.d = problem, closure
        acts = problem.actions
        self.static_bits = sum(1 << i for i, a in enumerate(acts) if a.kind != "Pick")
        self.pick_of = {a.obj: i for i, a in enumerate(acts) if a.kind == "Pick"}
        self.place_actions = tuple(i for i, a in enumerate(acts) if a.kind == "Place")
        # an action's possible places depend only on the Place bits of nodes it can hang from
        self.relevant = tuple(self._relevant_bits(i) for i in range(len(acts)))
        self._arrangements: dict[int, _Arrangement] = {}
        self._summaries: dict[int, _Summary] = {}
        self._where: dict[tuple[int, int], frozenset[str]] = {}
        self._trees: dict[tuple[str, ...], float] = {}
        self._between: dict[tuple[frozenset[str], frozenset[str]], float] = {}
        self._incoming: dict[str, list[tuple[float, str]]] = {}

    # ---- the heuristic ----------------------------------------------------------------------
    def h(self, mask: int, here: str, arr: _Arrangement | None = None) -> float:
        """Return max(tour_bound, delivery_bound) for state (mask, here); ``arr`` is the mask's
        arrangement when the caller has it."""
        s = self.summary(mask, arr)
        tour = self.tour_bound(s, here)
        delivery = self.delivery_bound(s, here)
        return delivery if delivery > tour else tour

    def tour_bound(self, s: "_Summary", here: str) -> float:
        """Return the distance from ``here`` to the nearest place that some remaining action can
        only happen at, plus a minimum spanning tree of all such places (0 when there are none)."""
        if not s.certain:
            return 0.0
        d = self.d
        return min([d[(here, f)] for f in s.certain]) + s.tree

    def delivery_bound(self, s: "_Summary", here: str) -> float:
        """Return the sum of the disjoint stretches the walk must still contain: each pending
        Pick(x)→Place(x); the way from ``here`` to the held object's Place; and the way leading to
        each pending Pick, which starts where the hand last became empty — at a place where another
        object's Place can happen (at least the Pick's ``cap``), or, for at most one Pick and only
        with an empty hand, ``here``."""
        d = self.d
        if s.held:
            lead = min([d[(here, t)] for t in s.held])
            return s.deliveries + lead + (s.caps if s.caps < float("inf") else self._one_from_here(s, here))
        gain = 0.0  # the most that starting one Pick's stretch at ``here`` can save on its cap
        for wp, cap in s.leads:
            v = min([d[(here, x)] for x in wp])
            if cap - v > gain:
                gain = cap - v
        return s.deliveries + (s.caps - gain if gain < float("inf") else self._one_from_here(s, here))

    def _one_from_here(self, s: "_Summary", here: str) -> float:
        """Return the leading stretches when some Pick has no cap (no other pending Place can
        precede it): each Pick's stretch is at least the shorter of its cap and the way from
        ``here`` (a weaker sum, still a lower bound)."""
        total = 0.0
        for wp, cap in s.leads:
            v = min([self.d[(here, x)] for x in wp])
            total += v if v < cap else cap
        return total

    # ---- per state and per arrangement ------------------------------------------------------
    def arrangement(self, mask: int, parent: _Arrangement | None = None, done: int | None = None) -> _Arrangement:
        """Return the arrangement of ``mask`` (memoised by its Place/Open/Close bits); ``parent``
        is that of ``mask`` without action ``done``, when known (it is then derived from it)."""
        static = mask & self.static_bits
        got = self._arrangements.get(static)
        if got is None:
            got = self._arrangements[static] = _Arrangement(self, static, parent, done)
        return got

    def summary(self, mask: int, arr: _Arrangement | None = None) -> "_Summary":
        """Return what the bounds need of state ``mask`` (:class:`_Summary`), memoised."""
        got = self._summaries.get(mask)
        if got is not None:
            return got
        arr = arr or self.arrangement(mask)
        certain = tuple(sorted(q for q, bits in arr.only_at.items() if bits & ~mask))
        tree = self._trees.get(certain)
        if tree is None:
            tree = self._trees[certain] = _mst(certain, self.d)
        deliveries, leads, held = 0.0, [], None
        for i, pi, wp, between, cap in arr.deliveries:
            if pi is not None and not mask >> pi & 1:
                if wp:
                    leads.append((wp, cap))
                    deliveries += between
            else:
                held = arr.holds[i]
        caps = 0.0
        for _, cap in leads:
            caps += cap
        got = self._summaries[mask] = _Summary(certain, tree, deliveries, tuple(leads), held, caps)
        return got

    # ---- where actions can happen -----------------------------------------------------------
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

    def where(self, i: int, mask: int, memo: dict) -> frozenset[str]:
        """Return the places action ``i`` can happen at from state ``mask`` on."""
        key = (i, mask & self.relevant[i])
        got = self._where.get(key)
        if got is None:
            a = self.p.actions[i]
            if a.kind == "Pick":
                par = self.p.parent_at(a.obj, mask)
                got = self.possible(par, mask, memo) if par is not None else frozenset()
            else:
                got = self.possible(a.target if a.kind == "Place" else a.obj, mask, memo)
            self._where[key] = got
        return got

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

    # ---- distances between place sets ---------------------------------------------------------
    def between(self, a: frozenset[str], b: frozenset[str]) -> float:
        """Return the least distance from a place of ``a`` to a place of ``b``."""
        got = self._between.get((a, b))
        if got is None:
            got = self._between[(a, b)] = min([self.d[(x, y)] for x in a for y in b])
        return got

    def lead_in(self, wp: frozenset[str], owners: dict[str, set[int]], own: int) -> float:
        """Return the cap on the stretch leading to a Pick at ``wp``: the shortest distance into
        ``wp`` from a place where a pending Place other than ``own`` can happen (inf if none)."""
        cap = float("inf")
        for x in wp:
            for v, t in self._sorted_incoming(x):
                if v >= cap:
                    break
                o = owners.get(t)
                if o and (len(o) > 1 or own not in o):
                    cap = v
                    break
        return cap

    def _sorted_incoming(self, x: str) -> list[tuple[float, str]]:
        got = self._incoming.get(x)
        if got is None:
            got = self._incoming[x] = sorted((v, t) for (t, y), v in self.d.items() if y == x)
        return got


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
