"""The ``unstable`` check: a simulated lift (paper Fig. 4; :mod:`~epog_cli.executor.checks` has the
order of the checks).

Which resting things are *securely held*: lifting x carries x and, recursively,
every graph child that is ``in`` its parent or whose centre of mass (box centre) lies inside
its parent's top face shrunk by ``secure_margin_m``. Not securely held: the other children
(with their subtrees) and any object outside x's subtree whose underside touches (within 1 cm)
the top of a carried body over an overlapping area. If there are such things, the lift is
simulated: note the poses of the bodies that will move; freeze every other dynamic body; raise the carried bodies kinematically
by ``lift_height_m`` over ``lift_steps`` steps, then hold for ``settle_steps`` (240 Hz, gravity
on); a not-held thing that moved more than ``fall_threshold_m`` relative to x or tilted more
than ``fall_tilt_deg`` has fallen; put the moved bodies back, at rest. Anything fallen → unstable, naming the
top-most not-held thing whose subtree moved most. So a fruit well inside a plate is carried
with it, and a book overhanging the edge of the object under it drops and makes the Pick fail;
a thing near the rim but still supported is simulated and stays (no exception).
"""

from __future__ import annotations

import math

import pybullet as p

from epog_cli.executor import bodies as B
from epog_cli.executor.geometry import face_overlap, in_face, top_face
from epog_cli.executor.worldview import WorldView
from epog_cli.planning.primitives import Action, MotionException

RESTING_TOL = 0.01  # m: an underside this close to a top face rests on it


def held_split(scene, x: str, margin: float) -> tuple[list[str], list[str]]:
    """Return (carried, loose): the nodes lifting ``x`` carries securely (x first) and the roots
    of x's sub-subtrees that are not securely held (see the module doc)."""
    carried, loose, stack = [x], [], [x]
    while stack:
        par = stack.pop()
        pb = scene.node(par).box
        for c in scene.children(par):
            cb = scene.node(c).box
            if cb is None or pb is None:
                continue
            if scene.relation(c) == "in" or in_face(cb.center[:2], top_face(pb, margin)):
                carried.append(c)
                stack.append(c)
            else:
                loose.append(c)
    return carried, loose


def resting_on(scene, carried: list[str], x: str) -> list[str]:
    """Return objects outside x's subtree (and not its ancestors) resting on a carried body's top."""
    skip = set(scene.subtree(x)) | set(scene.ancestors(x))
    room = scene.room_of(x)
    out = []
    for n in _objects_in(scene, room):
        if n.id in skip or n.box is None:
            continue
        for c in carried:
            cb = scene.node(c).box
            if abs(n.box.bottom - cb.top) <= RESTING_TOL and face_overlap(top_face(n.box), top_face(cb)) > 0:
                out.append(n.id)
                break
    return out


def _objects_in(scene, room: str | None) -> tuple:
    """Return the object nodes whose room (``Scene.room_of``) is ``room``, in id order (remembered
    by the scene until it changes)."""
    return scene.memo(("objects_in", room), lambda: tuple(_find_objects_in(scene, room)))


def _find_objects_in(scene, room: str | None) -> list:
    """Return :func:`_objects_in`, computed (a room's: one ``Scene.room_walk``)."""
    if room is None:
        return [n for n in scene.objects() if scene.room_of(n.id) is None]
    return sorted((t[4] for t in scene.room_walk(room) if t[4].kind == "object"), key=lambda n: n.id)


def unstable(world: WorldView, action: Action) -> MotionException | None:
    """Return an ``unstable`` exception if lifting ``action.obj`` drops something (module doc)."""
    s, cfg = world.scene, world.cfg
    carried, loose = held_split(s, action.obj, cfg.secure_margin_m)
    roots = loose + [r for r in resting_on(s, carried, action.obj) if r not in loose]
    if not roots:
        return None
    members = {r: [i for i in s.subtree(r) if i in world.bodies] for r in roots}
    free = {world.bodies[i] for ms in members.values() for i in ms}
    moved = _simulate_lift(world, [world.bodies[c] for c in carried if c in world.bodies], free, world.bodies[action.obj])
    worst, worst_d = None, 0.0
    for r in roots:
        d = max((moved[world.bodies[i]] for i in members[r]), default=0.0)
        if d > worst_d:
            worst, worst_d = r, d
    return MotionException("unstable", action, (worst,)) if worst is not None else None


def _simulate_lift(world: WorldView, carried: list[int], free: set[int], anchor: int) -> dict[int, float]:
    """Return {free body: how far it fell behind the lifted object (m)} for a simulated lift: 0
    for a body that stayed, its displacement for one that fell, and just past
    ``fall_threshold_m`` for one that only tilted past ``fall_tilt_deg``.

    The same lift (same carried and loose bodies) of a world whose every body stands where it
    stood then is not simulated again: it answers what that simulation found (a trial and the
    action it checked, or two repairs trying the same Pick, meet it; 1 in 8 lifts of the paper
    sweep)."""
    poses = B.all_poses(world.cid)
    key = (tuple(carried), tuple(sorted(free)), anchor, tuple(poses.items()))
    if key not in world.lift_memo:
        world.lift_memo[key] = _lift(world, carried, free, anchor, poses)
    return dict(world.lift_memo[key])


def _lift(world: WorldView, carried: list[int], free: set[int], anchor: int, poses: dict[int, tuple] | None = None) -> dict[int, float]:
    """Return :func:`_simulate_lift`'s answer, simulated from the world's body ``poses`` (read
    now when not given)."""
    cid, cfg = world.cid, world.cfg
    poses = B.all_poses(cid) if poses is None else poses
    frozen = [b for b, m in world.masses.items() if m > 0 and b not in free]
    # only the carried and the free bodies move (the frozen ones have no mass): put back after
    back = [(b, poses[b]) for b in [*carried, *sorted(free)]]
    try:
        for b in frozen:
            p.changeDynamics(b, -1, mass=0.0, physicsClientId=cid)
        start = {b: poses[b] for b in carried}
        free0 = {b: poses[b][0] for b in free}
        a0 = start[anchor][0]
        total = cfg.lift_steps + cfg.settle_steps
        for i in range(total):
            dz = cfg.lift_height_m * min(i + 1, cfg.lift_steps) / cfg.lift_steps
            for b, (pos, q) in start.items():
                B.set_pose(cid, b, (pos[0], pos[1], pos[2] + dz), q)
            p.stepSimulation(physicsClientId=cid)
        a1 = B.pose(cid, anchor)[0]
        out = {}
        for b in free:
            pos, q = B.pose(cid, b)
            rel = [(pos[k] - a1[k]) - (free0[b][k] - a0[k]) for k in range(3)]
            d = math.sqrt(sum(v * v for v in rel))
            fell = d > cfg.fall_threshold_m or B.tilt_deg(q) > cfg.fall_tilt_deg
            out[b] = d if fell else 0.0
            if fell and d <= cfg.fall_threshold_m:
                out[b] = cfg.fall_threshold_m + 1e-6
        return out
    finally:
        for b in frozen:
            p.changeDynamics(b, -1, mass=world.masses[b], physicsClientId=cid)
        for b, (pos, q) in back:
            B.set_pose(cid, b, pos, q)
