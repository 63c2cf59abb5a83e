"""Full exploration, for the exploration-first baselines (paper §V: "Exp. + LLM", "Exp. + PoG").

The robot tours every room along the shortest open tour from where it stands, and in each room
opens every closed container it sees (nearest first): the closed receptacles (Fridge, Cabinet...)
and the closed object-level containers (a Box on a counter), again and again until none is left,
so a Box revealed inside another Box (any depth) is opened too. Afterwards the whole house is
observed. Exp. + PoG's ``method.tour=until_found`` (docs/protocol-variants.md) is the authors'
release's tour instead: it stops after the first room at which every task category is known, and
closes each container it opened before it walks on.
"""

from __future__ import annotations

import itertools
from typing import Callable, Sequence

from epog_cli.planning.interfaces import Environment
from epog_cli.planning.primitives import Action, Observation, SeenNode, StepResult
from epog_cli.scene.model import Scene

Dist = Callable[[str, str], float]


def shortest_room_tour(start: str, rooms: Sequence[str], dist: Dist) -> list[str]:
    """Return the order of ``rooms`` (minus ``start``) that minimises the walk from ``start``.

    Exact over all permutations up to 8 rooms, nearest-neighbour beyond; ties keep id order.
    """
    rest = sorted(r for r in rooms if r != start)
    if len(rest) > 8:
        return nearest_first(start, rest, dist)

    def length(order: tuple[str, ...]) -> float:
        return sum(dist(a, b) for a, b in zip((start,) + order, order))

    return list(min(itertools.permutations(rest), key=length)) if rest else []


def nearest_first(start: str, places: Sequence[str], dist: Dist) -> list[str]:
    """Return ``places`` ordered greedily by distance from the previous one, starting at ``start``."""
    rest, out, here = sorted(places), [], start
    while rest:
        nxt = min(rest, key=lambda p: (dist(here, p), p))
        out.append(nxt)
        rest.remove(nxt)
        here = nxt
    return out


def _opens_to_search(s: SeenNode, knowledge: Scene) -> bool:
    """Return whether seen node ``s`` is closed and worth opening: a receptacle that opens, or an
    object-level container (a closed Laptop hides nothing)."""
    if s.open is not False:
        return False
    if s.id in knowledge and knowledge.node(s.id).kind == "receptacle":
        return True
    return bool(s.container)


def seen_place(obs: Observation, node: str, knowledge: Scene) -> str:
    """Return the place (receptacle or room) where seen node ``node`` is acted on: its first
    ancestor, along the observed parents, that the robot knows as a receptacle or room."""
    parents = {s.id: s.parent for s in obs.seen}
    cur, hops = node, 0
    while cur in parents and hops < 64:
        if cur in knowledge and knowledge.node(cur).kind in ("receptacle", "room"):
            return cur
        cur, hops = parents[cur], hops + 1
    return cur if cur in knowledge else obs.room


def open_room(env: Environment, knowledge: Scene, dist: Dist, obs: Observation,
              close: bool = False) -> list[StepResult]:
    """Open every closed container seen in the robot's room, nearest first, including those that
    opening others reveals; return the steps. A container the executor refuses to open (a motion
    exception or an invalid action) is left closed and not tried again. With ``close``, the
    containers opened at a place are closed again (the last opened first: a Box before the
    Cabinet it sits in) before the robot walks on, and at the end: no walk is added."""
    steps: list[StepResult] = []
    tried: set[str] = set()
    opened: list[str] = []  # with close: opened at the robot's place and not closed yet
    while True:
        todo = [s.id for s in obs.seen if s.id not in tried and _opens_to_search(s, knowledge)]
        if not todo:
            return steps + close_all(env, opened)
        here = env.robot_place
        nxt = min(todo, key=lambda c: (_d(dist, here, seen_place(obs, c, knowledge)), c))
        if opened and seen_place(obs, nxt, knowledge) != here:
            steps += close_all(env, opened)
            opened = []
        tried.add(nxt)
        res = env.step(Action("Open", nxt))
        steps.append(res)
        obs = res.observation
        if close and res.ok:
            opened.append(nxt)


def close_all(env: Environment, opened: Sequence[str]) -> list[StepResult]:
    """Close the containers ``opened``, the last opened first; return the steps (one the executor
    refuses leaves that container open)."""
    return [env.step(Action("Close", c)) for c in reversed(opened)]


def _d(dist: Dist, a: str, b: str) -> float:
    return 0.0 if a == b else float(dist(a, b))


def explore_house(env: Environment, knowledge: Scene, start_room: str, dist: Dist, *,
                  close: bool = False, done: Callable[[list[StepResult]], bool] | None = None) -> list[StepResult]:
    """Walk the shortest room tour, opening every closed container seen in each room (object-level
    ones and those inside them too); return the steps.

    The start room is explored first (its containers opened), then the tour. ``close``: close
    what was opened before walking on (:func:`open_room`); ``done(steps so far)``, asked after
    each room, ends the tour when it says so (the release's EFS: every task category known).
    """
    steps: list[StepResult] = []
    rooms = [r.id for r in knowledge.rooms()]
    for room in [start_room, *shortest_room_tour(start_room, rooms, dist)]:
        if room != env.robot_place:
            steps.append(env.step(Action("Walk", room)))
            obs = steps[-1].observation
        else:
            obs = env.observe()
        steps += open_room(env, knowledge, dist, obs, close)
        if done is not None and done(steps):
            break
    return steps
