"""The lower bounds of the ``exact`` search (see :mod:`.exact` for the search itself).

Both bounds are measured in ``d``, the metric closure of the problem's distances over the places
it can visit (shortest paths, so ``d`` never exceeds ``dist`` and obeys the triangle inequality:
any walk from a place in set A through others to a place in set B is at least the least ``d``
between A and B). The walk still to go is one sequence of places; a bound sums lengths of
*disjoint* stretches of it, each at least the least ``d`` between where its ends can be.

* :meth:`Bounds.tour_bound` — every place that some remaining action can only happen at must be
  visited: the distance from the robot to the nearest of them plus a minimum spanning tree of them
  (a walk through points is at least the way to the first one plus a spanning tree of them).
* :meth:`Bounds.delivery_bound` — with one hand, Picks and Places alternate: the robot (empty
  hand) walks to some Pick(y₁), carries y₁ to its Place, walks to Pick(y₂), ... With the object x
  in the hand it first walks to Place(x). Cut the walk at every Pick: the stretch *of* object y
  runs from Pick(y) over Place(y) to the next Pick (or ends at Place(y) for the last), plus the
  stretch from the robot to the first Pick (empty hand) or from the robot over Place(x) to the
  first Pick (x in the hand). These stretches are disjoint, the next Pick after Place(y) belongs to
  a different object each time, and no Place leads into its own Pick, so every completion gives
  an *assignment* of the stretches' ends: each pending Place leads into a distinct pending Pick
  (not its own) or ends the walk (at most one does). The bound is the least such assignment,
  each stretch costing its least length over the places its Pick, its Place and the next Pick
  can be at: solved exactly (:mod:`.assignment`) once per set of moved objects; with an empty
  hand, once for every choice of the first Pick (one assignment with each column left free), so
  the bound of a state is a minimum over its first Pick. Opens and Closes lie on the stretches
  (their places only lengthen them). An object whose Pick or Place has no possible place is left
  out: its stretch merges with the one before it, which by the triangle inequality is still at
  least its two ends' distance.

Where an action can still happen depends only on which Place, Open and Close actions are done
(where each node hangs, which containers are open) — the state's *arrangement* — never on which
Picks are done. The Pick children of a state share its arrangement, so the possible places, where
actions happen, whether they are blocked by a closed container, and the stretch costs are
computed once per arrangement (:class:`.arrangement.Arrangement`); the assignments once per set
of Picks and Places done; a state then costs a minimum over a few numbers.
"""

from __future__ import annotations

from typing import NamedTuple

from epog_cli.planning.belief import PLACE_KINDS
from epog_cli.planning.search.arrangement import Arrangement, Places
from epog_cli.planning.search.assignment import forbidden_cost, solve, with_each_column_free
from epog_cli.planning.search.problem import OrderingProblem


class Summary(NamedTuple):
    """What the bounds need of one state ``mask``: the places some remaining action can only
    happen at (``certain``) and their MST weight (``tree``); with an empty hand, per pending Pick,
    its possible places and the least total of the object stretches when that Pick comes first
    (``firsts``); with object x in the hand: its Place's places (``held``), its Pick's places
    (``held_from``), the least total of the stretches of x and the pending objects when x's
    stretch starts at a place of ``held_from`` (``rest``, ``None`` if x has no Pick), and the
    state (``mask``, for :meth:`Bounds.from_here`)."""

    certain: tuple[str, ...]
    tree: float
    firsts: tuple[tuple[Places, float], ...]
    held: Places | None
    held_from: Places
    rest: float | None
    mask: int


class _Leads(NamedTuple):
    firsts: tuple[tuple[Places, float], ...]
    held: Places | None
    held_from: Places
    rest: float | None


class Bounds:
    """The admissible heuristic of the exact search: ``h(mask, here)`` is the larger of
    :meth:`tour_bound` and :meth:`delivery_bound` (see the module doc), in the metric closure
    ``d``. Arrangements, per-mask summaries and assignments are memoised."""

    def __init__(self, problem: OrderingProblem, closure: dict[tuple[str, str], float]) -> None:
        self.p, self.d = problem, closure
        acts = problem.actions
        self.static_bits = sum(1 << i for i, a in enumerate(acts) if a.kind != "Pick")
        self.move_bits = sum(1 << i for i, a in enumerate(acts) if a.kind in ("Pick", "Place"))
        pick_of = {a.obj: i for i, a in enumerate(acts) if a.kind == "Pick"}
        self.place_pick = tuple((i, pick_of.get(a.obj)) for i, a in enumerate(acts) if a.kind == "Place")
        # an action's possible places depend only on the Place bits of nodes it can hang from
        self.relevant = tuple(self._relevant_bits(i) for i in range(len(acts)))
        self._arrangements: dict[int, Arrangement] = {}
        self._summaries: dict[int, Summary] = {}
        self._leads: dict[int, _Leads] = {}
        self._after_pick: dict[int, float] = {}
        self._from_here: dict[tuple[int, str], float] = {}
        self._where: dict[tuple[int, int], Places] = {}
        self._trees: dict[tuple[str, ...], float] = {}

    # ---- the heuristic ----------------------------------------------------------------------
    def h(self, mask: int, here: str, arr: Arrangement | None = None) -> float:
        """Return max(tour_bound, delivery_bound) for state (mask, here); ``arr`` is the mask's
        arrangement when the caller has it."""
        s = self.summary(mask, arr)
        tour = self.tour_bound(s, here)
        delivery = self.delivery_bound(s, here)
        return delivery if delivery > tour else tour

    def tour_bound(self, s: Summary, here: str) -> float:
        """Return the distance from ``here`` to the nearest place that some remaining action can
        only happen at, plus a minimum spanning tree of all such places (0 when there are none)."""
        if not s.certain:
            return 0.0
        d = self.d
        return min([d[(here, f)] for f in s.certain]) + s.tree

    def delivery_bound(self, s: Summary, here: str) -> float:
        """Return the least total of the disjoint stretches the walk must still contain (module
        doc). Empty hand: the least, over the first Pick y, of the way from ``here`` to a place of
        Pick(y) plus the least assignment of the object stretches with y's column taken (0 with
        nothing to move). Object x in the hand: the least assignment with x's stretch starting at
        ``here`` — the memoised one, which starts it at the nearest place x could be picked at,
        when ``here`` is such a place, else :meth:`from_here`."""
        d = self.d
        if s.held is not None:
            if s.rest is not None and here in s.held_from:
                return s.rest
            return self.from_here(s.mask, here)
        best = 0.0 if not s.firsts else float("inf")
        for wp, rest in s.firsts:
            v = min([d[(here, x)] for x in wp]) + rest
            if v < best:
                best = v
        return best

    # ---- per state and per arrangement ------------------------------------------------------
    def arrangement(self, mask: int, parent: Arrangement | None = None, done: int | None = None) -> Arrangement:
        """Return the arrangement of ``mask`` (memoised by its Place/Open/Close bits); ``parent``
        is that of ``mask`` without action ``done``, when known (it is then derived from it)."""
        static = mask & self.static_bits
        got = self._arrangements.get(static)
        if got is None:
            got = self._arrangements[static] = Arrangement(self, static, parent, done)
        return got

    def summary(self, mask: int, arr: Arrangement | None = None) -> Summary:
        """Return what the bounds need of state ``mask`` (:class:`Summary`), memoised."""
        got = self._summaries.get(mask)
        if got is not None:
            return got
        arr = arr or self.arrangement(mask)
        certain = tuple(sorted(q for q, bits in arr.only_at.items() if bits & ~mask))
        tree = self._trees.get(certain)
        if tree is None:
            tree = self._trees[certain] = _mst(certain, self.d)
        key = mask & self.move_bits
        leads = self._leads.get(key)
        if leads is None:
            leads = self._leads[key] = self._lead_ins(key, arr)
        got = self._summaries[mask] = Summary(certain, tree, *leads, mask)
        return got

    def _split(self, key: int, arr: Arrangement) -> tuple[list[int], int | None]:
        """Return the movers of ``arr`` whose Pick is pending in ``key`` (and has places), and
        the one in the hand (``None``)."""
        pending, held = [], None
        for a, m in enumerate(arr.movers):
            if m.pick is not None and not key >> m.pick & 1:
                if m.picks_at:
                    pending.append(a)
            else:
                held = a
        return pending, held

    def _lead_ins(self, key: int, arr: Arrangement) -> _Leads:
        """Return the assignment part of :class:`Summary` for the Pick/Place bits ``key``: rows
        are the stretches of the pending movers (and of the held one), columns the pending Picks
        they may lead into plus one column for ending the walk (each row its own carry)."""
        pending, held = self._split(key, arr)
        if held is not None:
            m = arr.movers[held]
            rest = self._after_pick.get(key)
            if rest is None and m.picks_at:
                rest = solve(_fill(_raw(arr, pending + [held], pending)))[0]
            return _Leads((), m.places_at, m.picks_at, rest)
        if not pending:
            return _Leads((), None, frozenset(), 0.0)
        if len(pending) == 1:
            # Its stretch ends the walk: the bound is its carry. Not the general path's n = 1 case:
            # for a finite carry that gives the same number, but _fill turns an infinite carry
            # (no way from its Pick to its Place) into a finite forbidden cost, a weaker bound
            # (tests/test_exact_search.py, test_one_pending_object_...).
            free = [arr.carry[pending[0]]]
        else:
            free = with_each_column_free(_fill(_raw(arr, pending, pending)))
        firsts = []
        for k, b in enumerate(pending):
            m = arr.movers[b]
            firsts.append((m.picks_at, free[k]))
            if m.pick is not None:
                self._after_pick[key | 1 << m.pick] = free[k]  # the same matrix once Pick b is done
        return _Leads(tuple(firsts), None, frozenset(), None)

    def from_here(self, mask: int, here: str) -> float:
        """Return the least total of the stretches of the pending movers and of the held object's
        stretch starting at ``here`` (over its Place to the next Pick, or ending at its Place), in
        state ``mask`` with an object in the hand; memoised per Pick/Place bits and place."""
        key = (mask & self.move_bits, here)
        got = self._from_here.get(key)
        if got is None:
            arr = self.arrangement(mask)
            pending, held = self._split(key[0], arr)
            d, wq = self.d, arr.movers[held].places_at
            cost = _raw(arr, pending, pending)
            cost.append([min([d[(here, t)] + d[(t, q)] for t in wq for q in arr.movers[b].picks_at]) for b in pending]
                        + [min([d[(here, t)] for t in wq])])
            got = self._from_here[key] = solve(_fill(cost))[0]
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

    def where(self, i: int, mask: int, memo: dict) -> Places:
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

    def possible(self, node: str, mask: int, memo: dict, _seen: Places = frozenset()) -> Places:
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


def _raw(arr: Arrangement, rows: list[int], cols: list[int]) -> list[list[float | None]]:
    """Return the assignment matrix of mover stretches: row a, column b the stretch of a leading
    into b's Pick (``None``: forbidden); a last column for a's stretch ending the walk (its carry)."""
    return ([[arr.stretch[a][b] for b in cols] + [arr.carry[a]] for a in rows])


def _fill(cost: list[list[float | None]]) -> list[list[float]]:
    """Return ``cost`` with its forbidden (``None``) and infinite entries set to a cost no
    assignment of the other entries reaches (:func:`.assignment.forbidden_cost`)."""
    inf = float("inf")
    big = forbidden_cost([[x for x in row if x is not None and x < inf] for row in cost])
    return [[big if x is None or x == inf else x for x in row] for row in cost]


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
