"""Plain box geometry the executor needs (no pybullet): faces, overlaps, subtrees moved rigidly.
Where the robot stands to act and what its arm reaches is :mod:`epog_cli.scene.reach`.

Boxes are axis-aligned :class:`~epog_cli.scene.model.Box` values; faces are (xmin, ymin, xmax, ymax).
"""

from __future__ import annotations


from epog_cli.scene.model import Box, Part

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
