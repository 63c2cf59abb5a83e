"""Instability injection (DESIGN.md §7): a *bridge* over a goal child that rests, and falls only when the
child is lifted.

A thing resting on the goal child alone either has its centre of mass over the child's top (then lifting
the child carries it: the executor counts it securely held) or not (then it falls at once, with no
action). So the obstacle rests on two supports: a *plank* (a real pickupable asset lying flat) spans a
gap of :data:`GAP` between the goal child's far side (away from the robot) and a *prop* (another real
asset standing on the same surface, whose top is within :data:`HEIGHT_TOL` of the child's top). The
plank's centre of mass is over the gap: held by both, it rests; when the child rises, the plank loses
that support and tips into the gap — the lift test sees it fall, and ``Pick(child)`` raises
``unstable`` naming the plank. Moving the plank away first repairs it; the prop is harmless.

The plank is the obstacle's node (a child of the goal child in the graph: ``on`` it), the prop its
companion (``on`` the receptacle, ``Obstacle.companion_parent``). Candidates are listed per goal child,
per side away from the robot (the axis most away first), props by how well their height matches, then
planks by length; each is built only when the search tries it. Whether it really rests and really falls
is the probe world's to say (``inject._works``: the rest test and the lift test in the executor's own
PyBullet).
"""

from __future__ import annotations

import functools
from typing import Callable

from epog_cli.executor.geometry import SHELF_GAP, in_face, top_face
from epog_cli.executor.inject_screen import Occupied
from epog_cli.executor.obstacle import Obstacle, goal_children, obstacle_node
from epog_cli.planning.primitives import Action
from epog_cli.scene.assets import Asset
from epog_cli.scene.model import Box, Node, Scene
from epog_cli.scene.navigation import place_of
from epog_cli.scene.reach import approach_point

GAP = 0.02  # m between the goal child's far side and the prop: the plank's centre of mass is over it
OVERLAP = 0.025  # m the plank rests on each support, at least
HEIGHT_TOL = 0.003  # m the prop's top may differ from the child's (the plank then tilts by a degree or two)
MAX_PLANK = 0.45  # m: a longer plank would reach over the next thing on the surface
PROPS_PER_SIDE = 3  # the props whose height fits best, per goal child and side
PLANKS_PER_PROP = 3  # the shortest planks that fit, per prop
INSET = 0.01  # m: the prop stands this far inside the receptacle's top face


def candidates(scene: Scene, nav, task, assets: list[Asset], nid: str) -> list[Callable[[], Obstacle]]:
    """Return the bridge candidates over the task's goal children, in the order of the module doc,
    each as a function of no argument that builds the obstacle (its plank named ``nid``)."""
    occupied = Occupied(scene)
    out: list[Callable[[], Obstacle]] = []
    for t in goal_children(scene, task):
        tn = scene.node(t)
        r = scene.parent(t)
        rn = scene.node(r)
        if scene.children(t) or rn.kind != "receptacle" or rn.box is None or rn.container \
                or abs(tn.box.bottom - rn.box.top) > SHELF_GAP:
            continue  # a bridge needs the child on a top surface the prop can stand on too
        ax, ay = approach_point(nav, place_of(scene, t), tn.box.center[:2])
        ux, uy = tn.box.center[0] - ax, tn.box.center[1] - ay
        sides = [(0, 1.0 if ux >= 0 else -1.0), (1, 1.0 if uy >= 0 else -1.0)]
        if abs(uy) > abs(ux):
            sides.reverse()
        for axis, sign in sides:
            for prop in _props(tn.box, rn, axis, sign, assets, occupied, {r, *scene.ancestors(r)}):
                for plank in _planks(tn.box, prop[1], axis, sign, assets, occupied, {t, r, *scene.ancestors(r)}):
                    out.append(functools.partial(_bridge, scene, tn, rn, nid, prop, plank))
    return out


def _props(tb: Box, rn: Node, axis: int, sign: float, assets, occupied: Occupied, allowed) -> list[tuple]:
    """Return up to :data:`PROPS_PER_SIDE` (asset, box) props beside ``tb`` on side (``axis``,
    ``sign``), standing on ``rn``'s top, free, best height match first."""
    th = tb.size[2]
    far = tb.center[axis] + sign * tb.size[axis] / 2
    found = []
    for a in assets:
        for up in range(3):  # any face down: a box on its side is still at rest
            h = a.size_xyz[(1, 0, 2)[up]]
            if abs(h - th) > HEIGHT_TOL:
                continue
            rest = [a.size_xyz[i] for i in range(3) if i != (1, 0, 2)[up]]
            for along, across in ((rest[0], rest[1]), (rest[1], rest[0])):
                if min(along, across) < 0.02 or h > 4 * min(along, across):
                    continue
                c = [tb.center[0], tb.center[1], tb.bottom + h / 2]
                c[axis] = far + sign * (GAP + along / 2)
                size = [0.0, 0.0, h]
                size[axis], size[1 - axis] = along, across
                box = Box(tuple(c), tuple(size))
                if _on_top(rn, box) and occupied.free(box, allowed):
                    found.append((round(abs(h - th), 6), a.asset_id, up, round(along, 6), a, box))
    found.sort(key=lambda f: f[:4])
    return [(f[4], f[5]) for f in found[:PROPS_PER_SIDE]]


def _planks(tb: Box, pb: Box, axis: int, sign: float, assets, occupied: Occupied, allowed) -> list[tuple]:
    """Return up to :data:`PLANKS_PER_PROP` (asset, box) planks lying flat across the gap between ``tb``
    and prop ``pb``, centred over the gap, resting on both, free; shortest first."""
    far = tb.center[axis] + sign * tb.size[axis] / 2
    top = max(tb.top, pb.top)
    found = []
    for a in assets:
        thin, mid, long_ = sorted(a.size_xyz)
        reach = long_ / 2 - GAP / 2  # how far the plank lies on each support
        if not (GAP + 2 * OVERLAP <= long_ <= MAX_PLANK) or reach > tb.size[axis] - 0.005 or reach > pb.size[axis]:
            continue
        c = [tb.center[0], tb.center[1], top + thin / 2 + 0.001]
        c[axis] = far + sign * GAP / 2
        size = [0.0, 0.0, thin]
        size[axis], size[1 - axis] = long_, mid
        box = Box(tuple(c), tuple(size))
        if occupied.free(box, allowed):
            found.append((round(long_, 6), a.asset_id, a, box))
    found.sort(key=lambda f: f[:2])
    return [(f[2], f[3]) for f in found[:PLANKS_PER_PROP]]


def _on_top(rn: Node, box: Box) -> bool:
    """Return whether ``box``'s footprint lies on ``rn``'s top face (on one part of an L/U counter),
    :data:`INSET` inside its edges."""
    x0, y0, x1, y1 = box.footprint()
    corners = ((x0, y0), (x0, y1), (x1, y0), (x1, y1))
    if rn.parts:
        for q in rn.parts:
            hx, hy = q.size[0] / 2 - INSET, q.size[1] / 2 - INSET
            if all(abs(u) <= hx and abs(v) <= hy for u, v in (q.local(c) for c in corners)):
                return True
        return False
    face = top_face(rn.box, INSET)
    return all(in_face(c, face) for c in corners)


def _bridge(scene: Scene, tn: Node, rn: Node, nid: str, prop: tuple, plank: tuple) -> Obstacle:
    """Return the bridge obstacle of ``plank`` (asset, box) over ``tn`` and ``prop`` (asset, box) on ``rn``."""
    room = scene.room_of(tn.id)
    pa, pbox = plank
    qa, qbox = prop
    node = obstacle_node(pa, nid, tn, scene, pbox, room)
    stand = obstacle_node(qa, f"{nid}|1", rn, scene, qbox, room)
    return Obstacle(node, tn.id, "on", "unstable", str(Action("Pick", tn.id, rn.id)), companions=(stand,),
                    companion_parent=rn.id)


__all__ = ["candidates", "GAP", "HEIGHT_TOL"]
