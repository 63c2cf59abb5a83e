"""A small symbolic test world for the planning loop tests (a test double of the executor):
true scene, robot, implicit walks, scripted motion exceptions; and ``judged``, the episode
runner's verdict on an outcome. No tests here."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Callable

from epog_cli.methods.base import judge

from epog_cli.planning.belief import Belief, apply_action, location
from epog_cli.planning.primitives import Action, MotionException, Observation, SeenNode, StepResult
from epog_cli.planning.simulate import check
from epog_cli.scene.model import Box, Node, Scene
from epog_cli.scene.tasks import GoalRelation, Task, goal_satisfied

BREAKFAST = Task("breakfast", "Breakfast", (GoalRelation("Apple", "on", "Plate"), GoalRelation("Bread", "on", "Plate"),
                                            GoalRelation("Plate", "on", "DiningTable")),
                 placement=(("Apple", "Kitchen"), ("Plate", "Kitchen"), ("DiningTable", "LivingRoom")))

POINTS = {"Kitchen|1": (2, 2), "LivingRoom|2": (8, 2), "Bedroom|3": (2, 8), "Bathroom|4": (8, 8),
          "CounterTop|1": (1, 1), "CounterTop|2": (3, 1), "Fridge|1": (1, 3), "ParkingArea|Kitchen|1": (2, 3),
          "DiningTable|1": (8, 1), "Sofa|1": (9, 3), "ParkingArea|LivingRoom|2": (7, 2),
          "Bed|1": (2, 9), "Desk|1": (3, 7), "ParkingArea|Bedroom|3": (1, 7),
          "Sink|1": (8, 9), "ParkingArea|Bathroom|4": (9, 7)}


def dist(a: str, b: str) -> float:
    """Euclidean distance between two places of the test house."""
    return math.dist(POINTS[a], POINTS[b])


def house(objects: list[tuple[str, str]] = (), fridge_open: bool = False) -> Scene:
    """Return the 4-room test house with ``objects`` as (id, parent) pairs (category = id prefix)."""
    s = Scene.empty("testhouse")
    for r in ("Kitchen|1", "LivingRoom|2", "Bedroom|3", "Bathroom|4"):
        s.add(Node(id=r, category=r.split("|")[0], kind="room", level=1), None)
        s.add(Node(id=f"ParkingArea|{r}", category="ParkingArea", kind="receptacle", level=2, room=r, supports=True), r)
    recs = [("CounterTop|1", "Kitchen|1"), ("CounterTop|2", "Kitchen|1"), ("Fridge|1", "Kitchen|1"),
            ("DiningTable|1", "LivingRoom|2"), ("Sofa|1", "LivingRoom|2"), ("Bed|1", "Bedroom|3"),
            ("Desk|1", "Bedroom|3"), ("Sink|1", "Bathroom|4")]
    for rid, room in recs:
        fridge = rid.startswith("Fridge")
        s.add(Node(id=rid, category=rid.split("|")[0], kind="receptacle", level=2, room=room, supports=True,
                   container=fridge, open=fridge_open if fridge else None,
                   box=Box((*POINTS[rid], 0.5), (1, 1, 1))), room)
    for oid, parent in objects:
        pn = s.node(parent)
        s.add(Node(id=oid, category=oid.split("|")[0], kind="object", level=pn.level + 1, room=s.room_of(parent),
                   pickupable=True, supports=True), parent, "in" if pn.container else "on")
    return s


Script = Callable[["FakeWorld", Action], MotionException | None]


class FakeWorld:
    """The test double of the executor's World: preconditions from the planning simulator on the
    true scene, an implicit walk before each action, scripted motion exceptions."""

    def __init__(self, scene: Scene, start: str, script: Script | None = None) -> None:
        self.b = Belief(scene=scene.copy(), robot_place=start)
        self.script = script
        self.log: list[str] = []
        self.opened_now: tuple[str, ...] = ()

    @property
    def robot_place(self) -> str:
        return self.b.robot_place

    @property
    def holding(self) -> str | None:
        return self.b.holding

    @property
    def scene(self) -> Scene:
        return self.b.scene

    def parking_place(self, room: str) -> str:
        return f"ParkingArea|{room}"

    def goal_reached(self, task: Task) -> bool:
        return self.b.holding is None and goal_satisfied(self.b.scene, task)

    def observe(self) -> Observation:
        s = self.b.scene
        room = s.room_of(self.b.robot_place)
        seen = []
        for nid in s.subtree(room)[1:]:
            n = s.node(nid)
            hidden = any(s.node(c).open is False for c in _enclosers(s, nid))
            hidden = hidden or self.b.holding in (nid, *s.ancestors(nid))
            if not hidden:
                seen.append(SeenNode(nid, n.category, s.parent(nid), s.relation(nid), n.open, n.pickupable,
                                     n.container))
        return Observation(place=self.b.robot_place, room=room, seen=tuple(seen),
                           searched=(room, *self.opened_now), holding=self.b.holding)

    def step(self, action: Action) -> StepResult:
        self.opened_now = ()
        travel = 0.0
        b = self.b
        if action.kind != "Walk":
            node = action.target if action.kind == "Place" else action.obj
            if node in b.scene:
                there = location(b, node)
                if there != b.robot_place:
                    travel = dist(b.robot_place, there)
                    b = replace(b, robot_place=there)
        else:
            if action.obj in b.scene and action.obj != b.robot_place:
                travel = dist(b.robot_place, action.obj)
        why = check(b, action)
        if why is not None:
            self.b = b
            return StepResult(action, None, self.observe(), travel, error=why)
        exc = self.script(self, action) if self.script else None
        if exc is not None:
            self.b = b
            return StepResult(action, exc, self.observe(), travel)
        self.b = apply_action(b, action)
        self.log.append(str(action))
        if action.kind == "Open":
            self.opened_now = (action.obj,)
        return StepResult(action, None, self.observe(), travel)


def _enclosers(s: Scene, nid: str) -> list[str]:
    out, child = [], nid
    for p in s.ancestors(nid):
        if s.graph.edges[p, child]["relation"] == "in" and s.node(p).openable:
            out.append(p)
        child = p
    return out


@dataclass(frozen=True)
class Judged:
    """A method's outcome with the runner's verdict (``methods.base.judge``), as its record gets
    it: ``success`` and ``failure_reason`` are the verdict's, every other field the outcome's."""

    outcome: Any
    success: bool
    failure_reason: str | None

    def __getattr__(self, name: str) -> Any:
        return getattr(self.outcome, name)


def judged(world, task: Task, outcome) -> Judged:
    """Return ``outcome`` judged against ``world`` (anything with ``goal_reached(task)``)."""
    return Judged(outcome, *judge(outcome, world, task))
