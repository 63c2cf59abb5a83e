"""Reach (DESIGN.md §7): where the robot's base stands to act on a node, and whether an arm of a
given reach gets to it from there. Plain geometry over the scene and its navigation map (no
pybullet), shared by the executor's checks and the feasibility of a task. ``reach_m`` is always
passed in: the executor's setting ``executor.reach_m``, whose default is :data:`ARM_REACH_M`.
"""

from __future__ import annotations

import math
import weakref
from typing import Sequence

from epog_cli.scene.model import Part, Scene
from epog_cli.scene.navigation import place_of

XY = tuple[float, float]

#: The arm's reach in metres, horizontal, from the base's approach point to a target: the default of
#: ``ExecutorConfig.reach_m`` (the schema reads it from here, so the number is written once).
ARM_REACH_M = 1.5
# {NavMap: {(place, target, parts, reach): poses}}: a node's approach poses depend on nothing but
# the map, its place, its footprint and the reach, and the checks ask for them at every action
_REACH: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def dist_xy(a: Sequence[float], b: Sequence[float]) -> float:
    """Return the horizontal distance between two points."""
    return math.hypot(a[0] - b[0], a[1] - b[1])


def approach_point(nav, place: str, target: XY) -> XY:
    """Return where the base stands to act on ``target`` at ``place``: the centre of the place's
    approach cell (``nav.approach_cells``) nearest to the target (ties: first cell in order).

    The robot walks to the place's standing cell (``nav.point``) and side-steps along the
    furniture to this cell; the side-step is not counted as travel (it stays within reach of
    the standing cell's neighbourhood and is the same for every method).
    """
    best, best_d = None, math.inf
    for rc in nav.approach_cells(place):
        c = nav.center(rc)
        d = dist_xy(c, target)
        if d < best_d - 1e-12:
            best, best_d = c, d
    return best if best is not None else nav.point(place)


def approach_poses(nav, place: str, target: XY) -> list[XY]:
    """Return the centres of every approach cell of ``place``, nearest to ``target`` first (ties:
    cell order); the first is :func:`approach_point`. A mobile manipulator tries them in turn."""
    cells = sorted(nav.approach_cells(place), key=lambda rc: (round(dist_xy(nav.center(rc), target), 9), rc))
    return [nav.center(rc) for rc in cells] or [nav.point(place)]


def footprint_gap(parts: Sequence[Part], p: XY) -> float:
    """Return the horizontal distance from ``p`` to the nearest point of the union of ``parts``'
    footprints (0 on them)."""
    return min((dist_xy(p, q.nearest_xy(p)) for q in parts), default=math.inf)


def poses_in_reach(scene: Scene, nav, node: str, reach_m: float) -> list[XY]:
    """Return the approach poses (base positions, :func:`approach_poses`) of ``node``'s place
    from which an arm of reach ``reach_m`` gets to its footprint (furniture of several parts: the
    nearest part), nearest to it first; empty when the node is out of reach from every side.
    Computed once per navigation map, place, footprint and reach, and remembered by the scene
    until it changes (a new list each call)."""
    n = scene.node(node)
    if n.box is None:
        raise ValueError(f"node {node!r} has no box, so no reach can be judged")
    return list(scene.memo(("poses_in_reach", nav, node, reach_m), lambda: _poses_in_reach(scene, nav, n, reach_m)))


def _poses_in_reach(scene: Scene, nav, n, reach_m: float) -> tuple[XY, ...]:
    """Return :func:`poses_in_reach` of node ``n`` (a tuple), from the map's memo when known."""
    node = n.id
    parts = n.solid_parts()
    place, target = place_of(scene, node), n.box.center[:2]
    key = (place, target, parts, reach_m)
    try:
        memo = _REACH.setdefault(nav, {})
    except TypeError:  # a map that cannot be weakly referenced: no memo
        memo = {}
    if key not in memo:
        memo[key] = tuple(ap for ap in approach_poses(nav, place, target) if footprint_gap(parts, ap) <= reach_m)
    return memo[key]
