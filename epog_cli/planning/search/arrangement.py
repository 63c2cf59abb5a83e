"""Arrangements for the ``exact`` search's bounds: what the done Place/Open/Close actions fix.

Where an action can still happen, whether it is blocked by a closed container, and whether a
Close must wait depend only on where nodes hang and which containers are open — on the Place,
Open and Close bits of a state, never on its Pick bits (apart from the hand, which
:meth:`Arrangement.close_waits` is given). The Pick children of a state share its arrangement.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

from epog_cli.planning.search.problem import OrderingProblem

Places = frozenset[str]


class BoundsView(Protocol):
    """What an arrangement asks of the bounds (:class:`.bounds.Bounds`, which builds it): the
    problem ``p``, the metric closure ``d``, per action the Place bits it can hang from
    (``relevant``), the (Place, its Pick) pairs (``place_pick``) and :meth:`where`."""

    p: OrderingProblem
    d: dict[tuple[str, str], float]
    relevant: tuple[int, ...]
    place_pick: tuple[tuple[int, int | None], ...]

    def where(self, i: int, mask: int, memo: dict) -> Places:
        """Return the places action ``i`` can happen at from state ``mask`` on."""
        ...


class Mover(NamedTuple):
    """A pending Place(x) of an arrangement: its action, x's Pick action (``None``: x was in the
    hand from the start), the Pick's possible places, the Place's possible places."""

    place: int
    pick: int | None
    picks_at: Places
    places_at: Places


class Arrangement:
    """What one arrangement (the done Place/Open/Close actions, ``static``) fixes for every action:
    ``where`` — the places a pending action can still happen at (its node's current place, and the
    places pending moves of it or its supports lead to); :meth:`place` — where it happens now;
    :meth:`allowed` — its container/subtree rules; :meth:`close_waits` — whether a Close must wait;
    ``only_at`` — per place, the bits of the actions that can happen only there; ``movers`` — the
    pending Places (:class:`Mover`); ``carry[a]`` — the least Pick→Place length of mover a;
    ``stretch[a][b]`` — the least length of mover a's Pick → its Place → mover b's Pick (``None``
    when a == b, or a or b lacks Pick places)."""

    def __init__(self, bounds: BoundsView, static: int, parent: "Arrangement | None" = None,
                 done: int | None = None) -> None:
        p, n = bounds.p, len(bounds.p.actions)
        memo: dict = {}
        self.p, self.static = p, static
        self._place: dict[int, str | None] = {}
        self._allowed: dict[int, bool] = {}
        self._touching: dict[str | None, dict[str, int]] = {}
        self._chains: list[list[tuple[str, str | None]]] | None = None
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
        self.movers = [Mover(i, pi, self.where[pi] if pi is not None else frozenset(), self.where[i])
                       for i, pi in bounds.place_pick if not static >> i & 1 and self.where[i]]
        self.carry, self.stretch = _stretches(self.movers, bounds.d, parent)

    def place(self, i: int) -> str | None:
        """Return where action ``i`` happens in this arrangement (``None``: where the robot is)."""
        if i in self._place:
            return self._place[i]
        got = self._place[i] = self.p.place(i, self.static, "") or None
        return got

    def allowed(self, i: int) -> bool:
        """Return whether action ``i`` passes the container and subtree rules here
        (:meth:`OrderingProblem.state_allows`)."""
        got = self._allowed.get(i)
        if got is None:
            got = self._allowed[i] = self.p.state_allows(i, self.static)
        return got

    def close_waits(self, i: int, mask: int, hand: str | None) -> bool:
        """Return :meth:`OrderingProblem.close_waits` for state ``mask`` of this arrangement: which
        actions touch the inside of a container depends on where nodes hang (this arrangement)
        and on the hand, so it is kept as bits per container and hand; the pending ones decide."""
        touching = self._touching.get(hand)
        if touching is None:
            if self._chains is None:
                self._chains = _chains(self.p, self.static)
            touching = self._touching[hand] = _touching_inside(self._chains, hand)
        return touching.get(self.p.actions[i].obj, 0) & ~mask & ~(1 << i) != 0


def _chains(p: OrderingProblem, static: int) -> list[list[tuple[str, str | None]]]:
    """Return, per action, the steps (node, container) up the chain of parents from the action's
    node (a Place's target) when nodes hang as in ``static``: container is the parent the node
    sits ``in`` (``None`` when it sits ``on`` it, and for the Open/Close/Pick of a node k on the
    step into k itself); a Place starts with ("", its target): placing into k touches k."""
    out = []
    limit = len(p.parent0) + 1
    for b in p.actions:
        node = b.target if b.kind == "Place" else b.obj
        chain: list[tuple[str, str | None]] = [("", node)] if b.kind == "Place" else []
        cur = node
        for _ in range(limit):
            par = p.parent_at(cur, static)
            if par is None:
                break
            inside = par if _rel_at(p, cur, static) == "in" and (b.kind == "Place" or par != b.obj) else None
            chain.append((cur, inside))
            cur = par
        out.append(chain)
    return out


def _touching_inside(chains: list[list[tuple[str, str | None]]], hand: str | None) -> dict[str, int]:
    """Return, per container k, the bits of the actions that touch its inside with ``hand`` held
    — the test of :meth:`OrderingProblem.inside_needed`: a Place into k, or an action whose node
    (a Place's target) has an ``in`` edge into k on its chain of parents below the hand."""
    out: dict[str, int] = {}
    for j, chain in enumerate(chains):
        bit = 1 << j
        for cur, inside in chain:
            if cur == hand:
                break
            if inside is not None:
                out[inside] = out.get(inside, 0) | bit
    return out


def _rel_at(p: OrderingProblem, node: str, static: int) -> str:
    """Return the relation of ``node`` to its parent when nodes hang as in ``static``."""
    pb = p.placed_by.get(node)
    if pb is not None and static >> pb[0] & 1:
        return pb[2]
    return p.rel0.get(node, "on")


def _stretches(movers: list[Mover], d: dict[tuple[str, str], float], parent: "Arrangement | None" = None
               ) -> tuple[list[float], list[list[float | None]]]:
    """Return (carry, stretch) of :class:`Arrangement` for ``movers``: carry[a] the least length
    from a Pick place of a to a Place place of a; stretch[a][b] the least length from a Pick place
    of a over a Place place t of a to a Pick place of b (the same t for both legs). Entries of
    movers whose places are those they had in ``parent`` are taken from it."""
    old: list[int | None] = [None] * len(movers)
    if parent is not None:
        at = {m.place: a for a, m in enumerate(parent.movers)}
        for a, m in enumerate(movers):
            pa = at.get(m.place)
            if pa is not None and parent.movers[pa] == m:
                old[a] = pa
    via = []
    for m in movers:
        via.append([(t, min([d[(x, t)] for x in m.picks_at])) for t in m.places_at] if m.picks_at else [])
    carry = [min([v for _, v in row]) if row else 0.0 for row in via]
    stretch: list[list[float | None]] = []
    for a, row in enumerate(via):
        pa = old[a]
        prow = parent.stretch[pa] if pa is not None and parent is not None else None
        out: list[float | None] = []
        for b, m in enumerate(movers):
            pb = old[b]
            if prow is not None and pb is not None:
                out.append(prow[pb])
            elif a == b or not row or not m.picks_at:
                out.append(None)
            else:
                out.append(min([v + min([d[(t, q)] for q in m.picks_at]) for t, v in row]))
        stretch.append(out)
    return carry, stretch
