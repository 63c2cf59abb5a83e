"""The ordering problem (paper Alg. 2): edit actions K, constraints C, and the state-dependent
rules, compiled for fast search.

A search state is the set of actions done (a bit mask) and the robot's place. The world state
follows from the mask: a node whose Place is done hangs under that Place's target, any other node
under its belief parent; a container is open iff its Open is done and its Close is not (else its
belief state). Hence the cost to go depends only on (mask, place) — what the exact search
memoises. The hand follows from the mask too (picked, not yet placed).

Action rules checked per state (besides the static precedences): Pick needs an empty hand, Place(x)
needs x in the hand (so after Pick(x) the next manipulation is Place(x)); neither may touch the
inside of a container that is closed at that moment; Place(x, y) needs y outside x's subtree.
Close(k) waits until no action still to do touches the inside of k *in the state at that moment*
(an object already carried out of k does not keep k open). Open/Close do not need a free hand. The place of an action is the receptacle (or room) holding
its node at that moment — after earlier actions moved it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping

from epog_cli.planning.belief import Belief, PLACE_KINDS, is_place, relation_for
from epog_cli.planning.edits import GoalEdge, constraints, edit_actions
from epog_cli.planning.primitives import Action

Dist = Callable[[str, str], float]
HAND = None


@dataclass(frozen=True)
class OrderingProblem:
    """Edit actions with precedences and the data to evaluate them in any search state."""

    actions: tuple[Action, ...]
    preds: tuple[int, ...]
    start: str
    holding: str | None
    parent0: Mapping[str, str | None]
    rel0: Mapping[str, str]
    kind: Mapping[str, str]
    openable_in: Mapping[str, bool]
    open0: Mapping[str, bool]
    placed_by: Mapping[str, tuple[int, str, str]]
    open_idx: Mapping[str, int]
    close_idx: Mapping[str, int]
    dist: Dist = field(repr=False)

    @property
    def full(self) -> int:
        """Return the mask with every action done."""
        return (1 << len(self.actions)) - 1

    def parent_at(self, node: str, mask: int) -> str | None:
        """Return ``node``'s parent in the state ``mask`` (``None``: in the hand / the house)."""
        pb = self.placed_by.get(node)
        if pb is not None and mask >> pb[0] & 1:
            return pb[1]
        return self.parent0.get(node)

    def _rel_at(self, node: str, mask: int) -> str:
        pb = self.placed_by.get(node)
        if pb is not None and mask >> pb[0] & 1:
            return pb[2]
        return self.rel0.get(node, "on")

    def is_open(self, c: str, mask: int) -> bool:
        """Return whether container ``c`` is open in state ``mask``."""
        ci = self.close_idx.get(c)
        if ci is not None and mask >> ci & 1:
            return False
        oi = self.open_idx.get(c)
        if oi is not None and mask >> oi & 1:
            return True
        return self.open0.get(c, True)

    def location(self, node: str, mask: int) -> str | None:
        """Return the place holding ``node`` in state ``mask`` (``None`` if it is in the hand)."""
        cur: str | None = node
        while cur is not None and self.kind.get(cur, "object") not in PLACE_KINDS:
            cur = self.parent_at(cur, mask)
        return cur

    def closed_around(self, node: str, mask: int, include_self: bool) -> bool:
        """Return whether some container enclosing ``node`` (or ``node`` itself) is closed."""
        if include_self and self.openable_in.get(node) and not self.is_open(node, mask):
            return True
        cur = node
        while True:
            p = self.parent_at(cur, mask)
            if p is None:
                return False
            if self._rel_at(cur, mask) == "in" and p in self.open0 and not self.is_open(p, mask):
                return True
            cur = p

    def _inside(self, node: str, ancestor: str, mask: int) -> bool:
        cur: str | None = node
        while cur is not None:
            if cur == ancestor:
                return True
            cur = self.parent_at(cur, mask)
        return False

    def place(self, i: int, mask: int, robot: str) -> str:
        """Return where action ``i`` happens in state ``mask`` (robot at ``robot``)."""
        a = self.actions[i]
        node = a.target if a.kind == "Place" else a.obj
        return self.location(node, mask) or robot

    def applicable(self, i: int, mask: int, hand: str | None) -> bool:
        """Return whether action ``i`` may run in state ``mask`` with ``hand`` held."""
        if self.preds[i] & ~mask:
            return False
        a = self.actions[i]
        if (a.kind == "Pick" and hand is not None) or (a.kind == "Place" and hand != a.obj):
            return False
        return self.state_allows(i, mask) and not self.close_waits(i, mask, hand)

    def close_waits(self, i: int, mask: int, hand: str | None) -> bool:
        """Return whether action ``i`` is a Close that must wait: an action still to do touches the
        inside of its container in state ``mask`` (this depends on the Picks done and the hand, so
        it is not part of :meth:`state_allows`)."""
        a = self.actions[i]
        return a.kind == "Close" and self.inside_needed(a.obj, mask, hand, i)

    def state_allows(self, i: int, mask: int) -> bool:
        """Return whether action ``i`` passes the rules that depend on where nodes hang and which
        containers are open in ``mask`` (no closed container in the way, a Place not into its own
        subtree; Open needs it closed, Close open) — :meth:`applicable` without precedences and
        hand. Only the Place, Open and Close bits of ``mask`` matter."""
        a = self.actions[i]
        if a.kind == "Pick":
            return not self.closed_around(a.obj, mask, False)
        if a.kind == "Place":
            return not self._inside(a.target, a.obj, mask) and not self.closed_around(a.target, mask, True)
        if a.kind == "Open":
            return not self.is_open(a.obj, mask)
        return self.is_open(a.obj, mask)

    def enclosed_by(self, node: str, k: str, mask: int, hand: str | None) -> bool:
        """Return whether ``node`` is inside container ``k`` (an ``in`` edge into k on its chain)
        in state ``mask``; a node in the hand (``hand`` or carried under it) is inside nothing."""
        cur = node
        for _ in range(len(self.parent0) + 1):
            if cur == hand:
                return False
            p = self.parent_at(cur, mask)
            if p is None:
                return False
            if p == k:
                return self._rel_at(cur, mask) == "in"
            cur = p
        return False

    def inside_needed(self, k: str, mask: int, hand: str | None, skip: int = -1) -> bool:
        """Return whether an action not done in ``mask`` (other than ``skip``) touches the inside
        of ``k`` in that state: picks a node in k, places into k or onto a node in k, or opens or
        closes a container in k."""
        for j, b in enumerate(self.actions):
            if j == skip or mask >> j & 1:
                continue
            if b.kind == "Place":
                if b.target == k or self.enclosed_by(b.target, k, mask, hand):
                    return True
            elif b.obj != k and self.enclosed_by(b.obj, k, mask, hand):
                return True
        return False

    def next_hand(self, i: int, hand: str | None) -> str | None:
        """Return the hand after action ``i``."""
        a = self.actions[i]
        return a.obj if a.kind == "Pick" else None if a.kind == "Place" else hand

    def step_cost(self, here: str, there: str) -> float:
        """Return the travel cost from ``here`` to ``there`` (0 when equal)."""
        return 0.0 if here == there else float(self.dist(here, there))


def build_problem(b: Belief, goal: tuple[GoalEdge, ...], dist: Dist, close_after: bool = True) -> OrderingProblem:
    """Return the ordering problem of the edit set between belief ``b`` and bound ``goal``."""
    acts = tuple(edit_actions(b, goal, close_after))
    cons = constraints(b, list(acts))
    index = {a: i for i, a in enumerate(acts)}
    preds = [0] * len(acts)
    for a, c in cons:
        preds[index[c]] |= 1 << index[a]
    s = b.scene
    nodes = s.nodes()
    parent0 = {n.id: s.parent(n.id) for n in nodes}
    if b.holding is not None:
        parent0[b.holding] = HAND
    rel0 = {n.id: s.relation(n.id) or "on" for n in nodes}
    placed_by = {a.obj: (i, a.target, relation_for(s, a.target)) for i, a in enumerate(acts) if a.kind == "Place"}
    return OrderingProblem(
        actions=acts, preds=tuple(preds), start=b.robot_place, holding=b.holding,
        parent0=parent0, rel0=rel0, kind={n.id: n.kind if is_place(n) or n.kind not in PLACE_KINDS else "parking"
                                          for n in nodes},
        openable_in={n.id: bool(n.openable and n.container) for n in nodes},
        open0={n.id: bool(n.open) for n in nodes if n.openable},
        placed_by=placed_by,
        open_idx={a.obj: i for i, a in enumerate(acts) if a.kind == "Open"},
        close_idx={a.obj: i for i, a in enumerate(acts) if a.kind == "Close"},
        dist=dist)


def with_walks(problem: OrderingProblem, order: tuple[int, ...]) -> tuple[tuple[Action, ...], float]:
    """Return the plan for ``order`` with a Walk before each action away from the robot, and its
    travel cost."""
    mask, here, cost, plan = 0, problem.start, 0.0, []
    for i in order:
        there = problem.place(i, mask, here)
        if there != here:
            cost += problem.step_cost(here, there)
            plan.append(Action("Walk", there))
            here = there
        plan.append(problem.actions[i])
        mask |= 1 << i
    return tuple(plan), cost
