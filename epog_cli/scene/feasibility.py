"""Which tasks a house supports (DESIGN.md §3 "Feasibility", §5). Pure: no I/O.

A task is *feasible* in a scene when every goal child category (what must be moved) has an
instance that is pickupable (the node's ``pickupable`` flag, set by the importer from what the
object is) and reachable, and every goal parent category (where things go) has a reachable
instance. *Reachable* means the node's place (:func:`~epog_cli.scene.navigation.place_of`: its
receptacle, or its room) is a finite walk from the task's start room
(:func:`~epog_cli.scene.tasks.start_room`) on the navigation map, and the arm reaches the node from
one of that place's approach poses: the executor's own reach test
(:func:`~epog_cli.scene.reach.poses_in_reach`, plain geometry, with ``reach_m`` passed in; by
default :data:`~epog_cli.scene.reach.ARM_REACH_M`, the executor's default). An object in the middle of a bed against the walls is not reachable. Objects
inside closed containers count: a plan opens them.

A goal parent must also have *room*: every goal child of its category goes onto the same instance
(:func:`~epog_cli.scene.tasks.goal_bindings`), so an instance too small to hold two of them side by
side (a 6 cm bathtub Faucet for the SoapBottle and the Cloth) cannot serve (:func:`has_room`).

A category that fails is reported under the first reason that applies, in this order:
``missing`` (no node of the category in the scene), ``not_pickupable`` (a goal child whose every
instance cannot be picked up), ``unreachable`` (no usable instance reachable), ``no_room`` (a goal
parent whose every reachable instance is too small for its goal children together).

*Filter* is the released protocol's strict scene filter (:func:`~epog_cli.scene.tasks.passes_filter`):
it chooses the benchmark set, while feasibility says whether a task can succeed at all.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from epog_cli.scene.model import Box, Node, Scene
from epog_cli.scene.reach import ARM_REACH_M, poses_in_reach
from epog_cli.scene.tasks import Task, passes_filter, start_room


@dataclass(frozen=True)
class Feasibility:
    """Why a task can or cannot succeed in one scene (categories in the task's first-mention order).

    ``missing``: goal categories with no node in the scene; ``not_pickupable``: goal children
    present, none pickupable; ``unreachable``: present (and pickupable where it must be moved) but
    no such instance reachable from ``start``, the task's start room (no walk to its place, or out
    of the arm's reach from every side of it); ``no_room``: goal parents
    reachable, but no reachable instance can hold its goal children together (:func:`has_room`).
    """

    task: str
    start: str
    missing: tuple[str, ...] = ()
    not_pickupable: tuple[str, ...] = ()
    unreachable: tuple[str, ...] = ()
    no_room: tuple[str, ...] = ()

    @property
    def feasible(self) -> bool:
        """Return whether every goal category is usable."""
        return not (self.missing or self.not_pickupable or self.unreachable or self.no_room)

    def unusable(self) -> tuple[str, ...]:
        """Return every category with no usable instance, in the task's first-mention order of
        each list (missing, not_pickupable, unreachable, no_room)."""
        return self.missing + self.not_pickupable + self.unreachable + self.no_room

    def to_dict(self) -> dict:
        """Return a JSON-ready dict (task, start, feasible and the four category lists)."""
        return {"task": self.task, "start": self.start, "feasible": self.feasible,
                "missing": list(self.missing), "not_pickupable": list(self.not_pickupable),
                "unreachable": list(self.unreachable), "no_room": list(self.no_room)}


def missing_categories(scene: Scene, task: Task) -> tuple[str, ...]:
    """Return the task's goal categories (children and parents) with no node in ``scene``, in the
    task's first-mention order. Needs no navigation map (cheap: the oracle's and the planner's
    early answer for ``object_not_found``)."""
    present = {n.category for n in scene.nodes()}
    return tuple(c for c in task.categories() if c not in present)


#: Two goal children are judged unable to share a goal parent only when, with their centres at
#: opposite edges of its top face (either of them turned 90 degrees or not), their footprints still
#: overlap by more than this. The executor keeps a placed centre inside the face and tolerates a
#: penetration of ``executor.penetration_tol_m`` (4 mm): this slack is above it, so a pair judged
#: unable to share can never be placed together (the test suite checks the two stay ordered).
FIT_SLACK_M = 0.01


def pair_fits(face: Box, a: Box, b: Box, slack: float = FIT_SLACK_M) -> bool:
    """Return whether boxes ``a`` and ``b`` could stand side by side on the top face of ``face``:
    centres inside the face, footprints (each at yaw 0 or 90 degrees) overlapping by at most
    ``slack`` along one axis."""
    w, d = face.size[0], face.size[1]
    for aw, ad in ((a.size[0], a.size[1]), (a.size[1], a.size[0])):
        for bw, bd in ((b.size[0], b.size[1]), (b.size[1], b.size[0])):
            if (aw + bw) / 2 - w <= slack or (ad + bd) / 2 - d <= slack:
                return True
    return False


def has_room(scene: Scene, task: Task, parent: Node) -> bool:
    """Return whether goal parent instance ``parent`` could hold the task's goal children of its
    category together: for every pair of those child categories some two distinct instances
    :func:`pair_fits` on it. A necessary condition only (pairs, not the whole arrangement), so
    ``False`` means the instance cannot serve; no box, or a category with no instance, is not
    judged here (``True``)."""
    cats = [g.child for g in task.goals if g.parent == parent.category]
    if parent.box is None or len(cats) < 2:
        return True
    pools = {c: [n for n in scene.by_category(c) if n.box is not None] for c in cats}
    for i, ca in enumerate(cats):
        for cb in cats[i + 1:]:
            if not pools[ca] or not pools[cb]:
                continue
            if not any(a.id != b.id and pair_fits(parent.box, a.box, b.box)
                       for a in pools[ca] for b in pools[cb]):
                return False
    return True


def _reachable_from(scene: Scene, navmap, start: str, reach_m: float):
    """Return a predicate: is a node's place a finite walk from place ``start`` on ``navmap``,
    and does an arm of reach ``reach_m`` get to the node from one of the place's approach poses
    (a node without a box: the walk alone)."""
    from epog_cli.scene.navigation import place_of

    def ok(node: Node) -> bool:
        try:
            if not math.isfinite(navmap.distance(start, place_of(scene, node.id))):
                return False
        except (KeyError, ValueError):
            return False
        return node.box is None or node.kind == "room" or bool(poses_in_reach(scene, navmap, node.id, reach_m))

    return ok


def task_feasibility(scene: Scene, task: Task, navmap=None, reach_m: float = ARM_REACH_M) -> Feasibility:
    """Return the :class:`Feasibility` of ``task`` in ``scene``. ``navmap`` is the scene's
    :class:`~epog_cli.scene.navigation.NavMap` (built here when omitted; pass it to reuse one);
    ``reach_m`` the arm's reach (the episode's ``executor.reach_m``)."""
    start = start_room(scene, task)
    missing = set(missing_categories(scene, task))
    if navmap is None:
        from epog_cli.scene.navigation import build_navmap

        navmap = build_navmap(scene)
    reachable = _reachable_from(scene, navmap, start, reach_m)
    children = set(task.movable())
    not_pick: list[str] = []
    unreach: list[str] = []
    no_room: list[str] = []
    for cat in task.categories():
        if cat in missing:
            continue
        nodes = scene.by_category(cat)
        if cat in children:
            nodes = [n for n in nodes if n.pickupable]
            if not nodes:
                not_pick.append(cat)
                continue
        nodes = [n for n in nodes if reachable(n)]
        if not nodes:
            unreach.append(cat)
        elif not any(has_room(scene, task, n) for n in nodes):
            no_room.append(cat)
    return Feasibility(task=task.name, start=start,
                       missing=tuple(c for c in task.categories() if c in missing),
                       not_pickupable=tuple(not_pick), unreachable=tuple(unreach), no_room=tuple(no_room))


def feasible_tasks(scene: Scene, tasks: Iterable[Task], navmap=None, reach_m: float = ARM_REACH_M) -> list[str]:
    """Return the names of ``tasks`` feasible in ``scene`` (input order); the navigation map is
    built once for all of them when ``navmap`` is omitted (``reach_m`` as in :func:`task_feasibility`)."""
    tasks = list(tasks)
    if navmap is None and tasks:
        from epog_cli.scene.navigation import build_navmap

        navmap = build_navmap(scene)
    return [t.name for t in tasks if task_feasibility(scene, t, navmap, reach_m).feasible]


def filter_tasks(scene: Scene, tasks: Sequence[Task]) -> list[str]:
    """Return the names of ``tasks`` whose released-protocol filter ``scene`` passes (input order)."""
    return [t.name for t in tasks if passes_filter(scene, t)]
