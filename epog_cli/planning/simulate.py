"""A small symbolic simulator over belief graphs (pyperplan-style): apply actions one by one,
checking their preconditions on the scene graph. The reference the ordering searches are
validated against; independent of the search's compiled representation.

Preconditions: Walk(p) — p is a place; Pick(x, p) — hand empty, x's parent is p, the robot
stands at x's place, no closed container around x; Place(x, y) — x in the hand, the robot at y's
place, y not inside x, y neither a closed container nor inside one; Open(c)/Close(c) — c
openable and closed/open, the robot at c's place (a full hand is allowed).
"""

from __future__ import annotations

from dataclasses import dataclass

from epog_cli.planning.belief import Belief, PLACE_KINDS, apply_action, location
from epog_cli.planning.edits import enclosers
from epog_cli.planning.primitives import Action


class InvalidStep(ValueError):
    """An action whose precondition fails; the message says which."""


@dataclass(frozen=True)
class Trace:
    """The result of a replay: final belief and travel distance walked."""

    belief: Belief
    travel: float


def check(b: Belief, a: Action) -> str | None:
    """Return why ``a`` cannot run in ``b`` (a short sentence), or ``None`` if it can."""
    s = b.scene
    for n in (a.obj, a.target):
        if n is not None and n not in s:
            return f"unknown node {n}"
    if a.kind == "Walk":
        return None if s.node(a.obj).kind in PLACE_KINDS else f"{a.obj} is not a place"
    if a.kind in ("Open", "Close"):
        node = s.node(a.obj)
        if not node.openable:
            return f"{a.obj} cannot be opened"
        if node.open == (a.kind == "Open"):
            return f"{a.obj} is already {'open' if node.open else 'closed'}"
        return None if location(b, a.obj) == b.robot_place else f"robot is not at {a.obj}"
    if a.kind == "Pick":
        if b.holding is not None:
            return f"hand holds {b.holding}"
        if s.parent(a.obj) != a.target:
            return f"{a.obj} is not on {a.target}"
        if location(b, a.obj) != b.robot_place:
            return f"robot is not at {a.obj}"
        closed = [c for c in enclosers(s, a.obj) if s.node(c).open is False]
        return f"{closed[0]} is closed" if closed else None
    if b.holding != a.obj:
        return f"hand does not hold {a.obj}"
    if a.target in s.subtree(a.obj):
        return f"{a.target} is part of {a.obj}"
    if location(b, a.target) != b.robot_place:
        return f"robot is not at {a.target}"
    closed = [c for c in enclosers(s, a.target, include_self=True) if s.node(c).open is False]
    return f"{closed[0]} is closed" if closed else None


def replay(b: Belief, plan: tuple[Action, ...], dist=None) -> Trace:
    """Return the belief after running ``plan`` from ``b``; raises InvalidStep on the first
    action whose precondition fails. Travel sums ``dist`` over Walks when given."""
    travel = 0.0
    for a in plan:
        why = check(b, a)
        if why is not None:
            raise InvalidStep(f"{a}: {why}")
        if a.kind == "Walk" and dist is not None and a.obj != b.robot_place:
            travel += float(dist(b.robot_place, a.obj))
        b = apply_action(b, a)
    return Trace(b, travel)


__all__ = ["InvalidStep", "Trace", "check", "replay"]
