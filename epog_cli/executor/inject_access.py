"""Inaccessibility injection (DESIGN.md §7): a real container the plan does not expect to be closed.

A goal child ``t`` standing on a receptacle is put inside an open ProcTHOR ``Box`` asset at its real
size, set down on the same receptacle around it (``t`` keeps its x, y and stands on the box floor).
The box is *closed after the robot last saw it open*: the robot sees ``t`` in the open box when it
enters the room and plans ``Pick(t, box)`` without an Open; when it then comes to the box to act
on its inside, the box is shut (the executor's :meth:`~epog_cli.executor.world.World.step` closes it
before the motion checks: its lid body is put back), so the Pick raises ``inaccessible`` naming the
box, from the world's state. The box closes once; opening it again (a repair) keeps it open.

:func:`access_candidates` yields such obstacles (``Obstacle.purpose == "inaccessible"``,
``Obstacle.moves`` holding ``t``'s new box); :func:`works` verifies one in a probe world; the
seeded choice among them lives with the other types in :mod:`epog_cli.executor.inject`.
"""

from __future__ import annotations

from typing import Iterator

import numpy as np

from epog_cli.executor.geometry import top_face, wall_of
from epog_cli.executor.obstacle import Obstacle, dims as _dims
from epog_cli.planning.primitives import Action
from epog_cli.scene.assets import assets_of_type
from epog_cli.scene.model import Box, Node, Scene

BOX_TYPE = "Box"
CLEARANCE = 0.01  # m between the child and the box walls / lid


def box_assets(task) -> list:
    """Return the Box assets (pickupable, never a task category), sorted by asset id."""
    if BOX_TYPE in set(task.categories()):
        return []
    return sorted((a for a in assets_of_type(BOX_TYPE) if a.pickupable), key=lambda a: a.asset_id)


def inner_floor(box: Box, wall: float) -> float:
    """Return the height of a box body's inner floor (its bottom plate, as bodies.open_box builds it)."""
    return box.bottom + wall_of(box.size, wall)


def _targets(scene: Scene, task) -> list[str]:
    out = []
    for cat in task.movable():
        for n in scene.by_category(cat):
            rec = scene.parent(n.id)
            if (n.pickupable and n.box is not None and not scene.children(n.id) and rec is not None
                    and scene.node(rec).kind == "receptacle" and scene.enclosing_container(n.id) is None
                    and scene.relation(n.id) == "on"):
                out.append(n.id)
    return out


def access_candidates(scene: Scene, task, assets, nid: str, wall: float, free) -> Iterator:
    """Yield inaccessibility obstacles (see the module doc) around goal children of ``task``, per
    child the assets in order, each in its first orientation that fits; ``free(centres, sizes,
    allowed)`` says, per box (arrays of shape (N, 3)), whether it overlaps nothing outside ``allowed``."""
    dims = [np.array([_dims(a, yaw90) for a in assets], dtype=float).reshape(-1, 3) for yaw90 in (False, True)]
    for t in _targets(scene, task):
        tn = scene.node(t)
        rec = scene.parent(t)
        rb = scene.node(rec).box
        if rb is None:
            continue
        face = top_face(rb, 0.0)
        ok = np.stack([fits_on(d, tn.box, rb, face, wall) for d in dims], axis=1)  # (assets, orientation)
        ks, yaws = np.nonzero(ok)  # row-major: per asset, the unturned orientation first
        if not len(ks):
            continue
        sizes = np.where(yaws[:, None] == 1, dims[1][ks], dims[0][ks])
        centres = np.empty_like(sizes)
        centres[:, 0], centres[:, 1] = tn.box.center[0], tn.box.center[1]
        centres[:, 2] = rb.top + sizes[:, 2] / 2 + 0.001
        ok[ks, yaws] = free(centres, sizes, {rec, t, *scene.ancestors(rec)})
        for k in np.flatnonzero(ok.any(axis=1)).tolist():
            yaw90 = not ok[k, 0]
            dx, dy, dz = _dims(assets[k], yaw90)
            box = Box((tn.box.center[0], tn.box.center[1], rb.top + dz / 2 + 0.001), (dx, dy, dz))
            node = Node(id=nid, category=BOX_TYPE, kind="object", level=scene.node(rec).level + 1,
                        room=scene.room_of(rec), box=box, pickupable=True, container=True, open=True,
                        asset_id=assets[k].asset_id)
            inside = Box((tn.box.center[0], tn.box.center[1], inner_floor(box, wall) + tn.box.size[2] / 2 + 0.001),
                         tn.box.size, tn.box.yaw)
            yield Obstacle(node, rec, "on", "inaccessible", str(Action("Pick", t, nid)), moves=((t, inside),))


def fits_on(dims: np.ndarray, t: Box, rb: Box, face, wall: float) -> np.ndarray:
    """Return, per box extents of ``dims`` (A, 3), whether an open box of them holds ``t`` (walls
    ``wall`` thick at most, ``CLEARANCE`` around it) and, centred under ``t`` on ``rb``'s top,
    stands with every corner in ``face`` (``_fits`` and ``in_face`` for many assets at once)."""
    dx, dy, dz = dims[:, 0], dims[:, 1], dims[:, 2]
    w = np.minimum(np.minimum(np.minimum(wall, dx / 10), dy / 10), dz / 10)
    ok = ((dx - 2 * w >= t.size[0] + 2 * CLEARANCE) & (dy - 2 * w >= t.size[1] + 2 * CLEARANCE)
          & (dz - 2 * w >= t.size[2] + CLEARANCE))
    cx, cy = t.center[0], t.center[1]
    for sx in (-1, 1):
        x = cx + sx * dx / 2
        ok &= (face[0] <= x) & (x <= face[2])
    for sy in (-1, 1):
        y = cy + sy * dy / 2
        ok &= (face[1] <= y) & (y <= face[3])
    return ok


def works(world, ob) -> bool:
    """Return whether ``ob`` (already in ``world``) does what it is for: its child is in the open
    box, picking it is valid, and with the box shut the Pick raises ``inaccessible`` naming the box
    (the box is opened again afterwards)."""
    from epog_cli.executor import checks
    from epog_cli.planning.primitives import parse_action

    a = parse_action(ob.action)
    box = ob.node.id
    if box not in world.scene or world.scene.parent(a.obj) != box or world.scene.node(box).open is not True:
        return False
    if checks.invalid(world, a):
        return False
    if checks.motion(world, a)[0] is not None:  # open, it must be fine: only the closing may stop it
        return False
    world.shut(box)
    try:
        exc = checks.motion(world, a)[0]
    finally:
        world.reopen(box)
    return exc is not None and exc.type == "inaccessible" and exc.objects[:1] == (box,)


__all__ = ["access_candidates", "works", "box_assets", "inner_floor", "BOX_TYPE"]
