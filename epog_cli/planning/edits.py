"""Graph edit operations between the belief and the goal (paper Alg. 2 step 1, DESIGN.md §6.2–6.3).

delete(e) → Pick, insert(e) → Place, substitute(open) → Open, substitute(closed) → Close. The
edit set is a set of actions plus static precedence constraints; the ordering search adds the
state-dependent ones (one hand, closed containers at the moment of acting).

Goal binding rule for receptacle categories with several instances (CounterTop, Desk...): one
instance per category (a task binds each category once), never one the planner gave up on
(``Belief.unusable``) nor one too small for its goal children together as far as the belief knows
their sizes (``scene.feasibility.has_room``: the oracle's true scene has them), the one that
already holds the most of
its goal children, then the one with the least summed travel distance from the children's
current places, then the smallest id.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from epog_cli.planning.belief import Belief, is_placeholder, location
from epog_cli.planning.primitives import Action
from epog_cli.scene.feasibility import has_room
from epog_cli.scene.model import Scene
from epog_cli.scene.tasks import Task

Dist = Callable[[str, str], float]


@dataclass(frozen=True)
class GoalEdge:
    """A bound goal relation: node ``child`` must sit directly ``relation`` node ``parent``."""

    child: str
    relation: str
    parent: str

    def __str__(self) -> str:
        return f"{self.child} {self.relation} {self.parent}"


class UnboundGoal(ValueError):
    """A goal category has no node in the belief (not found anywhere)."""

    def __init__(self, category: str) -> None:
        self.category = category
        super().__init__(f"no node for goal category {category!r}")


def bind_goal(b: Belief, task: Task, dist: Dist) -> tuple[GoalEdge, ...]:
    """Return the task's goal relations bound to belief nodes (see the module doc for the rule);
    raises :class:`UnboundGoal` when a category has no node."""
    binding: dict[str, str] = dict(b.bound)
    for cat in task.categories():
        if cat in binding:
            continue
        binding[cat] = _bind_receptacle(b, task, cat, binding, dist)
    return tuple(GoalEdge(binding[g.child], g.relation, binding[g.parent]) for g in task.goals)


def _bind_receptacle(b: Belief, task: Task, cat: str, binding: dict[str, str], dist: Dist) -> str:
    insts = [n.id for n in b.scene.by_category(cat) if n.kind in ("receptacle", "room") and n.id not in b.unusable
             and has_room(b.scene, task, n)]
    if not insts:
        raise UnboundGoal(cat)
    kids = [binding[g.child] for g in task.goals if g.parent == cat and g.child in binding]

    def key(i: str) -> tuple[int, float, str]:
        here = sum(1 for k in kids if b.scene.parent(k) == i and b.holding != k)
        far = sum(_d(dist, location(b, k), i) for k in kids)
        return (-here, far, i)

    return min(insts, key=key)


def _d(dist: Dist, a: str, b: str) -> float:
    return 0.0 if a == b else float(dist(a, b))


def enclosers(scene: Scene, node: str, include_self: bool = False) -> list[str]:
    """Return the openable containers ``node`` is inside (via ``in`` edges), nearest first;
    with ``include_self``, ``node`` itself first when it is an openable container."""
    out: list[str] = []
    if include_self and scene.node(node).openable and scene.node(node).container:
        out.append(node)
    child = node
    for p in scene.ancestors(node):
        if scene.graph.edges[p, child]["relation"] == "in" and scene.node(p).openable:
            out.append(p)
        child = p
    return out


def touched(scene: Scene, action: Action) -> list[str]:
    """Return the openable containers whose inside ``action`` touches (in the current state)."""
    if action.kind == "Pick":
        return enclosers(scene, action.obj)
    if action.kind == "Place":
        return enclosers(scene, action.target, include_self=True)
    return []


def edit_actions(b: Belief, goal: tuple[GoalEdge, ...], close_after: bool = True) -> list[Action]:
    """Return the edit actions turning the belief into the goal: Pick/Place per goal edge not
    holding yet (and per unseen placeholder child even when predicted on its goal parent, so the
    robot goes to look) (only Place when the child is in the hand), Open for each closed container whose
    inside is touched, and — with ``close_after`` — Close for those and for containers the robot
    opened earlier."""
    moves: list[Action] = []
    for g in goal:
        if b.holding == g.child:
            moves.append(Action("Place", g.child, g.parent))
        elif b.scene.parent(g.child) != g.parent or is_placeholder(g.child):
            # a placeholder already on its goal parent must still be looked at: re-seat it
            moves += [Action("Pick", g.child, b.scene.parent(g.child)), Action("Place", g.child, g.parent)]
    touch = {c for a in moves if not (a.kind == "Pick" and a.obj == b.holding) for c in touched(b.scene, a)}
    closed = sorted(c for c in touch if b.scene.node(c).open is False)
    opens = [Action("Open", c) for c in closed]
    closes = [Action("Close", c) for c in sorted(set(closed) | {c for c in b.opened if c in b.scene})] \
        if close_after else []
    return moves + opens + closes


def constraints(b: Belief, actions: list[Action]) -> frozenset[tuple[Action, Action]]:
    """Return the static precedence pairs (a, c) meaning a must come before c: Pick(x) < Place(x);
    Open(k) < every action touching inside k; Open(k) < Close(k).

    When k may be closed is not static: an object taken out of k no longer needs k open, so
    "every action touching inside k < Close(k)" is judged in the state at the moment of closing
    (:meth:`~epog_cli.planning.search.problem.OrderingProblem.applicable`), not here."""
    out: set[tuple[Action, Action]] = set()
    aset = set(actions)
    for a in actions:
        if a.kind == "Pick":
            for p in actions:
                if p.kind == "Place" and p.obj == a.obj:
                    out.add((a, p))
        for k in touched(b.scene, a):
            if Action("Open", k) in aset:
                out.add((Action("Open", k), a))
    for a in actions:
        if a.kind == "Open" and Action("Close", a.obj) in aset:
            out.add((a, Action("Close", a.obj)))
    return frozenset(out)


def goal_holds(scene: Scene, goal: tuple[GoalEdge, ...], holding: str | None = None) -> bool:
    """Return whether every bound goal edge holds in ``scene`` (nothing of it in the hand)."""
    return all(scene.parent(g.child) == g.parent and g.child != holding for g in goal)


__all__ = ["GoalEdge", "UnboundGoal", "bind_goal", "edit_actions", "constraints", "enclosers",
           "touched", "goal_holds"]
