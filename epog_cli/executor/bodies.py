"""PyBullet bodies for the scene's boxes: floor, solid boxes, furniture of several oriented parts,
open-top containers, lids, robot.

Static bodies (no mass: floor, furniture, lids, robot) are PyBullet rigid bodies in maximal
coordinates, objects multibodies: a static multibody costs ~3x more per simulated step, and the
lift simulations' outcomes are the same bit for bit (benchmarks/trace_physics.py).

Every body gets a collision group so that ray tests can see only movable objects:
``OBJECT`` (pickupable things), ``RECEPTACLE`` (furniture), ``ROBOT``, ``FLOOR``, ``LID``,
``HELD`` (the subtree in the hand) and ``HIDDEN`` (bodies a test ignores for a moment).
"""

from __future__ import annotations

import math

import pybullet as p

from epog_cli.executor.geometry import half_extents, wall_of

OBJECT, RECEPTACLE, ROBOT, FLOOR, LID, HELD, HIDDEN = 1, 2, 4, 8, 16, 32, 64
ALL = 127
Q_IDENTITY = (0.0, 0.0, 0.0, 1.0)
Q_YAW90 = (0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4))


# DIRECT clients of closed worlds, each with the bodies its world left in it ({spec: body id}), for
# the next world: it takes the bodies it would make anyway (``World`` matches them by spec) instead of
# making them again, which is most of a world's cost (~0.14 ms per ``createMultiBody``, whatever the shape)
_KEPT: list[tuple[int, dict]] = []
_KEEP_IDLE = 1


def connect(gui: bool) -> tuple[int, dict]:
    """Return (a physics client id with gravity set, {spec: body id} of the bodies a closed world
    left in it — the caller reuses or removes every one of them). DIRECT: a client :func:`release`
    kept when there is one (a fresh DIRECT client costs ~10 ms to open and close); else a new
    client with an empty world (GUI always)."""
    if _KEPT and not gui:
        cid, stock = _KEPT.pop()
    else:
        cid, stock = p.connect(p.GUI if gui else p.DIRECT), {}
    p.setGravity(0, 0, -9.81, physicsClientId=cid)
    return cid, stock


def release(cid: int, gui: bool, stock: dict | None = None) -> None:
    """Give back a client :func:`connect` returned, with ``stock`` ({spec: body id}: every body
    left in it) for the next world; without a stock its world is emptied (resetSimulation). A
    DIRECT client is kept for the next :func:`connect`, or disconnected when one is kept already."""
    if not gui and len(_KEPT) < _KEEP_IDLE and p.isConnected(physicsClientId=cid):
        if stock is None:
            p.resetSimulation(physicsClientId=cid)
        _KEPT.append((cid, dict(stock or {})))
        return
    p.disconnect(physicsClientId=cid)


def empty(cid: int) -> None:
    """Remove every body of the client's world (resetSimulation: a new, empty dynamics world)."""
    p.resetSimulation(physicsClientId=cid)
    p.setGravity(0, 0, -9.81, physicsClientId=cid)


def remove(cid: int, bodies) -> None:
    """Remove the given bodies from the client's world."""
    for b in bodies:
        p.removeBody(b, physicsClientId=cid)


def body_count(cid: int) -> int:
    """Return how many bodies the client's world holds."""
    return p.getNumBodies(physicsClientId=cid)


def close_idle() -> None:
    """Disconnect the clients :func:`release` kept (each holds ~28 MiB of PyBullet's buffers)."""
    while _KEPT:
        cid, _ = _KEPT.pop()
        if p.isConnected(physicsClientId=cid):
            p.disconnect(physicsClientId=cid)


def renew(cid: int, body: int, center, group: int, dynamic: bool) -> None:
    """Make a kept body as :func:`solid_box` and its kin leave a new one: at ``center`` unturned
    (only when it is elsewhere: a body never moved stays untouched), at rest, awake with its sleep
    timer at 0; a dynamic body is put in collision ``group`` again, which also makes its broadphase
    proxy anew (PyBullet's ``refreshBroadphaseProxy``): the contact manifolds it had, with their
    warm-starting impulses, are dropped, so no contact carries over into the next world's physics."""
    if dynamic or p.getBasePositionAndOrientation(body, physicsClientId=cid) != (tuple(center), Q_IDENTITY):
        set_pose(cid, body, center)
    if dynamic:
        _group(cid, body, group)
    p.changeDynamics(body, -1, activationState=p.ACTIVATION_STATE_WAKE_UP, physicsClientId=cid)


def _group(cid: int, body: int, group: int) -> None:
    p.setCollisionFilterGroupMask(body, -1, group, ALL, physicsClientId=cid)


FLOOR_VISUAL_HALF = (500.0, 500.0, 0.0005)  # m: what the renderer draws of the ground (its top at z = 0)


def floor(cid: int) -> int:
    """Return the id of a static ground plane at z = 0.

    Its collision shape is an infinite plane; what the renderer draws of it is a thin 1 km square
    slab whose top is the plane, given explicitly: without it PyBullet would make the plane's
    default checker-textured visual, which costs more than all the house's other bodies together.
    """
    shape = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
    look = p.createVisualShape(p.GEOM_BOX, halfExtents=FLOOR_VISUAL_HALF,
                               visualFramePosition=(0, 0, -FLOOR_VISUAL_HALF[2]), physicsClientId=cid)
    body = p.createMultiBody(0, shape, look, basePosition=(0, 0, 0), useMaximalCoordinates=True, physicsClientId=cid)
    _group(cid, body, FLOOR)
    return body


def solid_box(cid: int, center, size, mass: float, group: int) -> int:
    """Return the id of a solid box body of full ``size`` centred at ``center``."""
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half_extents(size), physicsClientId=cid)
    body = p.createMultiBody(mass, shape, basePosition=center, useMaximalCoordinates=not mass, physicsClientId=cid)
    _group(cid, body, group)
    return body


def yaw_quat(deg: float) -> tuple[float, float, float, float]:
    """Return the quaternion of a turn by ``deg`` degrees counter-clockwise about z."""
    h = math.radians(deg) / 2
    return (0.0, 0.0, math.sin(h), math.cos(h))


def parts_body(cid: int, center, parts, group: int) -> int:
    """Return the id of a static body made of oriented boxes (``Part`` values: an L-shaped
    counter's arms, a turned chair), its base at ``center`` unturned."""
    shape = p.createCollisionShapeArray(
        [p.GEOM_BOX] * len(parts), halfExtents=[half_extents(q.size) for q in parts],
        collisionFramePositions=[[q.center[i] - center[i] for i in range(3)] for q in parts],
        collisionFrameOrientations=[list(yaw_quat(q.yaw)) for q in parts], physicsClientId=cid)
    body = p.createMultiBody(0.0, shape, basePosition=center, useMaximalCoordinates=True, physicsClientId=cid)
    _group(cid, body, group)
    return body


def open_box(cid: int, center, size, wall: float, mass: float, group: int) -> int:
    """Return the id of an open-top container body: a bottom plate and four side walls of
    thickness ``wall`` (at most a fifth of each extent), centred at ``center``."""
    hx, hy, hz = half_extents(size)
    t = wall_of(size, wall)
    parts = [  # (half extents, offset)
        ((hx, hy, t / 2), (0, 0, -hz + t / 2)),
        ((t / 2, hy, hz), (-hx + t / 2, 0, 0)), ((t / 2, hy, hz), (hx - t / 2, 0, 0)),
        ((hx, t / 2, hz), (0, -hy + t / 2, 0)), ((hx, t / 2, hz), (0, hy - t / 2, 0)),
    ]
    shape = p.createCollisionShapeArray(
        [p.GEOM_BOX] * len(parts), halfExtents=[list(h) for h, _ in parts],
        collisionFramePositions=[list(o) for _, o in parts], physicsClientId=cid)
    body = p.createMultiBody(mass, shape, basePosition=center, useMaximalCoordinates=not mass, physicsClientId=cid)
    _group(cid, body, group)
    return body


def wall_thickness(size, wall: float) -> float:
    """Return the wall thickness :func:`open_box` uses for a box of ``size`` (``geometry.wall_of``)."""
    return wall_of(size, wall)


def lid(cid: int, center, size, wall: float) -> int:
    """Return the id of a static lid closing the top of the container box (``center``, ``size``)."""
    t = wall_thickness(size, wall)
    hx, hy, _ = half_extents(size)
    return solid_box(cid, lid_center(center, size, wall), (2 * hx, 2 * hy, t), 0.0, LID)


def lid_center(center, size, wall: float) -> tuple[float, float, float]:
    """Return where :func:`lid` puts the lid of the container box (``center``, ``size``)."""
    t = wall_thickness(size, wall)
    hz = half_extents(size)[2]
    return (center[0], center[1], center[2] + hz - t / 2)


def robot(cid: int, xy, radius: float, height: float) -> int:
    """Return the id of the robot's mobile base: a static cylinder standing at ``xy``."""
    shape = p.createCollisionShape(p.GEOM_CYLINDER, radius=radius, height=height, physicsClientId=cid)
    body = p.createMultiBody(0, shape, basePosition=(xy[0], xy[1], height / 2), useMaximalCoordinates=True,
                             physicsClientId=cid)
    _group(cid, body, ROBOT)
    return body


def set_pose(cid: int, body: int, center, quat=Q_IDENTITY) -> None:
    """Move ``body`` to ``center`` with orientation ``quat`` and zero velocity."""
    p.resetBasePositionAndOrientation(body, center, quat, physicsClientId=cid)
    p.resetBaseVelocity(body, (0, 0, 0), (0, 0, 0), physicsClientId=cid)


def set_group(cid: int, body: int, group: int) -> None:
    """Put ``body`` in collision ``group`` (it still collides with everything)."""
    _group(cid, body, group)


def pose(cid: int, body: int) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """Return the body's (position, orientation quaternion)."""
    return p.getBasePositionAndOrientation(body, physicsClientId=cid)


def all_poses(cid: int) -> dict[int, tuple]:
    """Return {body: (position, orientation)} for every body of client ``cid``, in body order."""
    uids = [p.getBodyUniqueId(i, physicsClientId=cid) for i in range(p.getNumBodies(physicsClientId=cid))]
    return {b: pose(cid, b) for b in uids}


def tilt_deg(quat) -> float:
    """Return the angle in degrees between the body's up axis and the world's."""
    m = p.getMatrixFromQuaternion(quat)
    return math.degrees(math.acos(max(-1.0, min(1.0, m[8]))))


def ignore_initial_overlaps(cid: int, supports: dict[int, set[int]], tol: float = 0.004) -> set[tuple[int, int]]:
    """Turn off contact between each dynamic body of ``supports`` and every body it interpenetrates by
    more than ``tol`` as built, but those it rests in or on (``supports[body]``); return
    the pairs turned off. Boxes are coarser than the things they stand for: a chair tucked under a table
    has a box whose back rises through the table's edge, and what stands there does not touch the real
    chair; two things a house puts side by side may overlap by their boxes. Left on, PyBullet would push
    them apart the first time the world is stepped (DESIGN.md §7 "At rest"). The pair is turned on again
    when either body is lifted (:func:`restore_pairs`)."""
    p.performCollisionDetection(physicsClientId=cid)
    out: set[tuple[int, int]] = set()
    for b, ok in supports.items():  # all contacts first: changing a pair's filter drops the others' manifolds
        for c in p.getContactPoints(bodyA=b, physicsClientId=cid) or ():
            other = c[2] if c[1] == b else c[1]
            if c[8] < -tol and other not in ok and other != b:
                out.add((min(b, other), max(b, other)))
    ignore_pairs(cid, sorted(out))
    return out


def ignore_pairs(cid: int, pairs) -> None:
    """Turn contact off between the bodies of each pair (again: after a trial turned some on)."""
    for a, b in pairs:
        p.setCollisionFilterPair(a, b, -1, -1, 0, physicsClientId=cid)


def ignore_pair(cid: int, a: int, b: int) -> None:
    """Turn off contact between bodies ``a`` and ``b`` for good (a box and its own lid)."""
    p.setCollisionFilterPair(a, b, -1, -1, 0, physicsClientId=cid)


def restore_pairs(cid: int, pairs) -> None:
    """Turn contact on again between the bodies of each pair (:func:`ignore_initial_overlaps`)."""
    for a, b in pairs:
        p.setCollisionFilterPair(a, b, -1, -1, 1, physicsClientId=cid)
