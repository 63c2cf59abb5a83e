"""A local planner with no hand rules (``method.repair=search``, DESIGN.md §6.6).

On a motion exception it searches short sequences of the action grammar — Pick, Place, Open,
Close over the nodes the exception names, the object in the hand, the parking place of the
robot's room and a few free receptacles there (the executor walks to each action's place on its
own, so a Walk is implied) — that end with the failed action. Every sequence is first checked
symbolically (one hand, true parents, open/closed states, nothing placed into itself, nothing
taken out of or put into a closed container); the valid ones are ranked by estimated travel
(``dist`` between the actions' places, from the robot's place), then length, then text; then, in
that order, each is run in the robot's *model world* (``RepairContext.checker``: a PyBullet world
built from the belief — what the robot has seen, where it saw it — ``executor.model``) until one
clears the exception there: every action runs and the failed action succeeds. That sequence is
returned and executed in the true world; when it fails there (something the robot had not seen was
in the way), the local planner gets the new exception (``planning.local``). Bounded: at most
``max_len`` actions, ``max_nodes`` symbolic expansions, ``max_checks`` model checks.

Pure planning logic: the model world is reached only through the ``checker`` callable.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Sequence

from epog_cli.planning.belief import Belief, is_place
from epog_cli.planning.interfaces import Checker, RepairContext, RepairProposal, TrialResult, Usage
from epog_cli.planning.primitives import Action, MotionException
from epog_cli.vocabulary import PARKING_CATEGORY

HAND = "\x00hand"  # the symbolic parent of the held object


@dataclass(frozen=True)
class SymState:
    """A light symbolic state over a belief: the hand, changed parents, changed open states."""

    holding: str | None
    parents: tuple[tuple[str, str], ...] = ()
    opens: tuple[tuple[str, bool], ...] = ()


class _Model:
    """Symbolic preconditions and effects over a belief, without copying its scene."""

    def __init__(self, b: Belief, closed: Sequence[str] = ()) -> None:
        self.b = b
        self.s = b.scene
        self.closed = frozenset(closed)  # containers the exception says are closed

    def parent(self, st: SymState, n: str) -> str | None:
        return dict(st.parents).get(n, self.s.parent(n))

    def is_open(self, st: SymState, c: str) -> bool | None:
        d = dict(st.opens)
        if c in d:
            return d[c]
        return False if c in self.closed else self.s.node(c).open

    def ancestors(self, st: SymState, n: str) -> list[str]:
        out: list[str] = []
        cur = self.parent(st, n)
        while cur is not None and cur != HAND and len(out) < 64:
            out.append(cur)
            cur = self.parent(st, cur)
        return out

    def closed_around(self, st: SymState, n: str, include_self: bool = False) -> bool:
        chain = ([n] if include_self else []) + self.ancestors(st, n)
        for c in chain:
            node = self.s.node(c)
            if node.openable and node.container and self.is_open(st, c) is False:
                return True
        return False

    def valid(self, st: SymState, a: Action) -> bool:
        s = self.s
        if any(x is not None and x not in s for x in (a.obj, a.target)):
            return False
        if a.kind in ("Open", "Close"):
            node = s.node(a.obj)
            return node.openable and self.is_open(st, a.obj) is (a.kind == "Close") \
                and not self.closed_around(st, a.obj)
        if a.kind == "Pick":
            node = s.node(a.obj)
            return (st.holding is None and node.kind == "object" and node.pickupable is not False
                    and self.parent(st, a.obj) == a.target and not self.closed_around(st, a.obj))
        if a.kind == "Place":
            y = s.node(a.target)
            return (st.holding == a.obj and a.target != a.obj and a.obj not in self.ancestors(st, a.target)
                    and (y.supports or y.container or y.category == PARKING_CATEGORY or y.kind == "room")
                    and not self.closed_around(st, a.target, include_self=True))
        return False

    def apply(self, st: SymState, a: Action) -> SymState:
        if a.kind in ("Open", "Close"):
            opens = dict(st.opens)
            opens[a.obj] = a.kind == "Open"
            return replace(st, opens=tuple(sorted(opens.items())))
        parents = dict(st.parents)
        if a.kind == "Pick":
            parents[a.obj] = HAND
            return SymState(a.obj, tuple(sorted(parents.items())), st.opens)
        parents[a.obj] = a.target
        return SymState(None, tuple(sorted(parents.items())), st.opens)

    def place(self, st: SymState, a: Action, robot: str) -> str:
        """Return where ``a`` is carried out (the node acted on, walked up to a place)."""
        n = a.target if a.kind in ("Place", "Pick") else a.obj
        cur: str | None = n
        while cur is not None and cur != HAND:
            if is_place(self.s.node(cur)):
                return cur
            if self.s.node(cur).category == PARKING_CATEGORY:
                return self.s.room_of(cur) or robot
            cur = self.parent(st, cur)
        return robot


@dataclass(frozen=True)
class Candidate:
    """A symbolically valid sequence ending with the failed action, and its estimated travel."""

    actions: tuple[Action, ...]
    travel: float

    def key(self) -> tuple[float, int, str]:
        """Return the ranking key: travel, then length, then text."""
        return (round(self.travel, 6), len(self.actions), " ".join(map(str, self.actions)))


def primitives(exc: MotionException, ctx: RepairContext, b: Belief, free_spots: int = 2,
               extra: Sequence[str] = ()) -> list[Action]:
    """Return the actions a repair sequence is built from (see the module doc; ``extra``: nodes
    that trials of earlier candidates found in the way), sorted."""
    s = b.scene
    failed = exc.action
    named = [n for n in (*exc.objects, *extra) if n in s]
    movable = [n for n in named if s.node(n).kind == "object" and n != ctx.holding]
    containers = {n for n in named if s.node(n).openable}
    for n in (failed.obj, failed.target):
        if n is not None and n in s:
            containers |= {a for a in [n, *s.ancestors(n)] if s.node(a).openable and s.node(a).container}
    spots = [ctx.parking] if ctx.parking in s else []
    room = s.room_of(ctx.robot_place) or ctx.robot_place
    busy = {failed.target, *(s.parent(n) for n in movable)}
    others = [r for r in s.nodes() if r.kind == "receptacle" and r.supports and not r.openable
              and r.id not in busy and r.category != PARKING_CATEGORY and s.room_of(r.id) == room]
    dist = ctx.dist or (lambda a, c: 0.0)
    others.sort(key=lambda r: (float(dist(ctx.robot_place, r.id)), r.id))
    spots += [r.id for r in others[:free_spots]]
    acts: set[Action] = set()
    for c in containers:
        acts |= {Action("Open", c), Action("Close", c)}
    for o in movable:
        acts.add(Action("Pick", o, s.parent(o)))
        acts |= {Action("Place", o, d) for d in spots}
    h = ctx.holding
    if h is not None and h in s:
        acts |= {Action("Place", h, d) for d in spots} | {Action("Pick", h, d) for d in spots}
    acts.discard(failed)
    return sorted(acts)


def with_failed_nodes(b: Belief, exc: MotionException) -> Belief:
    """Return ``b`` knowing the node the failed action names when the robot has not seen it (a
    Pick from a closed container: the executor knows it is there; the robot learns it from the
    exception)."""
    a = exc.action
    if a.kind != "Pick" or a.obj in b.scene or a.target not in b.scene:
        return b
    from epog_cli.scene.model import Node

    scene = b.scene.copy()
    parent = scene.node(a.target)
    scene.add(Node(id=a.obj, category=a.obj.split("|")[0], kind="object", level=parent.level + 1,
                   room=scene.room_of(a.target), pickupable=True), a.target, "in" if parent.container else "on")
    return replace(b, scene=scene)


def candidates(exc: MotionException, ctx: RepairContext, b: Belief, max_len: int = 6,
               max_nodes: int = 20000, extra: Sequence[str] = ()) -> list[Candidate]:
    """Return the symbolically valid sequences (at most ``max_len`` actions, the failed action
    last and once) from the robot's state, cheapest first (:meth:`Candidate.key`)."""
    b = with_failed_nodes(b, exc)
    closed = [exc.objects[0]] if exc.type == "inaccessible" and exc.objects else []
    model = _Model(b, closed)
    prims = primitives(exc, ctx, b, extra=extra)
    dist = ctx.dist or (lambda a, c: 0.0)
    start = SymState(ctx.holding)
    out: list[Candidate] = []
    budget = [max_nodes]

    def leg(st: SymState, a: Action, here: str) -> tuple[float, str]:
        there = model.place(st, a, here)
        return (0.0 if there == here else float(dist(here, there))), there

    def dfs(st: SymState, seq: tuple[Action, ...], here: str, cost: float) -> None:
        if budget[0] <= 0:
            return
        budget[0] -= 1
        if model.valid(st, exc.action):
            c, _ = leg(st, exc.action, here)
            out.append(Candidate(seq + (exc.action,), cost + c))
        if len(seq) + 1 >= max_len:
            return
        for a in prims:
            if a in seq or not model.valid(st, a):
                continue
            c, there = leg(st, a, here)
            dfs(model.apply(st, a), seq + (a,), there, cost + c)

    dfs(start, (), ctx.robot_place, 0.0)
    return sorted(out, key=Candidate.key)


def _summary(n: int, checked: list[tuple[Candidate, TrialResult]]) -> str:
    if not checked:
        return f"searched {n} sequences: none is valid from this state"
    c, t = checked[0]
    return (f"searched {n} sequences, checked {len(checked)} in the model world, none clears it; "
            f"e.g. [{', '.join(map(str, c.actions))}]: {t.finding}")  # (checked in the model world)


@dataclass
class SearchRepairer:
    """``method.repair=search``: the bounded search of the module doc, checked in the model world."""

    max_len: int = 6
    max_nodes: int = 20000
    max_checks: int = 30
    rounds: int = 3
    usage: Usage = field(default_factory=Usage)
    name: str = "search"

    def repair(self, exception: MotionException, context: RepairContext) -> RepairProposal:
        """Return the cheapest sequence that clears ``exception`` in the model world, or no actions
        with failure ``no_clearing_sequence`` (``no_checker`` without a model world).

        A round checks up to ``max_checks`` candidates; when their trials meet further motion
        exceptions (an obstacle resting on the one to move, a closed box and then something on
        the plate inside), the nodes those name join the search's vocabulary for the next round,
        at most ``rounds`` rounds."""
        if context.belief is None or context.checker is None:
            return RepairProposal((), raw="", failure="no_checker")
        extra: list[str] = []
        tried: set[tuple[Action, ...]] = set()
        checked: list[tuple[Candidate, TrialResult]] = []
        total = 0
        for _ in range(max(1, self.rounds)):
            cands = [c for c in candidates(exception, context, context.belief, self.max_len, self.max_nodes, extra)
                     if c.actions not in tried]
            total += len(cands)
            found: list[str] = []
            for c in cands[:self.max_checks]:
                tried.add(c.actions)
                t = context.checker(c.actions)
                if t.ok:
                    return RepairProposal(c.actions, raw=f"[{', '.join(map(str, c.actions))}]")
                checked.append((c, t))
                found += [o for o in t.objects if o not in extra and o not in exception.objects]
            if not found:
                break
            extra += sorted(set(found))
        return RepairProposal((), raw=_summary(total, checked), failure="no_clearing_sequence")

__all__ = ["SearchRepairer", "Candidate", "candidates", "primitives", "Checker"]
