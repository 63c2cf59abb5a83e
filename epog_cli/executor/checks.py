"""Action validity and the four motion exceptions, from the PyBullet geometry (paper Fig. 4).

Checks run before an action and leave the world as they found it (bodies they move are put
back at their poses, at rest). Order: Pick — inaccessible, blocked, unstable;
Place — inaccessible, then the pose search (collision or blocked); Open/Close — inaccessible.
The first that fires is returned as ``MotionException(type, action, objects)``, ``objects[0]``
being the offending body's node id (for ``inaccessible``: the closed container).

Validity (:func:`invalid`) comes first: unknown nodes, one hand (Pick needs an empty hand and the
true parent; Place needs the object in the hand and a target that supports or contains),
Open/Close only on openable nodes in the other state (a full hand may open and close), and
reach: a Pick or Place target farther than ``reach_m`` from every approach cell of its place is
an error (distance to its footprint: for furniture with ``parts``, to the nearest arm).

Like a mobile manipulator, a Pick or Place is tried from every *approach pose* in reach — the
centres of its place's approach cells, nearest to the target first (``scene.reach.approach_poses``)
— before a ``blocked`` or ``collision`` exception is raised; the exception is the one seen from
the nearest pose (for Place: the nearest with a spot in reach), naming its offending body. The
other checks (inaccessible, unstable) do not depend on where the base stands.

* **inaccessible** — picking something enclosed by a closed container, or placing into (or onto
  something inside) one; opening/closing a container that sits inside a closed one.
* **blocked** — from the approach pose (``arm_rise_m`` above the
  aim, clamped to the arm's range) five rays go to the target (centre, ±35 % of its half-width
  across the line of sight, ±35 % of its half-height); the rays see only movable objects
  (receptacles, robot and the hand's load are ignored), and the target's ancestors are hidden.
  A ray that hits the target's subtree first (for Place: the placed subtree at its pose, or
  nothing) is clear; when at least ``ray_majority`` rays hit another object first, the target
  (pose) is blocked by the object hit most.
* **collision** — candidate poses for the placed object (with its carried subtree): a
  ``place_grid``² grid of centres over the target's top face shrunk by ``secure_margin_m``
  (inside an open container: its interior, keeping the footprint inside the walls), at yaw 0°
  and 90°, within reach of the approach pose, tried farthest from the robot first (a surface
  fills from the back, so what is put down first does not stand in the way of what comes next).
  On furniture with ``parts`` (an L/U counter) only centres on a part count. A pose is free when
  no body of the subtree penetrates another body (``getClosestPoints`` deeper than
  ``penetration_tol_m``), the target, its ancestors, furniture overlapping them in the source
  house (``World.overlapping``: a chair tucked under the table), the robot and the floor aside.
  The first free pose that is not blocked (rays as above, to the pose) is used. Free poses but
  all blocked → blocked by the object that blocked most of them; no free pose → collision with
  the body that spoiled most candidates (the target itself when nothing fits at all).
* **unstable** — which resting things are *securely held*: lifting x carries x and, recursively,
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
from collections import Counter
from functools import lru_cache
from typing import NamedTuple

import pybullet as p

from epog_cli.executor import bodies as B
from epog_cli.executor.geometry import (boxes_at, face_overlap, grid_points, in_face, nearest_point_of_face,
                                        subtree_offsets, top_face)
from epog_cli.executor.observe import closed_enclosure
from epog_cli.planning.primitives import Action, MotionException, out_of_reach_error
from epog_cli.scene.navigation import place_of
from epog_cli.scene.reach import approach_point
from epog_cli.scene.reach import poses_in_reach as geometry_poses_in_reach

RESTING_TOL = 0.01  # m: an underside this close to a top face rests on it


# ---- validity ---------------------------------------------------------------------------------
def invalid(w, a: Action) -> str | None:
    """Return why action ``a`` is not valid in world ``w`` (a short sentence), or None."""
    s = w.scene
    for i in (a.obj, a.target):
        if i is not None and i not in s:
            return f"unknown node {i}"
    if a.kind == "Walk":
        if s.node(a.obj).kind not in ("room", "receptacle"):
            return f"{a.obj} is not a place (walk to a room or a receptacle)"
    else:
        why = _precondition(w, a)
        if why:
            return why
    place = w.action_place(a)
    if place not in w.nav.places or math.isinf(w.nav.distance(w.robot_place, place)):
        return f"{place} cannot be reached from {w.robot_place}"
    if a.kind in ("Pick", "Place"):
        return _reach(w, a)
    return None


def _precondition(w, a: Action) -> str | None:
    s, x = w.scene, w.scene.node(a.obj)
    if a.kind == "Pick":
        if x.kind != "object" or not x.pickupable:
            return f"{a.obj} cannot be picked up"
        if w.holding is not None:
            return f"the hand already holds {w.holding}"
        if s.parent(a.obj) != a.target:
            return f"{a.obj} is not on or in {a.target}"
    elif a.kind == "Place":
        if w.holding is None:
            return "the hand is empty"
        if w.holding != a.obj:
            return f"the hand holds {w.holding}, not {a.obj}"
        y = s.node(a.target)
        if y.kind not in ("receptacle", "object") or not (y.supports or y.container) or y.box is None:
            return f"{a.target} cannot support objects"
        if a.target in s.subtree(a.obj):
            return f"{a.obj} cannot be placed on itself or on what it carries"
    else:
        if not x.openable:
            return f"{a.obj} cannot be opened or closed"
        if a.kind == "Open" and x.open:
            return f"{a.obj} is already open"
        if a.kind == "Close" and not x.open:
            return f"{a.obj} is already closed"
    return None


def _reach(w, a: Action) -> str | None:
    node = a.obj if a.kind == "Pick" else a.target
    if not poses_in_reach(w, node):
        return out_of_reach_error(node, place_of(w.scene, node))
    return None


def poses_in_reach(w, node: str) -> list[tuple[float, float]]:
    """Return the approach poses (base positions) of ``node``'s place from which the arm reaches
    its footprint (an L-shaped counter: the nearest of its arms), nearest to it first
    (:func:`~epog_cli.scene.reach.poses_in_reach`, which feasibility shares)."""
    return geometry_poses_in_reach(w.scene, w.nav, node, w.cfg.reach_m)


# ---- dispatch ---------------------------------------------------------------------------------
def motion(w, a: Action) -> tuple[MotionException | None, dict | None]:
    """Return (the first motion exception of valid action ``a``, or None; the execution plan —
    for Place ``{"center", "yaw90"}``, else ``{}``)."""
    s = w.scene
    if a.kind == "Pick":
        c = closed_enclosure(s, a.obj)
        if c:
            return MotionException("inaccessible", a, (c,)), None
        exc = pick_blocked(w, a)
        return (exc or unstable(w, a)), {}
    if a.kind == "Place":
        y = s.node(a.target)
        c = a.target if (y.container and y.open is False) else closed_enclosure(s, a.target)
        if c:
            return MotionException("inaccessible", a, (c,)), None
        plan, exc = place_pose(w, a)
        return exc, plan
    if a.kind in ("Open", "Close"):
        c = closed_enclosure(s, a.obj)
        if c:
            return MotionException("inaccessible", a, (c,)), None
    return None, {}


# ---- blocked --------------------------------------------------------------------------------------
def _aim_points(origin, box) -> list[tuple[float, float, float]]:
    cx, cy, cz = box.center
    dx, dy = cx - origin[0], cy - origin[1]
    n = math.hypot(dx, dy) or 1.0
    lx, ly = -dy / n, dx / n
    half_w = (abs(lx) * box.size[0] + abs(ly) * box.size[1]) / 2
    off, up = 0.35 * half_w, 0.35 * box.size[2] / 2
    return [(cx, cy, cz), (cx + lx * off, cy + ly * off, cz), (cx - lx * off, cy - ly * off, cz),
            (cx, cy, cz + up), (cx, cy, cz - up)]


def pick_blocked(w, a: Action) -> MotionException | None:
    """Return a ``blocked`` exception if ``a.obj`` is blocked from every approach pose in reach
    (tried nearest first), naming the blocker seen from the nearest; None once one pose is clear."""
    s = w.scene
    box, goal = s.node(a.obj).box, set(s.subtree(a.obj))
    first = None
    for ap in poses_in_reach(w, a.obj) or [approach_point(w.nav, place_of(s, a.obj), box.center[:2])]:
        exc = blocked(w, a, box, goal, a.obj, ap)
        if exc is None:
            return None
        first = first or exc
    return first


def blocked(w, a: Action, aim_box, goal: set[str], anchor: str, origin=None) -> MotionException | None:
    """Return a ``blocked`` exception if objects stand between the robot and ``aim_box``.

    ``goal``: node ids whose hit means the ray arrived; ``anchor``: the node whose ancestors are
    hidden (and whose place gives the approach point when ``origin``, the base position, is None).
    """
    s, cfg = w.scene, w.cfg
    ox, oy = origin if origin is not None else approach_point(w.nav, place_of(s, anchor), aim_box.center[:2])
    oz = min(max(aim_box.center[2] + cfg.arm_rise_m, cfg.arm_height_min_m), cfg.arm_height_max_m)
    ends = _aim_points((ox, oy), aim_box)
    hidden = [w.bodies[i] for i in [anchor, *s.ancestors(anchor)]
              if i in w.bodies and s.node(i).kind == "object" and i not in goal and i != w.holding]
    for b in hidden:
        B.set_group(w.cid, b, B.HIDDEN)
    try:
        hits = p.rayTestBatch([(ox, oy, oz)] * len(ends), ends, collisionFilterMask=B.OBJECT,
                              physicsClientId=w.cid)
    finally:
        for b in hidden:
            B.set_group(w.cid, b, B.OBJECT)
    blockers = []
    for h in hits:
        nid = w.node_at.get(h[0])
        if h[0] >= 0 and nid is not None and nid not in goal:
            blockers.append(nid)
    if len(blockers) >= cfg.ray_majority:
        worst = sorted(Counter(blockers).items(), key=lambda kv: (-kv[1], kv[0]))[0][0]
        return MotionException("blocked", a, (worst,))
    return None


# ---- collision ------------------------------------------------------------------------------------
def _surface(w, y: str):
    """Return :func:`_surface_of` node ``y``'s box in world ``w``."""
    node = w.scene.node(y)
    return _surface_of(node.box, bool(node.container), w.cfg.wall_m)


def _surface_of(box, container: bool, wall_m: float):
    """Return (the height things stand at, the face they stand on, whether that is inside) of a
    target with ``box``: a container's floor inside its walls, else the box's top."""
    if container:
        t = B.wall_thickness(box.size, wall_m)
        return box.bottom + t, top_face(box, inset=t), True
    return box.top, top_face(box), False


def _spots_key(w, x: str, y: str) -> tuple:
    """Return the values :func:`_spots` of (x, y) depends on: the target's box, whether it is a
    container, its parts, the placed object's size and the settings (hashable)."""
    yn, cfg = w.scene.node(y), w.cfg
    return (yn.box, bool(yn.container), yn.parts, w.scene.node(x).box.size, cfg.wall_m, cfg.secure_margin_m,
            cfg.place_grid)


def _spots(w, x: str, y: str) -> tuple[tuple | None, list[tuple[bool, tuple, frozenset]]]:
    """Return (the target's parts when only points on them count, else None; per yaw the centre
    face and its grid of candidate centres, kept to the parts): what every approach pose shares."""
    return _spots_of(*_spots_key(w, x, y))


#: Entries :func:`_spots_of` and :func:`_candidates_of` keep. A key holds a target's box, so only the
#: episodes of one scene ask for it again, a few dozen keys apart: in the offline paper sweep 592 of
#: 912 spot and 1,652 of 2,017 candidate calls are answered from these memos, one fewer than with
#: 4,096 / 8,192 entries, which held ~12 MiB of entries never asked for again.
SPOTS_MEMO, CANDIDATES_MEMO = 32, 128


@lru_cache(maxsize=SPOTS_MEMO)
def _spots_of(ybox, container: bool, yparts, xsize, wall_m: float, m: float, n: int):
    """Return :func:`_spots` from the values of :func:`_spots_key` (computed once per values)."""
    _, face, inside = _surface_of(ybox, container, wall_m)
    parts = yparts if (yparts and not inside) else None
    out = []
    for yaw90 in (False, True):
        hx, hy = (xsize[1] / 2, xsize[0] / 2) if yaw90 else (xsize[0] / 2, xsize[1] / 2)
        if inside:
            cf = (face[0] + hx, face[1] + hy, face[2] - hx, face[3] - hy)
        else:
            cf = (face[0] + min(m, (face[2] - face[0]) / 2), face[1] + min(m, (face[3] - face[1]) / 2),
                  face[2] - min(m, (face[2] - face[0]) / 2), face[3] - min(m, (face[3] - face[1]) / 2))
        if cf[0] > cf[2] + 1e-9 or cf[1] > cf[3] + 1e-9:
            continue
        grid = set(grid_points(cf, n))
        if parts:  # an L/U counter, a turned table: only points on its parts
            grid = {pt for pt in grid if any(q.contains_xy(pt, m) for q in parts)}
        out.append((yaw90, cf, frozenset(grid)))
    return parts, tuple(out)


def _candidates(w, approach, spots) -> tuple[tuple[float, bool, tuple[float, float]], ...]:
    """Return the candidate spots in reach of base position ``approach``: (-distance rounded to
    the µm, yaw90, centre), farthest first; ``spots`` is :func:`_spots` of what goes where."""
    return _candidates_of(spots, (approach[0], approach[1]), w.cfg.secure_margin_m, w.cfg.reach_m)


@lru_cache(maxsize=CANDIDATES_MEMO)
def _candidates_of(spots, approach, m: float, reach: float) -> tuple:
    """Return :func:`_candidates` for :func:`_spots`' answer ``spots`` seen from base position
    ``approach`` (computed once per values)."""
    parts, per_yaw = spots
    ax, ay = approach
    out = []
    for yaw90, cf, grid in per_yaw:
        pts = set(grid)
        near = tuple(round(v, 6) for v in nearest_point_of_face(approach, cf))
        if not parts or any(q.contains_xy(near, m) for q in parts):
            pts.add(near)
        if parts:  # plus each part's point nearest the base
            pts |= {tuple(round(v, 6) for v in _nearest_inside(q, approach, m)) for q in parts}
        for pt in pts:
            d = math.hypot(pt[0] - ax, pt[1] - ay)
            if d <= reach:
                out.append((-round(d, 6), yaw90, pt))
    return tuple(sorted(out))


def _nearest_inside(part, p, inset: float) -> tuple[float, float]:
    """Return the point of ``part``'s footprint shrunk by ``inset`` nearest to ``p``."""
    u, v = part.local(p)
    hx, hy = max(part.size[0] / 2 - inset, 0.0), max(part.size[1] / 2 - inset, 0.0)
    return part.world((min(max(u, -hx), hx), min(max(v, -hy), hy)))


def colliding(w, boxes: dict, ignore: set[int], mine: set[int] | None = None,
              lid_owner: dict[int, str] | None = None) -> set[str]:
    """Return the node ids of bodies that the bodies of ``boxes`` (already posed there) penetrate,
    bodies in ``ignore`` aside. ``mine`` (the bodies of ``boxes``) and ``lid_owner`` ({lid or shelf
    body: its container}, :func:`part_owner`) are derived from the world when not given."""
    out: set[str] = set()
    bodies, node_at, cid = w.bodies, w.node_at, w.cid
    if mine is None:
        mine = {bodies[i] for i in boxes if i in bodies}
    if lid_owner is None:
        lid_owner = part_owner(w)
    tol = -w.cfg.penetration_tol_m
    for nid, box in boxes.items():
        if nid not in bodies:
            continue
        (x, y, z), (dx, dy, dz) = box.center, box.size
        lo = [x - dx / 2, y - dy / 2, z - dz / 2]
        hi = [x + dx / 2, y + dy / 2, z + dz / 2]
        near = p.getOverlappingObjects(lo, hi, physicsClientId=cid) or []
        for other in {o for o, _ in near}:  # an answer is a set: the order does not matter
            if other in mine or other in ignore:
                continue
            owner = node_at.get(other) or lid_owner.get(other)
            if owner is None:
                continue
            pts = p.getClosestPoints(bodies[nid], other, 0.0, physicsClientId=cid)
            if any(pt[8] < tol for pt in pts):
                out.add(owner)
    return out


def part_owner(w) -> dict[int, str]:
    """Return {body: its container} for the bodies that are parts of a container but not its own
    body: the lids of closed ones and the shelves (``geometry.shelves``)."""
    return {**w.shelf_owner, **{b: c for c, b in w.lids.items()}}


def _place_ignore(w, y: str) -> set[int]:
    """Return the bodies a thing put on ``y`` may touch: ``y``, its ancestors (their lids and shelf
    plates: a plate is under a thing still there, which a pose meets first), furniture overlapping them
    in the source house (a chair tucked under the table), robot, floor."""
    s = w.scene
    chain = [y, *s.ancestors(y)]
    near = {o for i in chain for o in w.overlapping.get(i, ())}
    ignore = {w.bodies[i] for i in [*chain, *near] if i in w.bodies} | {w.robot, w.floor}
    plates = {b for b, owner in w.shelf_owner.items() if owner in chain}  # under things that are there
    return ignore | {w.lids[i] for i in chain if i in w.lids} | plates


def place_pose(w, a: Action) -> tuple[dict | None, MotionException | None]:
    """Return (the chosen pose ``{"center", "yaw90"}``, None) or (None, the exception of the
    nearest approach pose). Every approach pose in reach of the target is tried, nearest first;
    at each, its candidate spots farthest first (module doc)."""
    s, y = w.scene, a.target
    ybox = s.node(y).box
    poses = poses_in_reach(w, y) or [approach_point(w.nav, place_of(s, y), ybox.center[:2])]
    search = _search(w, a)
    first: MotionException | None = None
    moved = _subtree_bodies(w, a.obj)  # the only bodies the search moves: put back where they were after
    start = [(b, B.pose(w.cid, b)) for b in moved]
    try:
        for ap in poses:
            # once a pose named another offender than the target, later poses only matter for a spot
            plan, exc = _place_from(w, a, ap, search)
            if plan is not None:
                return plan, None
            if first is None or (first.objects == (y,) and exc.objects != (y,)):
                first = exc  # the nearest pose that had spots in reach names the offender
    finally:
        for b, (pos, q) in start:
            B.set_pose(w.cid, b, pos, q)
    return None, first


class _Search(NamedTuple):
    """What every approach pose of one place search shares (:func:`_search`)."""

    cz: float  # the height of the placed object's centre on the target's surface
    ignore: set[int]  # the bodies it may touch (:func:`_place_ignore`)
    spots: tuple  # :func:`_spots` of what goes where
    offsets: tuple  # the placed subtree's :func:`~epog_cli.executor.geometry.subtree_offsets`
    goal: set[str]  # the placed subtree's node ids (a ray hitting one arrived)
    mine: set[int]  # the placed subtree's bodies
    lid_owner: dict[int, str]  # {lid or shelf body: its container} (part_owner)
    hits_at: dict  # (yaw90, x, y) -> the bodies the placed subtree penetrates there, as poses fill it


def _search(w, a: Action) -> _Search:
    """Return the :class:`_Search` of Place ``a``: computed once, before its first approach pose
    (none of it depends on where the base stands); ``hits_at`` starts empty."""
    s, x, y = w.scene, a.obj, a.target
    z0, _, _ = _surface(w, y)
    offsets = subtree_offsets(s, x)
    goal = {o[0] for o in offsets}
    return _Search(cz=z0 + s.node(x).box.size[2] / 2 + 0.001, ignore=_place_ignore(w, y), spots=_spots(w, x, y),
                   offsets=offsets, goal=goal, mine={w.bodies[i] for i in goal if i in w.bodies},
                   lid_owner=part_owner(w), hits_at={})


def _subtree_bodies(w, x: str) -> list[int]:
    """Return the bodies (and lids) of ``x``'s subtree: what ``World.pose_bodies`` moves with it."""
    out = []
    for nid in w.scene.subtree(x):
        out += [d[nid] for d in (w.bodies, w.lids) if nid in d]
    return out


def _place_from(w, a: Action, ap, search: _Search):
    """Return (pose, None) for the first free, unblocked spot reachable from base position ``ap``,
    else (None, the blocked or collision exception seen from there); ``search``: :func:`_search`."""
    x, y = a.obj, a.target
    cz, hits_at = search.cz, search.hits_at
    cands = _candidates(w, ap, search.spots)
    if not cands:
        return None, MotionException("collision", a, (y,))
    spoiled: Counter = Counter()
    blockers: Counter = Counter()
    for _, yaw90, (px, py) in cands:
        key = (yaw90, px, py)
        hit = hits_at.get(key)  # seen from an earlier pose, it collides wherever the base stands
        if not hit:
            boxes = boxes_at(search.offsets, (px, py, cz), yaw90)
            w.pose_bodies(boxes)
            if hit is None:
                hit = hits_at[key] = colliding(w, boxes, search.ignore, search.mine, search.lid_owner)
        if hit:
            spoiled.update(hit)
            continue
        exc = blocked(w, a, boxes[x], search.goal, y, ap)
        if exc is None:
            return {"center": (px, py, cz), "yaw90": yaw90}, None
        blockers[exc.objects[0]] += 1
    kind, count = ("blocked", blockers) if blockers else ("collision", spoiled)
    worst = sorted(count.items(), key=lambda kv: (-kv[1], kv[0]))[0][0]
    return None, MotionException(kind, a, (worst,))


# ---- unstable -------------------------------------------------------------------------------------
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


def unstable(w, a: Action) -> MotionException | None:
    """Return an ``unstable`` exception if lifting ``a.obj`` drops something (module doc)."""
    s, cfg = w.scene, w.cfg
    carried, loose = held_split(s, a.obj, cfg.secure_margin_m)
    roots = loose + [r for r in resting_on(s, carried, a.obj) if r not in loose]
    if not roots:
        return None
    members = {r: [i for i in s.subtree(r) if i in w.bodies] for r in roots}
    free = {w.bodies[i] for ms in members.values() for i in ms}
    moved = _simulate_lift(w, [w.bodies[c] for c in carried if c in w.bodies], free, w.bodies[a.obj])
    worst, worst_d = None, 0.0
    for r in roots:
        d = max((moved[w.bodies[i]] for i in members[r]), default=0.0)
        if d > worst_d:
            worst, worst_d = r, d
    return MotionException("unstable", a, (worst,)) if worst is not None else None


def _simulate_lift(w, carried: list[int], free: set[int], anchor: int) -> dict[int, float]:
    """Return {free body: how far it fell behind the lifted object (m)} for a simulated lift: 0
    for a body that stayed, its displacement for one that fell, and just past
    ``fall_threshold_m`` for one that only tilted past ``fall_tilt_deg``.

    The same lift (same carried and loose bodies) of a world whose every body stands where it
    stood then is not simulated again: it answers what that simulation found (a trial and the
    action it checked, or two repairs trying the same Pick, meet it; 1 in 8 lifts of the paper
    sweep)."""
    poses = B.all_poses(w.cid)
    key = (tuple(carried), tuple(sorted(free)), anchor, tuple(poses.items()))
    if key not in w.lift_memo:
        w.lift_memo[key] = _lift(w, carried, free, anchor, poses)
    return dict(w.lift_memo[key])


def _lift(w, carried: list[int], free: set[int], anchor: int, poses: dict[int, tuple] | None = None) -> dict[int, float]:
    """Return :func:`_simulate_lift`'s answer, simulated from the world's body ``poses`` (read
    now when not given)."""
    cid, cfg = w.cid, w.cfg
    poses = B.all_poses(cid) if poses is None else poses
    frozen = [b for b, m in w.masses.items() if m > 0 and b not in free]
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
            p.changeDynamics(b, -1, mass=w.masses[b], physicsClientId=cid)
        for b, (pos, q) in back:
            B.set_pose(cid, b, pos, q)
