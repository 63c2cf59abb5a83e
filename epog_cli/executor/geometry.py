"""Plain box geometry the executor needs (no pybullet): faces, overlaps, approach points.

Boxes are axis-aligned :class:`~epog_cli.scene.model.Box` values; faces are (xmin, ymin, xmax, ymax).
"""

from __future__ import annotations

import math
import weakref
from typing import Sequence

from epog_cli.scene.model import Box, Part, Scene
from epog_cli.scene.navigation import place_of

Face = tuple[float, float, float, float]
XY = tuple[float, float]
# {NavMap: {(place, target, parts, reach): poses}}: a node's approach poses depend on nothing but
# the map, its place, its footprint and the reach, and the checks ask for them at every action
_REACH: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def top_face(box: Box, inset: float = 0.0) -> Face:
    """Return the box's top face in the floor plan, shrunk by ``inset`` on every side (never
    below a point at the centre)."""
    x0, y0, x1, y1 = box.footprint()
    ix = min(inset, (x1 - x0) / 2)
    iy = min(inset, (y1 - y0) / 2)
    return (x0 + ix, y0 + iy, x1 - ix, y1 - iy)


def in_face(p: XY, face: Face) -> bool:
    """Return whether point ``p`` lies in ``face`` (borders included)."""
    return face[0] <= p[0] <= face[2] and face[1] <= p[1] <= face[3]


def face_overlap(a: Face, b: Face) -> float:
    """Return the area of the intersection of two faces (0 when they are apart)."""
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    return max(w, 0.0) * max(h, 0.0)


def boxes_overlap(a: Box, b: Box, tol: float = 0.0) -> bool:
    """Return whether boxes ``a`` and ``b`` interpenetrate by more than ``tol`` on every axis."""
    for i in range(3):
        lo = max(a.center[i] - a.size[i] / 2, b.center[i] - b.size[i] / 2)
        hi = min(a.center[i] + a.size[i] / 2, b.center[i] + b.size[i] / 2)
        if hi - lo <= tol:
            return False
    return True


def dist_xy(a: Sequence[float], b: Sequence[float]) -> float:
    """Return the horizontal distance between two points."""
    return math.hypot(a[0] - b[0], a[1] - b[1])


def nearest_point_of_face(p: XY, face: Face) -> XY:
    """Return the point of ``face`` closest to ``p``."""
    return (min(max(p[0], face[0]), face[2]), min(max(p[1], face[1]), face[3]))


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


def parts_overlap(a: Part, b: Part, tol: float = 0.0) -> bool:
    """Return whether two oriented boxes interpenetrate by more than ``tol`` (vertical extents,
    then separating axes of the two footprints)."""
    if min(a.top, b.top) - max(a.bottom, b.bottom) <= tol:
        return False
    for base, other in ((a, b), (b, a)):
        hx, hy = base.size[0] / 2, base.size[1] / 2
        uv = [base.local(c) for c in other.corners()]
        if (min(u for u, _ in uv) >= hx - tol or max(u for u, _ in uv) <= -hx + tol
                or min(v for _, v in uv) >= hy - tol or max(v for _, v in uv) <= -hy + tol):
            return False
    return True


def grid_points(face: Face, n: int) -> list[XY]:
    """Return an n × n grid of points spanning ``face`` (its centre when the face is a point)."""
    xs = [face[0] + (face[2] - face[0]) * i / (n - 1) for i in range(n)] if n > 1 else [(face[0] + face[2]) / 2]
    ys = [face[1] + (face[3] - face[1]) * j / (n - 1) for j in range(n)] if n > 1 else [(face[1] + face[3]) / 2]
    return sorted({(round(x, 6), round(y, 6)) for x in xs for y in ys})


def subtree_boxes(scene, root: str, center, yaw90: bool = False) -> dict:
    """Return {node id: Box} for ``root``'s subtree moved rigidly so that ``root``'s box centre is
    at ``center``, turned by 90° about z first when ``yaw90`` (extents x/y swap, offsets rotate)."""
    return boxes_at(subtree_offsets(scene, root), center, yaw90)


def subtree_offsets(scene, root: str) -> tuple:
    """Return, for each node with a box in ``root``'s subtree (pre-order), (id, its centre's
    offset from root's, size, yaw): what :func:`boxes_at` moves (computed once for many poses)."""
    base = scene.node(root).box
    out = []
    for nid in scene.subtree(root):
        b = scene.node(nid).box
        if b is not None:
            out.append((nid, tuple(b.center[i] - base.center[i] for i in range(3)), b.size, b.yaw))
    return tuple(out)


def boxes_at(offsets: tuple, center, yaw90: bool = False) -> dict:
    """Return {node id: Box} of a subtree given by its :func:`subtree_offsets`, moved so that its
    root's centre is at ``center`` (turned by 90° about z first when ``yaw90``)."""
    out = {}
    cx, cy, cz = center
    for nid, (ox, oy, oz), size, yaw in offsets:
        if yaw90:
            ox, oy = -oy, ox
            size = (size[1], size[0], size[2])
            yaw = (yaw + 90.0) % 360.0
        out[nid] = Box((cx + ox, cy + oy, cz + oz), size, yaw)
    return out
