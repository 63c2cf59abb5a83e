"""Plain box geometry the executor needs (no pybullet): faces, overlaps, subtrees moved rigidly.
Where the robot stands to act and what its arm reaches is :mod:`epog_cli.scene.reach`.

Boxes are axis-aligned :class:`~epog_cli.scene.model.Box` values; faces are (xmin, ymin, xmax, ymax).
"""

from __future__ import annotations


from epog_cli.scene.model import Box, Part, Scene

Face = tuple[float, float, float, float]
XY = tuple[float, float]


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


def nearest_point_of_face(p: XY, face: Face) -> XY:
    """Return the point of ``face`` closest to ``p``."""
    return (min(max(p[0], face[0]), face[2]), min(max(p[1], face[1]), face[3]))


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


MIN_HALF = 0.002  # m: ProcTHOR has zero-thickness boxes (a CD); bodies are at least 4 mm thick


def half_extents(size) -> list[float]:
    """Return the half extents of a box of full ``size``, never thinner than ``MIN_HALF``."""
    return [max(s / 2, MIN_HALF) for s in size]


def wall_of(size, wall_m: float) -> float:
    """Return the wall (and floor plate) thickness of an open-top container body of full ``size``:
    ``wall_m``, at most a fifth of each half extent."""
    hx, hy, hz = half_extents(size)
    return min(wall_m, hx / 5, hy / 5, hz / 5)


SHELF_GAP = 0.005  # m: a thing whose underside is this far from the surface under it needs a shelf


def support_height(box: Box, container: bool, wall_m: float) -> float:
    """Return the height a furniture box offers what stands in or on it: an open-top container's
    floor plate, else its top."""
    return box.bottom + wall_of(box.size, wall_m) if container else box.top


def shelves(scene: Scene, furniture: str, wall_m: float) -> tuple[tuple[str, Part], ...]:
    """Return the shelf plates a piece of furniture needs so that what ProcTHOR puts on or in it rests
    (DESIGN.md §7 "At rest"). ProcTHOR gives each thing the height of the surface it stands on; a box
    model has only its top (or, for an open container, its floor plate): a fridge's or a TV stand's
    shelves, a sink's basin, a bed's mattress below its headboard's top, a counter whose box is lower
    than its real top are not there. So: one plate under each thing on or in ``furniture`` whose
    underside is more than :data:`SHELF_GAP` from that surface and does not rest on another thing of
    ``furniture``: its footprint (within the furniture's), up to ``wall_m`` thick (less where
    something below would meet it, or the gap down to the top for a thing above it), its top at the
    thing's underside. Returns (the thing's id, its plate) pairs, sorted by id."""
    f = scene.node(furniture)
    if f.box is None:
        return ()
    c = f.box
    t = wall_of(c.size, wall_m) if f.container else 0.0
    surface = support_height(c, bool(f.container), wall_m)
    x0, y0, x1, y1 = c.footprint()
    inner = (x0 + t, y0 + t, x1 - t, y1 - t)
    kids = [k for k in (scene.node(i) for i in scene.children(furniture)) if k.box is not None and k.kind == "object"]
    out = []
    for k in kids:
        b = k.box
        if abs(b.bottom - surface) <= SHELF_GAP:
            continue
        below = [o.box for o in kids if o is not k and face_overlap(top_face(o.box), top_face(b)) > 0
                 and o.box.top <= b.bottom + SHELF_GAP]
        if any(b.bottom - o.top <= SHELF_GAP for o in below):
            continue  # it rests on another thing of the furniture
        fx0, fy0 = max(b.footprint()[0], inner[0]), max(b.footprint()[1], inner[1])
        fx1, fy1 = min(b.footprint()[2], inner[2]), min(b.footprint()[3], inner[3])
        if fx1 - fx0 <= 0.004 or fy1 - fy0 <= 0.004:
            continue
        room = [b.bottom - o.top - 0.001 for o in below]
        if b.bottom > surface:
            room.append(b.bottom - surface)
        thick = min([wall_m, *room])
        if thick < 0.002:
            continue
        out.append((k.id, Part(((fx0 + fx1) / 2, (fy0 + fy1) / 2, b.bottom - thick / 2),
                               (fx1 - fx0, fy1 - fy0, thick))))
    return tuple(sorted(out))


def overlapping_furniture(scene: Scene, tol: float = 0.01) -> dict[str, frozenset[str]]:
    """Return, per receptacle, the other receptacles whose solid parts interpenetrate its own by
    more than ``tol`` in the scene as given (a chair tucked under a table). Their boxes overlap
    only because a box is coarser than the furniture; what is put on one never collides with the
    other (ParkingArea mats aside)."""
    recs = [n for n in scene.receptacles() if n.box is not None and n.category != "ParkingArea"]
    out: dict[str, set[str]] = {}
    for i, a in enumerate(recs):
        for b in recs[i + 1:]:
            if not boxes_overlap(a.box, b.box, tol):
                continue
            if any(parts_overlap(pa, pb, tol) for pa in a.solid_parts() for pb in b.solid_parts()):
                out.setdefault(a.id, set()).add(b.id)
                out.setdefault(b.id, set()).add(a.id)
    return {k: frozenset(v) for k, v in out.items()}
