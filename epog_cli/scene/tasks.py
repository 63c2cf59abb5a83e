"""Tasks (paper Table I, DESIGN.md §5): goal relations over categories, and the scene filter.

A goal relation says ``child`` (a category) must sit directly on/in a node of category ``parent``.
Categories are bound to nodes: a task is satisfied in a scene when some assignment of one node per
category makes every relation hold (the same Plate under Apple, Bread and Fork, and on the table).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any, Iterable, Mapping

from epog_cli.errors import UserError
from epog_cli.scene.labels import is_safe_category
from epog_cli.scene.model import Scene
from epog_cli.vocabulary import ROOM_TYPES


@dataclass(frozen=True)
class GoalRelation:
    """``child`` must be directly ``relation`` ``parent`` (categories)."""

    child: str
    relation: str
    parent: str

    def __str__(self) -> str:
        return f"{self.child} {self.relation} {self.parent}"


@dataclass(frozen=True)
class Task:
    """A benchmark task.

    ``rooms``: room types a filtered scene has exactly one of each; ``placement``: (category,
    room type) pairs the filter requires (the task objects start in these rooms);
    ``scene_count``: how many scenes of the paper set belong to this task.
    """

    name: str
    title: str
    goals: tuple[GoalRelation, ...]
    rooms: tuple[str, ...] = ROOM_TYPES
    placement: tuple[tuple[str, str], ...] = ()
    scene_count: int = 10

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str = "task") -> "Task":
        """Return the task described by a mapping (a composed ``task`` config group)."""
        try:
            goals = tuple(GoalRelation(str(g["child"]), str(g.get("relation", "on")), str(g["parent"]))
                          for g in data["goals"])
            placement = tuple((str(k), str(v)) for k, v in dict(data.get("placement") or {}).items())
            task = cls(name=str(data["name"]), title=str(data.get("title", data["name"])), goals=goals,
                       rooms=tuple(data.get("rooms") or ROOM_TYPES), placement=placement,
                       scene_count=int(data.get("scene_count", 10)))
        except (KeyError, TypeError, ValueError) as e:
            raise UserError(where, f"malformed task definition ({e})", "see conf/task/breakfast.yaml") from None
        for c in task.categories() + tuple(r for _, r in placement):
            if not is_safe_category(c):
                raise UserError(where, f"unsafe category label {c!r}", "use ProcTHOR objectType names")
        if not goals:
            raise UserError(where, "a task needs at least one goal relation")
        for g in goals:
            if g.relation not in ("on", "in"):
                raise UserError(where, f"goal {g.child} -> {g.parent}: unknown relation {g.relation!r}",
                                "use \"on\" or \"in\", quoted in YAML (a bare on reads as true)")
        return task

    def categories(self) -> tuple[str, ...]:
        """Return the task's categories (children and parents) in first-mention order."""
        out: list[str] = []
        for g in self.goals:
            for c in (g.child, g.parent):
                if c not in out:
                    out.append(c)
        return tuple(out)

    def movable(self) -> tuple[str, ...]:
        """Return the categories that must be moved (goal children), in first-mention order."""
        out: list[str] = []
        for g in self.goals:
            if g.child not in out:
                out.append(g.child)
        return tuple(out)


def _holds(scene: Scene, task: Task, binding: Mapping[str, str]) -> bool:
    return all(scene.parent(binding[g.child]) == binding[g.parent] and scene.relation(binding[g.child]) == g.relation
               for g in task.goals)


def goal_bindings(scene: Scene, task: Task) -> Iterable[dict[str, str]]:
    """Yield every assignment {category: node id} of distinct nodes under which all goals hold.

    Brute force over all combinations: the reference :func:`goal_bindings_fast` is tested against.
    """
    cats = task.categories()
    pools = [[n.id for n in scene.by_category(c)] for c in cats]
    for combo in itertools.product(*pools):
        if len(set(combo)) != len(combo):
            continue
        b = dict(zip(cats, combo))
        if _holds(scene, task, b):
            yield b


def goal_binding(scene: Scene, task: Task) -> dict[str, str] | None:
    """Return the first satisfying binding {category: node id}, or ``None`` if the goal fails."""
    for b in goal_bindings_fast(scene, task):
        return b
    return None


def goal_bindings_fast(scene: Scene, task: Task) -> Iterable[dict[str, str]]:
    """Yield satisfying bindings, enumerating only parents actually holding a goal child.

    Same result set as :func:`goal_bindings` but follows parent edges, so it stays fast on
    houses with many nodes of one category.
    """
    cats = task.categories()
    parents_of: dict[str, str] = {g.child: g.parent for g in task.goals}
    roots = [c for c in cats if c not in parents_of]

    def extend(b: dict[str, str], todo: list[str]) -> Iterable[dict[str, str]]:
        if not todo:
            if len(set(b.values())) == len(b) and _holds(scene, task, b):
                yield dict(b)
            return
        c, rest = todo[0], todo[1:]
        if c in parents_of and parents_of[c] in b:
            cands = [x for x in scene.children(b[parents_of[c]]) if scene.node(x).category == c]
        else:
            cands = [n.id for n in scene.by_category(c)]
        for x in cands:
            b[c] = x
            yield from extend(b, rest)
            del b[c]

    order = _topological(cats, parents_of, roots)
    yield from extend({}, order)


def _topological(cats: tuple[str, ...], parents_of: Mapping[str, str], roots: list[str]) -> list[str]:
    order: list[str] = []
    frontier = list(roots)
    while frontier:
        c = frontier.pop(0)
        order.append(c)
        frontier.extend(k for k in cats if parents_of.get(k) == c and k not in order and k not in frontier)
    order.extend(c for c in cats if c not in order)  # cycles in a malformed task: still terminate
    return order


def goal_satisfied(scene: Scene, task: Task) -> bool:
    """Return whether the task's goal relations hold in ``scene``."""
    return goal_binding(scene, task) is not None


def room_types(scene: Scene) -> dict[str, list[str]]:
    """Return {room type: [room ids]} for the scene's rooms."""
    out: dict[str, list[str]] = {}
    for r in scene.rooms():
        out.setdefault(r.category, []).append(r.id)
    return out


def passes_filter(scene: Scene, task: Task) -> bool:
    """Return whether ``scene`` satisfies the task's filter of the released EPoG protocol.

    Exactly one room of each type in ``task.rooms`` and, for each (category, room type) in
    ``task.placement``, at least one node of that category starting in that room.
    """
    types = room_types(scene)
    if any(len(types.get(t, [])) != 1 for t in task.rooms):
        return False
    for cat, rtype in task.placement:
        if len(types.get(rtype, [])) != 1:
            return False
        room = types[rtype][0]
        if not any(scene.room_of(n.id) == room for n in scene.by_category(cat)):
            return False
    return True


def start_room(scene: Scene, task: Task) -> str:
    """Return the room the robot starts in: the first room by id whose type the filter does not
    name (DESIGN.md §5), else the first room by id."""
    named = {r for _, r in task.placement}
    rooms = scene.rooms()
    for r in rooms:
        if r.category not in named:
            return r.id
    return rooms[0].id
