"""The ``collision`` check: the search for a free pose on the target (paper Fig. 4;
:mod:`~epog_cli.executor.checks` has the order of the checks).

Candidate poses for the placed object (with its carried subtree): a
``place_grid``² grid of centres over the target's top face shrunk by ``secure_margin_m`` and 1 mm
(:data:`SECURE_SLACK`: what is put down is securely held)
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
"""

from __future__ import annotations

import math
from collections import Counter
from functools import lru_cache
from typing import NamedTuple

import pybullet as p

from epog_cli.executor import bodies as B
from epog_cli.executor.check_rays import blocked
from epog_cli.executor.geometry import boxes_at, grid_points, nearest_point_of_face, subtree_offsets, top_face
from epog_cli.executor.worldview import WorldView, poses_in_reach
from epog_cli.planning.primitives import Action, MotionException
from epog_cli.scene.navigation import place_of
from epog_cli.scene.reach import approach_point

#: m: what the robot puts down has its centre this far inside the top face shrunk by ``secure_margin_m``,
#: so that, spots rounded to the µm, it is securely held when its support is lifted (``check_lift.held_split``)
SECURE_SLACK = 0.001


def _surface(world: WorldView, y: str):
    """Return :func:`_surface_of` node ``y``'s box in world ``world``."""
    node = world.scene.node(y)
    return _surface_of(node.box, bool(node.container), world.cfg.wall_m)


def _surface_of(box, container: bool, wall_m: float):
    """Return (the height things stand at, the face they stand on, whether that is inside) of a
    target with ``box``: a container's floor inside its walls, else the box's top."""
    if container:
        t = B.wall_thickness(box.size, wall_m)
        return box.bottom + t, top_face(box, inset=t), True
    return box.top, top_face(box), False


def _spots_key(world: WorldView, x: str, y: str) -> tuple:
    """Return the values :func:`_spots` of (x, y) depends on: the target's box, whether it is a
    container, its parts, the placed object's size and the settings (hashable)."""
    yn, cfg = world.scene.node(y), world.cfg
    return (yn.box, bool(yn.container), yn.parts, world.scene.node(x).box.size, cfg.wall_m,
            cfg.secure_margin_m + SECURE_SLACK, cfg.place_grid)


def _spots(world: WorldView, x: str, y: str) -> tuple[tuple | None, list[tuple[bool, tuple, frozenset]]]:
    """Return (the target's parts when only points on them count, else None; per yaw the centre
    face and its grid of candidate centres, kept to the parts): what every approach pose shares."""
    return _spots_of(*_spots_key(world, x, y))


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


def _candidates(world: WorldView, approach, spots) -> tuple[tuple[float, bool, tuple[float, float]], ...]:
    """Return the candidate spots in reach of base position ``approach``: (-distance rounded to
    the µm, yaw90, centre), farthest first; ``spots`` is :func:`_spots` of what goes where."""
    return _candidates_of(spots, (approach[0], approach[1]), world.cfg.secure_margin_m + SECURE_SLACK,
                          world.cfg.reach_m)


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


def colliding(world: WorldView, boxes: dict, ignore: set[int], mine: set[int] | None = None,
              lid_owner: dict[int, str] | None = None) -> set[str]:
    """Return the node ids of bodies that the bodies of ``boxes`` (already posed there) penetrate,
    bodies in ``ignore`` aside. ``mine`` (the bodies of ``boxes``) and ``lid_owner`` ({lid or shelf
    body: its container}, :func:`part_owner`) are derived from the world when not given."""
    out: set[str] = set()
    bodies, node_at, cid = world.bodies, world.node_at, world.cid
    if mine is None:
        mine = {bodies[i] for i in boxes if i in bodies}
    if lid_owner is None:
        lid_owner = part_owner(world)
    tol = -world.cfg.penetration_tol_m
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


def part_owner(world: WorldView) -> dict[int, str]:
    """Return {body: its container} for the bodies that are parts of a container but not its own
    body: the lids of closed ones and the shelves (``geometry.shelves``)."""
    return {**world.shelf_owner, **{b: c for c, b in world.lids.items()}}


def _place_ignore(world: WorldView, y: str) -> set[int]:
    """Return the bodies a thing put on ``y`` may touch: ``y``, its ancestors (their lids and shelf
    plates: a plate is under a thing still there, which a pose meets first), furniture overlapping them
    in the source house (a chair tucked under the table), robot, floor."""
    s = world.scene
    chain = [y, *s.ancestors(y)]
    near = {o for i in chain for o in world.overlapping.get(i, ())}
    ignore = {world.bodies[i] for i in [*chain, *near] if i in world.bodies} | {world.robot, world.floor}
    plates = {b for b, owner in world.shelf_owner.items() if owner in chain}  # under things that are there
    return ignore | {world.lids[i] for i in chain if i in world.lids} | plates


def place_pose(world: WorldView, action: Action) -> tuple[dict | None, MotionException | None]:
    """Return (the chosen pose ``{"center", "yaw90"}``, None) or (None, the exception of the
    nearest approach pose). Every approach pose in reach of the target is tried, nearest first;
    at each, its candidate spots farthest first (module doc)."""
    s, y = world.scene, action.target
    ybox = s.node(y).box
    poses = poses_in_reach(world, y) or [approach_point(world.nav, place_of(s, y), ybox.center[:2])]
    search = _search(world, action)
    first: MotionException | None = None
    moved = _subtree_bodies(world, action.obj)  # the only bodies the search moves: put back where they were after
    start = [(b, B.pose(world.cid, b)) for b in moved]
    try:
        for ap in poses:
            # once a pose named another offender than the target, later poses only matter for a spot
            plan, exc = _place_from(world, action, ap, search)
            if plan is not None:
                return plan, None
            if first is None or (first.objects == (y,) and exc.objects != (y,)):
                first = exc  # the nearest pose that had spots in reach names the offender
    finally:
        for b, (pos, q) in start:
            B.set_pose(world.cid, b, pos, q)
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


def _search(world: WorldView, action: Action) -> _Search:
    """Return the :class:`_Search` of Place ``action``: computed once, before its first approach pose
    (none of it depends on where the base stands); ``hits_at`` starts empty."""
    s, x, y = world.scene, action.obj, action.target
    z0, _, _ = _surface(world, y)
    offsets = subtree_offsets(s, x)
    goal = {o[0] for o in offsets}
    return _Search(cz=z0 + s.node(x).box.size[2] / 2 + 0.001, ignore=_place_ignore(world, y), spots=_spots(world, x, y),
                   offsets=offsets, goal=goal, mine={world.bodies[i] for i in goal if i in world.bodies},
                   lid_owner=part_owner(world), hits_at={})


def _subtree_bodies(world: WorldView, x: str) -> list[int]:
    """Return the bodies (and lids) of ``x``'s subtree: what ``World.pose_bodies`` moves with it."""
    out = []
    for nid in world.scene.subtree(x):
        out += [d[nid] for d in (world.bodies, world.lids) if nid in d]
    return out


def _place_from(world: WorldView, action: Action, ap, search: _Search):
    """Return (pose, None) for the first free, unblocked spot reachable from base position ``ap``,
    else (None, the blocked or collision exception seen from there); ``search``: :func:`_search`."""
    x, y = action.obj, action.target
    cz, hits_at = search.cz, search.hits_at
    cands = _candidates(world, ap, search.spots)
    if not cands:
        return None, MotionException("collision", action, (y,))
    spoiled: Counter = Counter()
    blockers: Counter = Counter()
    for _, yaw90, (px, py) in cands:
        key = (yaw90, px, py)
        hit = hits_at.get(key)  # seen from an earlier pose, it collides wherever the base stands
        if not hit:
            boxes = boxes_at(search.offsets, (px, py, cz), yaw90)
            world.pose_bodies(boxes)
            if hit is None:
                hit = hits_at[key] = colliding(world, boxes, search.ignore, search.mine, search.lid_owner)
        if hit:
            spoiled.update(hit)
            continue
        exc = blocked(world, action, boxes[x], search.goal, y, ap)
        if exc is None:
            return {"center": (px, py, cz), "yaw90": yaw90}, None
        blockers[exc.objects[0]] += 1
    count = blockers or spoiled
    worst = sorted(count.items(), key=lambda kv: (-kv[1], kv[0]))[0][0]
    return None, MotionException("blocked" if blockers else "collision", action, (worst,))
