"""Task feasibility per house (DESIGN.md §3 "Feasibility"): synthetic cases built to fail one way
each, and the real houses against a brute force (categories by scan, reachability by a BFS over
the navigation map's moves, not its distance table)."""

from __future__ import annotations

import json
import math
from collections import deque
from dataclasses import replace

import pytest

from epog_cli.executor.config import ExecutorConfig
from epog_cli.scene.catalog import load_task
from epog_cli.scene.feasibility import (
    feasible_tasks,
    filter_tasks,
    missing_categories,
    task_feasibility,
)
from epog_cli.scene.model import Box, Door, Node, Scene, Wall
from epog_cli.scene.navigation import build_navmap, place_of
from epog_cli.scene.procthor import house_to_scene
from epog_cli.scene.tasks import start_room
from epog_cli.vocabulary import TASKS


REACH_M = ExecutorConfig().reach_m


def _rect(x0, y0, x1, y1):
    return ((x0, y0), (x1, y0), (x1, y1), (x0, y1))


def breakfast_house(door: bool = True, fork: bool = True, fork_pickupable: bool = True) -> Scene:
    """Kitchen [0,4]x[0,3] (counter with Apple, Bread, Fork, Plate) | LivingRoom [4,8]x[0,3]
    (DiningTable); a door in the wall x=4 unless ``door`` is False."""
    s = Scene.empty("synthetic/breakfast")
    s.add(Node(id="room|A", category="Kitchen", kind="room", level=1, polygon=_rect(0, 0, 4, 3)))
    s.add(Node(id="room|B", category="LivingRoom", kind="room", level=1, polygon=_rect(4, 0, 8, 3)))
    s.add(Node(id="CounterTop|A|0", category="CounterTop", kind="receptacle", level=2, room="room|A",
               box=Box((0.5, 1.5, 0.45), (0.6, 2.0, 0.9)), supports=True), "room|A")
    s.add(Node(id="DiningTable|B|0", category="DiningTable", kind="receptacle", level=2, room="room|B",
               box=Box((6.0, 1.5, 0.4), (1.0, 1.0, 0.8)), supports=True), "room|B")
    small = [("Apple", True), ("Bread", True), ("Plate", True)]
    if fork:
        small.append(("Fork", fork_pickupable))
    for i, (cat, pick) in enumerate(small):
        s.add(Node(id=f"{cat}|A|{i}", category=cat, kind="object", level=3, room="room|A",
                   box=Box((0.5, 0.8 + 0.3 * i, 0.95), (0.1, 0.1, 0.1)), pickupable=pick),
              "CounterTop|A|0")
    s.walls = (Wall("wall|A|x4", "room|A", (4.0, 0.0), (4.0, 3.0)),
               Wall("wall|B|x4", "room|B", (4.0, 0.0), (4.0, 3.0)))
    if door:
        s.doors = (Door("door|A|B", "room|A", "room|B", (4.0, 1.0), (4.0, 2.0)),)
    return s


@pytest.fixture(scope="module")
def tasks():
    return {name: load_task(name) for name in TASKS}


def test_feasible_when_every_category_is_usable(tasks):
    f = task_feasibility(breakfast_house(), tasks["breakfast"])
    assert f.feasible and f.start == "room|A"
    assert f.to_dict() == {"task": "breakfast", "start": "room|A", "feasible": True, "missing": [],
                           "not_pickupable": [], "unreachable": [], "no_room": []}


def test_missing_category_is_named(tasks):
    scene = breakfast_house(fork=False)
    f = task_feasibility(scene, tasks["breakfast"])
    assert not f.feasible and f.missing == ("Fork",) and not f.unreachable
    assert missing_categories(scene, tasks["breakfast"]) == ("Fork",)
    # movie_snack lacks Sofa and RemoteControl: named in the task's first-mention order
    assert missing_categories(scene, tasks["movie_snack"]) == ("RemoteControl", "Sofa")


def test_unpickupable_goal_child_is_not_pickupable(tasks):
    f = task_feasibility(breakfast_house(fork_pickupable=False), tasks["breakfast"])
    assert f.not_pickupable == ("Fork",) and not f.missing and not f.feasible


def test_goal_parent_behind_a_wall_is_unreachable(tasks):
    f = task_feasibility(breakfast_house(door=False), tasks["breakfast"])
    assert f.unreachable == ("DiningTable",) and not f.feasible


def test_an_object_the_arm_reaches_from_no_side_is_unreachable(tasks):
    """The Fork in the middle of a 2 m Bed: walkable to, but more than a short arm's reach from
    every approach pose of the Bed; with the executor's default reach it is in reach."""
    scene = breakfast_house()
    scene.add(Node(id="Bed|A|9", category="Bed", kind="receptacle", level=2, room="room|A",
                   box=Box((2.6, 1.5, 0.3), (2.0, 2.0, 0.6)), supports=True), "room|A")
    scene.move("Fork|A|3", "Bed|A|9", "on")
    scene.replace_node(replace(scene.node("Fork|A|3"), box=Box((2.6, 1.5, 0.65), (0.1, 0.1, 0.1))))
    short = task_feasibility(scene, tasks["breakfast"], reach_m=0.8)
    assert short.unreachable == ("Fork",) and not short.feasible
    assert task_feasibility(scene, tasks["breakfast"]).feasible  # ExecutorConfig.reach_m = 1.5


def test_feasible_and_filter_task_lists(tasks):
    scene = breakfast_house()
    assert feasible_tasks(scene, tasks.values()) == ["breakfast"]
    # the filter needs a Bedroom and a Bathroom too
    assert filter_tasks(scene, list(tasks.values())) == []


# ---- real houses against a brute force ----------------------------------------------------------
def _bfs_reach(navmap, start_cell):
    seen = {start_cell}
    todo = deque([start_cell])
    while todo:
        rc = todo.popleft()
        for nb, _ in navmap.moves(rc):
            if nb not in seen:
                seen.add(nb)
                todo.append(nb)
    return seen


def _gap(point, corners) -> float:
    """Return the distance from ``point`` to the convex polygon ``corners`` (0 inside): the least
    distance to its edges, by projection."""
    px, py = point
    inside, best = True, math.inf
    for (ax, ay), (bx, by) in zip(corners, corners[1:] + corners[:1]):
        ex, ey = bx - ax, by - ay
        inside &= ex * (py - ay) - ey * (px - ax) >= -1e-9
        t = min(max(((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey), 0.0), 1.0)
        best = min(best, math.hypot(px - ax - t * ex, py - ay - t * ey))
    return 0.0 if inside else best


def _arm_reaches(scene: Scene, navmap, node, reach_m: float) -> bool:
    if node.box is None:
        return True
    cells = navmap.approach_cells(place_of(scene, node.id)) or (navmap.cell_of(place_of(scene, node.id)),)
    return any(_gap(navmap.center(rc), list(part.corners())) <= reach_m
               for rc in cells for part in node.solid_parts())


def _brute(scene: Scene, task, navmap) -> bool:
    start = start_room(scene, task)
    reach = _bfs_reach(navmap, navmap.cell_of(start))
    movable = set(task.movable())
    for cat in task.categories():
        nodes = [d["node"] for _, d in scene.graph.nodes(data=True) if d["node"].category == cat]
        if cat in movable:
            nodes = [n for n in nodes if n.pickupable]
        if not any(navmap.cell_of(place_of(scene, n.id)) in reach and _arm_reaches(scene, navmap, n, REACH_M)
                   for n in nodes):
            return False
    return True


def test_real_houses_agree_with_brute_force(shared_houses, tasks):
    agree = feasible = 0
    for path in shared_houses:
        scene = house_to_scene(json.loads(path.read_text()), f"t/{path.stem}", str(path))
        nm = build_navmap(scene)
        for task in tasks.values():
            f = task_feasibility(scene, task, nm)
            assert f.feasible == _brute(scene, task, nm), (path.name, task.name, f)
            assert set(f.missing) == {c for c in task.categories() if not scene.by_category(c)}
            agree += 1
            feasible += f.feasible
    assert agree == 14 * 5
    assert 0 < feasible < agree  # the shared houses hold some tasks, not all


def test_a_real_alarm_clock_in_the_middle_of_a_bed_is_unreachable(shared_houses, tasks):
    """house_13's only AlarmClock lies on a Bed against the walls, beyond the arm's reach from
    every approach pose (the executor says so too: ``benchmarks/real_assets.py``)."""
    path = next(p for p in shared_houses if p.stem == "house_13")
    scene = house_to_scene(json.loads(path.read_text()), "t/house_13", str(path))
    nm = build_navmap(scene)
    assert [n.id for n in scene.by_category("AlarmClock")] == ["AlarmClock|4|3"]
    assert not _arm_reaches(scene, nm, scene.node("AlarmClock|4|3"), REACH_M)
    f = task_feasibility(scene, tasks["bedroom_work"], nm)
    assert (f.missing, f.unreachable) == (("CD", "Laptop"), ("AlarmClock",))
