"""Full exploration, for the exploration-first baselines (paper §V: "Exp. + LLM", "Exp. + PoG").

The robot tours every room along the shortest open tour from where it stands, and in each room
opens every closed container (nearest first), so that afterwards the whole house is observed.
"""

from __future__ import annotations

import itertools
from typing import Callable, Sequence

from epog_cli.planning.interfaces import Environment
from epog_cli.planning.primitives import Action, StepResult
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


def closed_containers(knowledge: Scene, room: str) -> list[str]:
    """Return the ids of the closed openable receptacles of ``room`` that the robot knows of."""
    return [n.id for n in knowledge.receptacles(room) if n.open is False]


def explore_house(env: Environment, knowledge: Scene, start_room: str, dist: Dist) -> list[StepResult]:
    """Walk the shortest room tour, opening every closed container in each room; return the steps.

    The start room is explored first (its containers opened), then the tour. A container the
    executor refuses to open (a motion exception or an invalid action) is left closed.
    """
    steps: list[StepResult] = []
    rooms = [r.id for r in knowledge.rooms()]
    for room in [start_room, *shortest_room_tour(start_room, rooms, dist)]:
        if room != env.robot_place:
            steps.append(env.step(Action("Walk", room)))
        for c in nearest_first(env.robot_place, closed_containers(knowledge, room), dist):
            steps.append(env.step(Action("Open", c)))
    return steps
